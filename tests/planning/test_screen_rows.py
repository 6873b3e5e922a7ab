"""``solver.screen_rows``: follower rows held out of the first NLP and restored where the
solution comes near them. A screened plan is the unscreened plan (the same J to 1e-6), and
a follower inside the formation's hull whose terrain row binds is restored and clears."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from gpmform import plan
from gpmform.formation.geometry import extreme_slots
from gpmform.formation.transformed import terrain_row_bounds
from gpmform.scenario import scenario_from_dict

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def plans():
    """tiny in the heading frame with a fifth slot inside the hull, 2.2 m below the leader:
    the lowest vehicle, whose terrain row binds by the peak; screened ("on") and not."""
    d = tomllib.loads(TINY.read_text())
    d["formation"] = {
        "shape": "offsets",
        "frame": "heading",
        "offsets_m": [[-5, 4, 0], [-5, -4, 0], [-10, 0, 0], [-4, 0, -2.2]],
        "min_separation_m": 2.0,
    }
    d["mission"].update(start_m=[0.0, 0.0, 4.0], goal_m=[160.0, 0.0, 4.0])
    out = {}
    for mode in ("on", "off"):
        d["solver"]["screen_rows"] = mode
        out[mode] = plan(scenario_from_dict(d))
    return out


def test_the_screened_plan_is_the_unscreened_one(plans):
    on, off = plans["on"], plans["off"]
    assert on.status == off.status == "verified"
    assert "screened_rows" not in off.summary  # every row in its NLP
    assert on.summary["objective"] == pytest.approx(off.summary["objective"], rel=1e-6)


def test_an_inner_follower_whose_terrain_row_binds_comes_back_and_clears(plans):
    p = plans["on"]
    names = p.model.names
    inner = names[4]  # the slot at (-4, 0, -2.2): no vertex of the hull
    assert 4 not in extreme_slots(p.model.slots)
    # held out of the first NLP, back in the last one
    assert f"follower_terrain:{inner}" in p.summary["screened_rows"]["restored"]
    per = {v["vehicle"]: v for v in p.summary["per_vehicle"]}
    lower, _ = terrain_row_bounds(p.model)
    # it is the vehicle the terrain row binds (at the NLP's bound, limit + margin), and
    # the verification, on the raw terrain, finds it clear
    assert per[inner]["min_terrain_clearance_m"] == pytest.approx(lower, abs=0.01)
    assert per[inner]["min_terrain_clearance_m"] >= p.scenario.limits.ground_clearance_m
