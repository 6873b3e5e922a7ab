"""The small plans of the export tests: tiny.toml, and tiny from the ground to the ground,
each planned once and read back from disk."""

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


@pytest.fixture(scope="session")
def ground_plan(tmp_path_factory):
    """tiny with ``mission.takeoff`` and ``mission.landing`` (default lengths: 5 s each)."""
    import tomllib

    import gpmform
    from gpmform.scenario import scenario_from_dict

    d = tomllib.loads(TINY.read_text())
    d["mission"].update(takeoff=True, landing=True)
    plan = gpmform.plan(scenario_from_dict(d))
    assert plan.status == "verified"
    folder = tmp_path_factory.mktemp("ground-plan") / "plan"
    plan.write(folder)
    return gpmform.read_plan(folder)
