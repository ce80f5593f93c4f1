"""The README is a manual and the docs stand alone: links resolve, nothing points outside."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_readme_is_a_manual_of_at_most_250_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_every_relative_link_resolves():
    broken = []
    for doc in DOCS:
        for target in LINK.findall(doc.read_text()):
            if re.match(r"^(https?:|mailto:|#)", target):
                continue
            path = (doc.parent / target.split("#", 1)[0]).resolve()
            if not path.exists() or ROOT not in path.parents:
                broken.append(f"{doc.relative_to(ROOT)} -> {target}")
    assert not broken, "\n".join(broken)


def test_no_file_refers_outside_the_repository():
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    pattern = re.compile(r"DESIGN\.md|ALGORITHMS\.md|STACK\.md|STYLE\.md|\.\./shared")
    me = Path(__file__).resolve()
    hits = []
    for name in files:
        path = ROOT / name
        if path == me or path.suffix in {".png", ".gif", ".pt", ".zip", ".so"}:
            continue
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        hits += [
            f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1) if pattern.search(line)
        ]
    assert not hits, "\n".join(hits)


def test_the_keyword_table_is_generated_from_the_code():
    """docs/environment.md's keyword table is ``pursuit_env.reference``'s output: a field
    added, renamed or re-documented in EnvConfig without regenerating fails here."""
    import dataclasses

    from pursuit_env import EnvConfig, reference

    text = reference.DOC.read_text()
    block = reference.current_block(text)
    assert block is not None, "docs/environment.md lost its generated keyword block"
    assert block == reference.generated_block(), (
        "docs/environment.md is stale: run `python -m pursuit_env.reference`"
    )
    for f in dataclasses.fields(EnvConfig):  # and the generator documents every field
        assert f"| `{f.name}` |" in block
        assert reference.field_docs().get(f.name), f"EnvConfig.{f.name} has no docstring"
