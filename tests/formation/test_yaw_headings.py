"""Yaw for every heading: the yaw band, scale and start built for any track and yaw limit.

The reference for the plans is the problem's rotational symmetry: with a flat base
terrain, a mission turned about the start by an angle (goal, peaks, wind azimuths turned
with it, the start yaw "track") is the same problem in turned axes, so its J must equal
the unturned mission's, in all four quadrants and across +-180 deg.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from gpmform.formation import build_model
from gpmform.formation.model import wrap_angle
from gpmform.formation.transformed import state_scales
from gpmform.planning import plan, precheck
from gpmform.scenario import load_scenario, scenario_from_dict

#: a short heading-frame mission east, a peak beside the route, a cross wind
BASE = {
    "name": "yaw-east",
    "mission": {
        "duration_s": 40.0,
        "start_m": [0.0, 0.0, 3.0],
        "start_attitude_deg": [0.0, 0.0, "track"],
        "goal_m": [100.0, 0.0, 3.0],
    },
    "formation": {
        "shape": "line",
        "n_vehicles": 3,
        "spacing_m": 5.0,
        "frame": "heading",
        "align_after_s": 8.0,
        "yaw_accel_weight": 1e5,
    },
    "limits": {"ceiling_m": 8.0},
    "wind": {"steady": {"speed_mps": 1.5, "azimuth_deg": 80.0}},
    "terrain": {
        "base": {"amplitude_m": 0.0},
        "peaks": [{"x_m": 50.0, "y_m": 12.0, "height_m": 4.0, "sigma_x_m": 10.0, "sigma_y_m": 8.0}],
    },
    "solver": {"segments": 6, "order": 6, "max_mesh_iterations": 2},
}


def turned(d: dict, deg: float, **formation) -> dict:
    """``d`` turned by ``deg`` about its start (goal, peaks and wind azimuths)."""
    out = copy.deepcopy(d)
    out["name"] = f"yaw-{deg:g}"
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))

    def rot(x, y):
        return [round(c * x - s * y, 9), round(s * x + c * y, 9)]

    m = out["mission"]
    m["goal_m"][:2] = rot(*m["goal_m"][:2])
    for pk in out["terrain"]["peaks"]:
        pk["x_m"], pk["y_m"] = rot(pk["x_m"], pk["y_m"])
        if pk["sigma_x_m"] != pk["sigma_y_m"]:  # keep the peak round under rotation
            pk["sigma_y_m"] = pk["sigma_x_m"]
    for comp in out["wind"].values():
        comp["azimuth_deg"] = comp["azimuth_deg"] + deg
    out["formation"].update(formation)
    return out


def test_wrap_angle_maps_whole_turns_into_one_turn():
    for a in (-7.0, -math.pi, -1.0, 0.0, 2.0, math.pi, 9.5):
        w = wrap_angle(a)
        assert -math.pi <= w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


@pytest.mark.parametrize("deg", [45.0, 135.0, -135.0, -45.0, 180.0, -170.0])
@pytest.mark.parametrize("frame", ["heading", "world"])
def test_yaw_band_scale_and_start_for_any_heading(deg, frame):
    scn = scenario_from_dict(turned(BASE, deg, frame=frame))
    model = build_model(scn)
    lo, hi = model.state_bounds[8]
    chi = model.heading_ref
    half = math.radians(scn.limits.yaw_deg)
    if frame == "heading":  # about the track, the start on it
        assert math.isclose(hi - lo, 2 * half)
        assert math.isclose(0.5 * (lo + hi), chi, abs_tol=1e-12)
        assert math.isclose(model.start_yaw, chi, abs_tol=1e-12)
        assert math.isclose(math.cos(chi), math.cos(math.radians(deg)), abs_tol=1e-9)
    else:  # absolute, the "track" start clipped into it
        assert (lo, hi) == (-half, half)
        assert lo <= model.start_yaw <= hi
    # every scale is positive (the yaw's is the larger bound's magnitude)
    scales = state_scales(model)
    assert np.all(scales > 0)
    assert math.isclose(scales[8], max(abs(lo), abs(hi)))
    precheck(model)  # plannable as given


def test_a_numeric_start_yaw_is_taken_within_half_a_turn_of_the_heading():
    # heading 170 deg, band [110, 230]: -170 deg is 190 deg, inside it
    d = turned(BASE, 170.0)
    d["mission"]["start_attitude_deg"] = [0.0, 0.0, -170.0]
    model = build_model(scenario_from_dict(d))
    assert math.isclose(math.degrees(model.start_yaw), 190.0, abs_tol=1e-9)
    lo, hi = np.degrees(model.state_bounds[8])
    assert math.isclose(lo, 110.0, abs_tol=1e-9) and math.isclose(hi, 230.0, abs_tol=1e-9)


def test_a_start_yaw_off_the_band_widens_it_in_the_heading_frame():
    # the seed's start yaw 0 on a track of -135 deg: the band [-195, -75] reaches 0
    d = turned(BASE, -135.0)
    d["mission"]["start_attitude_deg"] = [0.0, 0.0, 0.0]
    model = build_model(scenario_from_dict(d))
    lo, hi = np.degrees(model.state_bounds[8])
    assert math.isclose(lo, -195.0, abs_tol=1e-9) and math.isclose(hi, 0.0, abs_tol=1e-9)
    assert model.start_yaw == 0.0
    precheck(model)


def test_world_frame_start_yaw_outside_the_bound_names_the_key():
    d = turned(BASE, 0.0, frame="world")
    d["mission"]["start_attitude_deg"] = [0.0, 0.0, 90.0]
    from gpmform.planning import PlanningError

    with pytest.raises(PlanningError, match=r"mission\.start_attitude_deg\[2\].*track"):
        precheck(build_model(scenario_from_dict(d)))


@pytest.fixture(scope="module")
def east():
    return plan(scenario_from_dict(turned(BASE, 0.0)))


@pytest.mark.parametrize("deg", [135.0, -100.0, 180.0])
def test_turned_missions_plan_to_the_same_energy(east, deg):
    """J of the turned mission equals the unturned one's (rotational symmetry): the same
    NLP in turned axes, so the same iterates up to rounding (measured: within 1e-11
    relative; asserted to 1e-8)."""
    p = plan(scenario_from_dict(turned(BASE, deg)))
    assert east.summary["status"] == "verified"
    assert p.summary["status"] == "verified", p.summary["verification"]
    assert math.isclose(p.summary["objective"], east.summary["objective"], rel_tol=1e-8)
    # the leader's yaw ends near the turned track, not a whole turn away
    assert abs(wrap_angle(p.states[0, -1, 8] - math.radians(deg))) < math.radians(30)
    assert abs(p.states[0, -1, 8] - p.model.heading_ref) < math.radians(30)


@pytest.mark.parametrize(("frame", "formulation"), [("world", "transformed"), ("heading", "joint")])
def test_negative_headings_plan_in_both_frames_and_formulations(east, frame, formulation):
    d = turned(BASE, -135.0, frame=frame)
    d["solver"]["formulation"] = formulation
    p = plan(scenario_from_dict(d))
    assert p.summary["status"] == "verified", p.summary["verification"]
    ref = plan(scenario_from_dict(turned(BASE, 0.0, frame=frame))) if frame == "world" else east
    # world frame: J is not invariant (the yaw bound is absolute, though inactive here:
    # measured 9e-7 apart); the joint optimum lies below the transformed one, within its
    # formation tolerance's worth (measured 3e-5)
    assert math.isclose(p.summary["objective"], ref.summary["objective"], rel_tol=1e-4)


def test_the_scenario_state_bounds_carry_the_yaw_band():
    """gpmform.scenario.heading.state_bounds, what plan folders and the report's Fig. 4
    draw: the seed's heading-frame band 45 +- 60 deg, and the world frame's absolute one;
    the other rows are Table 2's."""
    from gpmform.scenario.heading import state_bounds

    scn = load_scenario("seed")
    sb = state_bounds(scn)
    np.testing.assert_allclose(np.degrees(sb[8]), [-15.0, 105.0], atol=1e-9)
    np.testing.assert_array_equal(
        np.delete(sb, 8, axis=0), np.delete(scn.limits.state_bounds(), 8, axis=0)
    )
    world = replace(scn, formation=replace(scn.formation, frame="world"))
    np.testing.assert_allclose(np.degrees(state_bounds(world)[8]), [-60.0, 60.0], atol=1e-9)
