"""One small plan for every export test: tiny.toml, planned once and read back from disk."""

from __future__ import annotations

from pathlib import Path

import pytest

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="session")
def tiny_plan(tmp_path_factory):
    import gpmform

    plan = gpmform.plan(str(TINY))
    folder = tmp_path_factory.mktemp("tiny-plan") / "plan"
    plan.write(folder)
    return gpmform.read_plan(folder)
