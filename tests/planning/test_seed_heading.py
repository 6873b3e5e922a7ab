"""The built-in seed plans in the ``heading`` frame: the formation turns with its path.

References: the leader's ground track from finite differences of its sampled positions
(not the plan's velocity states), and the slot geometry of the scenario.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from gpmform.planning import plan

FULL = os.environ.get("GPMFORM_FULL") == "1"


@pytest.fixture(scope="module")
def seed_plan():
    return plan("seed")


def _track(t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground-track angle and horizontal speed from central differences of positions."""
    v = np.gradient(p[:, 0:2], t, axis=0)
    return np.unwrap(np.arctan2(v[:, 1], v[:, 0])), np.hypot(v[:, 0], v[:, 1])


#: the seed's transformed plan as docs/formulations.md states it (J, IPOPT iterations over
#: its solves, nodes of the verified mesh): a change to the seed's NLP, its guess or the
#: planner's stages that moves them is deliberate, and updates the docs and these numbers
SEED_J, SEED_ITERATIONS, SEED_NODES = 51339.300924292154, 90, 419


def test_seed_plans_verified_in_the_heading_frame(seed_plan):
    assert seed_plan.summary["formation_frame"] == "heading"
    assert seed_plan.summary["status"] == "verified", seed_plan.summary["checks"]


def test_the_seeds_plan_is_the_documented_one(seed_plan):
    s = seed_plan.summary
    assert s["objective"] == pytest.approx(SEED_J, rel=1e-9)
    assert (s["iterations"], s["nodes"]) == (SEED_ITERATIONS, SEED_NODES)


def test_follower_vectors_turn_with_the_path_and_keep_their_lengths(seed_plan):
    p = seed_plan
    scn = p.scenario
    t, x = p.t, p.states
    track, speed = _track(t, x[0, :, 0:3])
    moving = (t >= scn.formation.align_after_s) & (speed > 2.0)
    # the path turns: otherwise the rotation test below could not fail
    assert np.ptp(track[moving]) > np.radians(20.0)
    # allowed angle between yaw and track after alignment: asin(max_sideslip / speed)
    slack = np.arcsin(np.minimum(scn.formation.max_sideslip_mps / speed[moving], 1.0))
    slots = p.model.slots
    tol = scn.formation.tolerance_m
    for i in range(1, len(slots)):
        d = x[i, :, 0:2] - x[0, :, 0:2]
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        slot_ang = np.arctan2(slots[i, 1], slots[i, 0])
        off = ang[moving] - track[moving] - slot_ang
        off = (off + np.pi) % (2 * np.pi) - np.pi
        # the vector to follower i keeps its angle to the track within the sideslip
        # (plus 1e-2 rad for the finite-difference track at 20 Hz)
        assert np.all(np.abs(off) <= slack + 1e-2), (i, np.abs(off).max())
        # and its length: the slot's, within the formation tolerance
        r = np.linalg.norm(d, axis=1)
        np.testing.assert_allclose(r, np.linalg.norm(slots[i, 0:2]), atol=tol)
    # the leader's yaw follows its track (within the same sideslip bound)
    yaw_off = (x[0, moving, 8] - track[moving] + np.pi) % (2 * np.pi) - np.pi
    assert np.all(np.abs(yaw_off) <= slack + 1e-2)


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="the joint seed plan takes minutes; GPMFORM_FULL=1")
def test_joint_seed_verifies_within_one_percent(seed_plan):
    j = plan("seed", formulation="joint")
    assert j.summary["status"] == "verified", j.summary["checks"]
    gap = abs(seed_plan.summary["objective"] - j.summary["objective"]) / j.summary["objective"]
    assert gap <= 0.01


def _sideslip(x: np.ndarray) -> np.ndarray:
    """Ground velocity across the leader's yaw [m/s] of sampled leader states (M, 12)."""
    return -np.sin(x[:, 8]) * x[:, 3] + np.cos(x[:, 8]) * x[:, 4]


def test_sideslip_stays_in_its_funnel(seed_plan):
    """On the dense grid, with the velocity from finite differences of the positions:
    |v_side| <= b(t) = b + (sqrt(2) v_max - b)(1 - t/t_a) before t_a, b after, and the
    bound is used. The NLP bounds it at the nodes only: between them the polynomials may
    pass it by a few percent (5 % allowed here, with the 20 Hz differences)."""
    scn = seed_plan.scenario
    fm, v_max = scn.formation, scn.limits.velocity_mps
    t, x = seed_plan.t, seed_plan.states[0].copy()
    x[:, 3:5] = np.gradient(x[:, 0:2], t, axis=0)
    allowed = fm.max_sideslip_mps + (np.sqrt(2) * v_max - fm.max_sideslip_mps) * np.maximum(
        0.0, 1.0 - t / fm.align_after_s
    )
    ratio = np.abs(_sideslip(x)) / allowed
    assert ratio[2:-2].max() <= 1.05
    assert ratio[t > fm.align_after_s].max() >= 0.9  # active somewhere: the check can fail


def test_a_replan_after_alignment_keeps_the_aligned_sideslip(seed_plan):
    """The re-plan's clock starts at t_now; its sideslip bound is the mission's, b after
    align_after_s (not a funnel reopened at t_now)."""
    from gpmform.replan import Replanner

    scn = seed_plan.scenario
    t_now = 100.0
    assert t_now > scn.formation.align_after_s
    q = Replanner(seed_plan).replan(t_now, wind_bias=(0.5, -0.5, 0.0))
    assert q.summary["status"] == "verified"
    side = np.abs(_sideslip(q.states[0]))
    assert side.max() <= 1.05 * scn.formation.max_sideslip_mps
