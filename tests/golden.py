"""Golden digests: hashes of seeded episodes recorded once, checked by every test.

Every test that pins an episode bit for bit (the env's trajectories, the controllers'
actions, the scripted evaders' closed loops) computes its digest and calls
``check(name, digest)``. The recorded values live in ``tests/golden.json``, one entry
per name. A change that moves results on purpose (float rounding, a new rule) re-records
them all in one run, then the diff of that one file shows what moved::

    PURSUIT_RECORD_GOLDEN=1 python -m pytest -q -m "not full" tests/
    PURSUIT_RECORD_GOLDEN=1 PURSUIT_FULL=1 python -m pytest -q -m full tests/

A digest is checked, never recorded, unless that variable is set.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

GOLDEN_FILE = Path(__file__).with_name("golden.json")
RECORD = os.environ.get("PURSUIT_RECORD_GOLDEN") == "1"


def _load() -> dict[str, str]:
    if not GOLDEN_FILE.exists():
        return {}
    return json.loads(GOLDEN_FILE.read_text())


def check(name: str, digest: str) -> None:
    """Assert ``digest`` is the one recorded under ``name`` (record it in record mode)."""
    golden = _load()
    if RECORD:
        golden[name] = digest
        tmp = GOLDEN_FILE.with_suffix(".tmp")
        tmp.write_text(json.dumps(dict(sorted(golden.items())), indent=1) + "\n")
        os.replace(tmp, GOLDEN_FILE)
        return
    assert name in golden, f"no golden digest {name!r}; record it (tests/golden.py)"
    assert digest == golden[name], (
        f"{name}: digest {digest} differs from the recorded {golden[name]}; if the change "
        "is meant, re-record (tests/golden.py) and say why in the commit"
    )
