"""The joint (reference) formulation end to end on the tiny CI scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from gpmform import plan

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def plans(tiny_plan):
    """The tiny plan (transformed, the scenario's formulation; tests/conftest.py) and the
    same scenario in the joint formulation."""
    assert tiny_plan.formulation == "transformed"
    return tiny_plan, plan(TINY, formulation="joint")


def test_joint_plan_is_verified_and_matches_the_transformed_optimum(plans):
    tr, jo = plans
    s = jo.summary
    assert s["status"] == "verified", [c.as_dict() for c in jo.checks if not c.passed]
    assert s["formulation"] == "joint"
    assert s["max_formation_error_m"] <= jo.scenario.formation.tolerance_m
    assert s["min_obstacle_clearance_m"] >= jo.scenario.limits.safety_distance_m
    # on the transformed plan's final mesh, every vehicle with its own 12 states and 4
    # controls: 3 vehicles, 3x the leader's unknowns
    assert s["nodes"] == tr.summary["nodes"]
    assert s["nlp_variables"] == 3 * tr.summary["nlp_variables"]
    # issue 4: objective gap of transformed vs joint <= 1 % (the joint relaxes the rigid
    # formation to +-0.1 m, so it can only be as good or slightly better)
    gap = (tr.summary["objective"] - jo.summary["objective"]) / jo.summary["objective"]
    assert abs(gap) <= 0.01
