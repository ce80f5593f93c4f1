"""The environment `make test` built is the one the lock file describes.

Runs where the Makefile says the venv was installed through the lock
(``PURSUIT_LOCKED=1``); prints the versions of the stack for the CI log.
"""

from __future__ import annotations

import os
import re
from importlib import metadata
from pathlib import Path

import pytest

LOCK = Path(__file__).resolve().parents[1] / "requirements-lock.txt"
CORE = ("numpy", "pymunk", "pettingzoo", "gymnasium", "torch", "stable-baselines3", "ruff")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"{LOCK}: {line!r} is not name==version"
            pins[_norm(name)] = version
    return pins


def test_lock_file_pins_the_stack():
    pins = _lock()
    missing = [c for c in (*CORE, "torchrl", "mpe2", "ray") if _norm(c) not in pins]
    assert not missing, f"{LOCK} lacks part of the stack"
    assert pins["torch"].startswith("2.13.0")  # the CPU wheel, never a CUDA build


@pytest.mark.skipif(os.environ.get("PURSUIT_LOCKED") != "1", reason="venv not built by make")
def test_installed_versions_are_the_locked_ones(capsys):
    pins = _lock()
    installed = {_norm(d.metadata["Name"]): d.version for d in metadata.distributions()}
    with capsys.disabled():
        print("\nlocked stack:", ", ".join(f"{c}=={installed.get(_norm(c))}" for c in CORE))
    wrong = {n: (installed[n], v) for n, v in pins.items() if n in installed and installed[n] != v}
    assert not wrong, f"installed != {LOCK.name}: {wrong}"
    assert all(_norm(c) in installed for c in CORE)
