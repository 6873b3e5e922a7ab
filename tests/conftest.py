"""Test-session settings and the shared tiny plan."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

TINY = Path(__file__).parent / "data" / "tiny.toml"


@pytest.fixture(scope="session", autouse=True)
def _private_compile_cache(tmp_path_factory):
    """Compiled node functions go to a directory of this test session, not the user's cache
    (tests that need their own cache set GPMFORM_CACHE_DIR again)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GPMFORM_CACHE_DIR", str(tmp_path_factory.mktemp("compile-cache")))
        mp.delenv("GPMFORM_COMPILE", raising=False)
        yield


#: what a plan computes on first use and keeps (not part of the plan's content)
_CACHES = {"_wind", "_vehicle_wind", "_model"}


def _arrays(p) -> list[np.ndarray]:
    """The NumPy arrays a plan holds: its own, its model's, its solution's and the solution's
    phases' (attributes, and arrays in attribute dicts, lists and tuples)."""
    sol = getattr(p, "solution", None)
    owners = [p, getattr(p, "model", None), sol, *getattr(sol, "phases", {}).values()]
    out = []
    for obj in owners:
        for k, v in vars(obj).items() if hasattr(obj, "__dict__") else ():
            if obj is p and k in _CACHES:
                continue
            items = v.values() if isinstance(v, dict) else v if isinstance(v, list | tuple) else [v]
            out.extend(a for a in items if isinstance(a, np.ndarray))
    return out


def _fingerprint(p) -> str:
    h = hashlib.sha256()
    for a in _arrays(p):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(json.dumps(p.summary, sort_keys=True, default=repr).encode())
    h.update(repr([c.as_dict() for c in p.checks]).encode())
    return h.hexdigest()


@pytest.fixture(scope="session")
def tiny_plan():
    """``gpmform.plan(tests/data/tiny.toml)`` with the scenario's own options, solved once per
    session and shared by every test that reads that plan.

    It is read-only: its arrays (the plan's, its solution's and its phases') are made
    unwritable, so an in-place change raises where it happens, and a fingerprint of the arrays,
    the summary and the checks taken now must still match when the session ends. A test that
    needs to change a plan copies the arrays it changes, or plans its own variant.
    """
    from gpmform import plan

    p = plan(TINY)
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    for a in _arrays(p):
        a.flags.writeable = False
    before = _fingerprint(p)
    yield p
    assert _fingerprint(p) == before, "a test changed the shared tiny plan (tests/conftest.py)"
