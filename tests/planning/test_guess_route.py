"""The guess builder's route: never a refusal the formation could fly, and a note when it
routes around a gap a smaller formation could pass (tests/data/gap.toml's two peaks)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gpmform.formation import build_model
from gpmform.planning import PlanningError, _guess_disks, _guess_path, _z_cruise, precheck
from gpmform.scenario import load_scenario

GAP = Path(__file__).parents[1] / "data" / "gap.toml"
TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _gap(**formation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the seed vehicle's figure-of-merit note
        scn = load_scenario(GAP)
    fm = {"scale_min": 1.0, "frame": "world", **formation}
    lim = replace(scn.limits, yaw_deg=90.0)  # the world frame's absolute yaw takes 45 deg
    return scn, replace(scn, formation=replace(scn.formation, **fm), limits=lim)


def test_a_goal_inside_a_widened_disk_but_clear_of_every_keep_out_plans():
    """The goal 27 m from a peak: inside the formation-widened guess disk (33.9 m) while
    every vehicle clears the keep-out; the guess falls back to the leader's route and
    says so, the pre-check passes."""
    _, scn = _gap()
    peak = scn.terrain.peaks[1]
    goal = (peak.x_m + 27.0 * math.cos(0.3), peak.y_m + 27.0 * math.sin(0.3), 4.0)
    scn = replace(scn, mission=replace(scn.mission, goal_m=goal))
    m = build_model(scn)
    widened = _guess_disks(m, _z_cruise(m))
    assert any(math.hypot(goal[0] - d.x_m, goal[1] - d.y_m) < d.radius_m for d in widened)
    precheck(m)  # every vehicle's goal clears the keep-outs: no refusal
    path, note = _guess_path(m)
    assert "leader's own route" in note and "lies inside the keep-out disk" in note
    np.testing.assert_allclose(path.points[-1], goal[:2])


def test_a_detour_around_a_gap_names_scale_min():
    """A rigid heading-frame line that could contract through the gap is told so; the
    same in the world frame (which cannot contract) and tiny's mere widening are not."""
    _, scn = _gap(frame="heading")
    path, note = _guess_path(build_model(scn))
    own, none = _guess_path(build_model(scn), leader_only=True)
    assert path.length_m > 1.5 * own.length_m and none == ""
    assert "formation.scale_min" in note and f"{path.length_m:.0f} m" in note
    _, world = _gap()
    assert _guess_path(build_model(world))[1] == ""
    assert _guess_path(build_model(load_scenario(TINY)))[1] == ""


def test_a_contracting_formation_gets_no_detour_note():
    """With scale_min < 1 the guess disks are already those of the smallest formation."""
    base, _ = _gap()
    _, note = _guess_path(build_model(base))
    assert note == ""


def test_a_ring_the_leader_alone_cannot_leave_is_refused_naming_the_mission():
    """Eight peaks in a ring of 30 m about the goal (leader disks of 20.9 m overlap):
    refused with mission keys."""
    _, scn = _gap()
    gx, gy = scn.mission.goal_m[:2]
    pk = scn.terrain.peaks[0]
    ring = tuple(
        replace(pk, x_m=gx + 30.0 * math.cos(a), y_m=gy + 30.0 * math.sin(a))
        for a in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
    )
    scn = replace(scn, terrain=replace(scn.terrain, peaks=ring))
    with pytest.raises(
        PlanningError, match=r"no obstacle-free route for the leader.*mission\.start_m"
    ):
        _guess_path(build_model(scn))
