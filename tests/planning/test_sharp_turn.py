"""The sharp-turn scenario (``tests/data/sharp_turn.toml``): a line abreast turning with its
leader (``frame = "heading"``). The outer follower flies fastest in the turn, and its Table 2
speed bound is the constraint that binds, while the leader's own bound does not.

The speeds are recomputed here from the plan's sampled positions (each follower's position
rebuilt as p_L + R_z(psi_L) r_i and differentiated by central differences), independently of
the derived follower velocity the planner uses; the NLP's own rows and multipliers are read
from the solution (``Solution.path_constraint``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gpmform import plan
from gpmform.formation.geometry import extreme_slots

SHARP = Path(__file__).parents[1] / "data" / "sharp_turn.toml"


@pytest.fixture(scope="module")
def turn_plan():
    p = plan(SHARP)
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    assert p.summary["formation_frame"] == "heading"
    # the follower thrust, attitude and rate rows stay out: far from their bounds here
    assert p.summary["screened_rows"] == {
        "held_out": ["follower_thrust", "follower_attitude", "follower_rates"],
        "restored": [],
    }
    return p


def _slot_positions(leader: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """p_L + R_z(psi_L) r of leader states (M, 12): (M, 3), written out with NumPy."""
    c, s = np.cos(leader[:, 8]), np.sin(leader[:, 8])
    return leader[:, 0:3] + np.stack(
        (c * slot[0] - s * slot[1], s * slot[0] + c * slot[1], np.full_like(c, slot[2])), axis=1
    )


def _central(y: np.ndarray, h: float) -> np.ndarray:
    return (y[2:] - y[:-2]) / (2.0 * h)


def test_the_outer_followers_speed_binds_and_the_leaders_does_not(turn_plan):
    p = turn_plan
    m = p.model
    v_max = p.scenario.limits.velocity_mps
    h = p.t[1] - p.t[0]
    lead = p.states[0]
    # per-axis speed ratios from finite differences of positions (error ~ h^2/6 |p'''|,
    # below 1e-3 m/s at 20 Hz here)
    ratio = []
    for i, slot in enumerate(m.slots):
        pos = _slot_positions(lead, slot)
        np.testing.assert_allclose(p.states[i][:, 0:3], pos, atol=1e-9)
        ratio.append(np.max(np.abs(_central(pos[:, 0:2], h)), axis=1) / v_max)
    ratio = np.array(ratio)  # (V, M - 2)
    peak = ratio.max(axis=1)
    binding = int(np.argmax(peak))
    k = int(np.argmax(ratio[binding]))
    # the follower's margin to its limit is below 1 % (and it is not exceeded beyond the
    # verification's bound tolerance); the leader's is clearly larger, the inner one's more
    assert binding != 0
    assert 0.0 <= 1.0 - peak[binding] < 0.01, peak
    assert peak[binding] <= 1.0 + p.scenario.verification.max_bound_violation / v_max
    assert 1.0 - peak[0] > 0.05, peak
    others = [i for i in range(1, m.n_vehicles) if i != binding]
    assert all(1.0 - peak[i] > 1.0 - peak[0] for i in others), peak
    # it binds in the turn, on the outside: the leader turns left (yaw rate from
    # differences of its sampled yaw), and the binding slot is to its right
    yaw_rate = _central(lead[:, 8], h)[k]
    assert yaw_rate > 0.02
    assert m.slots[binding][1] < 0.0
    # the verification's per-vehicle report agrees with this independent computation
    reported = [v["max_speed_ratio"] for v in p.summary["per_vehicle"]]
    np.testing.assert_allclose(reported, peak, atol=2e-3)


def test_the_nlp_active_row_is_the_outer_followers_velocity(turn_plan):
    """The follower_velocity rows (per follower: vx, vy) at the collocation nodes: the
    outer follower's reach their bound with a nonzero multiplier; the inner follower's are
    inactive; and the row values are the finite-difference velocity of the rotated slot."""
    p = turn_plan
    m = p.model
    sol = p.solution
    ps = sol.phase()
    rows = sol.path_constraint("follower_velocity")
    # rows (vx, vy) of each follower on the slots' hull, in slot order
    hull = [i for i in extreme_slots(m.slots) if i > 0]
    assert hull == [1, 2]  # both ends of the line: every follower has rows here
    assert rows["value"].shape == (ps.t_nodes.size, 2 * len(hull))
    bound = p.scenario.limits.velocity_mps * (1.0 - p.scenario.solver.bound_margin)
    np.testing.assert_allclose(rows["upper"], bound, rtol=1e-12)
    # the row values against central differences of p_L + R r_i on the leader's polynomials
    d = 1e-4
    for f, slot in enumerate(m.slots[hull]):
        ahead = _slot_positions(ps.interpolate(ps.t_nodes + d)[0], slot)
        behind = _slot_positions(ps.interpolate(ps.t_nodes - d)[0], slot)
        v_fd = (ahead - behind)[:, 0:2] / (2 * d)
        np.testing.assert_allclose(rows["value"][:, 2 * f : 2 * f + 2], v_fd, atol=1e-5)
    outer = int(np.argmin(m.slots[hull, 1]))  # the right-hand follower (index among rows)
    inner = 1 - outer
    val = rows["value"][:, 2 * outer : 2 * outer + 2]
    lam = rows["multiplier"][:, 2 * outer : 2 * outer + 2]
    at_bound = np.abs(val) > bound * (1.0 - 1e-4)  # interior point: at the bound to ~1e-5
    assert at_bound.sum() >= 3, np.abs(val).max() / bound
    # CasADi's sign: > 0 at the upper bound, < 0 at the lower
    assert np.all(lam[at_bound] * np.sign(val[at_bound]) > 1e-6), lam[at_bound]
    lam_inner = rows["multiplier"][:, 2 * inner : 2 * inner + 2]
    assert np.max(np.abs(lam_inner)) < 1e-3 * np.max(np.abs(lam))
    # the leader's own velocity never comes near its bound at the nodes
    assert np.max(np.abs(ps.x_nodes[:, 3:5])) < 0.95 * p.scenario.limits.velocity_mps


@pytest.mark.slow
def test_the_joint_plan_binds_the_same_follower(turn_plan):
    """Every vehicle with its own dynamics (joint, warm-started from the transformed plan):
    it verifies within 1 % of the transformed J, and the outer follower's own velocity
    (finite differences of its own positions) is again the one at its limit."""
    jo = plan(SHARP, formulation="joint")
    assert jo.status == "verified", [c.as_dict() for c in jo.checks if not c.passed]
    gap = (turn_plan.summary["objective"] - jo.summary["objective"]) / jo.summary["objective"]
    assert abs(gap) <= 0.01
    h = jo.t[1] - jo.t[0]
    v_max = jo.scenario.limits.velocity_mps
    peak = np.array(
        [np.max(np.abs(_central(jo.states[i][:, 0:2], h))) / v_max for i in range(jo.n_vehicles)]
    )
    outer = 1 + int(np.argmin(jo.model.slots[1:, 1]))
    assert int(np.argmax(peak)) == outer
    assert 1.0 - peak[outer] < 0.01 and 1.0 - peak[0] > 0.05, peak
