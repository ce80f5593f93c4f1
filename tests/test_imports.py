"""The import graph of the project's packages has no cycle, and no module imports
another module's ``_private`` name (read with ``ast``: nothing is imported)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pursuit_env", "agents", "training", "eval")


def _modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    mods = {}
    for pkg in packages:
        for f in (root / pkg).rglob("*.py"):
            name = ".".join(f.relative_to(root).with_suffix("").parts)
            mods[name.removesuffix(".__init__")] = f
    return mods


def _graph(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES):
    mods = _modules(root, packages)
    edges: dict[str, set[str]] = {m: set() for m in mods}
    private = []
    for m, f in mods.items():
        package = m if f.name == "__init__.py" else m.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                edges[m] |= {a.name for a in node.names if a.name in mods and a.name != m}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                for a in node.names:
                    target = f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                    if target in mods and target != m:
                        edges[m].add(target)
                        is_private = a.name.startswith("_") and not a.name.startswith("__")
                        if is_private and target == base:
                            private.append(f"{m} imports {base}.{a.name}")
    return edges, private


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        path.append(v)
        for w in sorted(edges[v]):
            if state.get(w) == 1:
                return [*path[path.index(w) :], w]
            if w not in state and (found := visit(w)):
                return found
        state[v] = 2
        path.pop()
        return None

    for v in sorted(edges):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_no_import_cycle():
    edges, _ = _graph()
    assert len(edges) > 40
    cycle = _cycle(edges)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_private_name_imported_from_another_module():
    _, private = _graph()
    assert not private, "\n".join(private)


def test_the_checker_finds_a_cycle_and_a_private_import(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("from pkg.c import _hidden\n")
    (pkg / "c.py").write_text("import pkg.a\n_hidden = 1\n")
    edges, private = _graph(tmp_path, ("pkg",))
    assert _cycle(edges) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    assert private == ["pkg.b imports pkg.c._hidden"]
    (pkg / "c.py").write_text("_hidden = 1\n")
    assert _cycle(_graph(tmp_path, ("pkg",))[0]) is None
