"""Test-session settings."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _private_compile_cache(tmp_path_factory):
    """Compiled node functions go to a directory of this test session, not the user's cache
    (tests that need their own cache set GPMFORM_CACHE_DIR again)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GPMFORM_CACHE_DIR", str(tmp_path_factory.mktemp("compile-cache")))
        mp.delenv("GPMFORM_COMPILE", raising=False)
        yield
