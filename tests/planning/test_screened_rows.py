"""Screened follower rows (``heading`` frame): the follower thrust and attitude rows are
held out of the NLP and checked on the solution.

References: the NLP with every row (an inactive family changes neither the optimum nor its
multipliers, so both NLPs must give the same solution), and the scenario's own pitch bound
on the plan's sampled follower attitudes.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gpmform import ocp
from gpmform.formation import build_model, build_transformed
from gpmform.formation.guess import guess_function
from gpmform.formation.transformed import SCREENABLE, screened_margins
from gpmform.options import stage_options
from gpmform.planning import formation_samples, initial_guess, plan, planning_mesh
from gpmform.scenario import load_scenario

SHARP = Path(__file__).parents[1] / "data" / "sharp_turn.toml"


def _first_mesh_solution(model, screened):
    prob = build_transformed(model, planning_mesh(model.scenario), screened=screened)
    tg, xg, ug = initial_guess(model)
    prob.phases[0].set_guess(function=guess_function(tg, xg, ug))
    return ocp.solve(prob, "ipopt", stage_options("first", "ipopt", {}))


def test_screened_nlp_has_the_full_nlps_solution():
    """Sharp turn, first mesh: with and without the screened rows, the same optimum (J to
    1e-7 relative; states to 1e-3 of their ranges, IPOPT's tolerance 1e-7 leaves about
    1e-4 in the weakly determined v_z); the held-out rows are inactive (their margin on
    the NLP's nodes is large), and the full NLP has more rows. The bounds the check uses
    are the rows' own."""
    model = build_model(load_scenario(SHARP))
    full = _first_mesh_solution(model, ())
    held = _first_mesh_solution(model, SCREENABLE)
    assert full.success and held.success
    assert held.stats["n_constraints"] < full.stats["n_constraints"]
    np.testing.assert_allclose(held.objective, full.objective, rtol=1e-7)
    xf, xh = full.phase().x_nodes, held.phase().x_nodes
    scale = np.maximum(np.ptp(xf, axis=0), 1e-3)
    np.testing.assert_array_less(np.abs(xh - xf).max(axis=0) / scale, 1e-3)
    for name in SCREENABLE:
        rows = full.path_constraint(name)
        span = np.where(np.isfinite(rows["lower"]), rows["upper"] - rows["lower"], rows["upper"])
        slack = np.minimum(rows["value"] - rows["lower"], rows["upper"] - rows["value"])
        assert np.min(slack / span) > 0.1, name
    # the margins of screened_margins are measured to the rows' bounds: at the nodes they
    # equal the rows' own slack
    att = full.path_constraint("follower_attitude")
    u1 = full.path_constraint("follower_thrust")
    ps = full.phase()
    x, u, xd = ps.interpolate(ps.t_nodes, derivative=True)
    states, controls, _ = formation_samples(
        model, ps.t_nodes, x, u, xd, ps.control_rate(ps.t_nodes)
    )
    m = screened_margins(model, states, controls)
    span_u1 = float(np.ptp(model.control_bounds[0]))
    np.testing.assert_allclose(
        m["follower_thrust"], np.min(u1["upper"] - u1["value"]) / span_u1, rtol=1e-9
    )
    lo, hi = att["lower"], att["upper"]
    rel = np.minimum(att["value"] - lo, hi - att["value"]) / (hi - lo)
    np.testing.assert_allclose(m["follower_attitude"], np.min(rel), rtol=1e-9)


@pytest.fixture(scope="module")
def tight_pitch_plan():
    """The sharp turn with Table 2's pitch bound at 14 deg: below the 15.0 deg the outer
    follower reaches with its attitude rows held out (14.6 deg the leader)."""
    scn = load_scenario(SHARP)
    return plan(replace(scn, limits=replace(scn.limits, pitch_deg=14.0)))


def test_a_held_out_family_near_its_bound_goes_back_into_the_nlp(tight_pitch_plan):
    p = tight_pitch_plan
    assert p.summary["screened_rows"] == {
        "held_out": ["follower_thrust", "follower_rates"],
        "restored": ["follower_attitude"],
    }
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    # the solves before the rows came back count in the summary
    hist = p.solution.stats["refinement"]
    assert p.summary["iterations"] > sum(h["iterations"] for h in hist)
    assert p.summary["mesh_iterations"] > len(hist)
    pitch_max = np.radians(14.0)
    followers = p.states[1:, :, 7]
    assert np.max(np.abs(followers)) <= pitch_max * (1 + 1e-6)
    # the bound is reached (within the NLP's bound_margin), so the rows were needed
    assert np.max(np.abs(followers)) >= pitch_max * (1 - 2 * p.scenario.solver.bound_margin)
    # the margins function agrees: attitude at its bound, thrust far from it
    m = screened_margins(p.model, p.states, p.controls)
    assert m["follower_attitude"] < 0.01 and m["follower_thrust"] > 0.2


def test_only_screenable_families_can_be_held_out():
    scn = load_scenario(SHARP)
    with pytest.raises(ValueError, match="screenable"):
        build_transformed(build_model(scn), planning_mesh(scn), screened=("follower_velocity",))


def test_a_failed_restore_keeps_the_verified_plan_without_the_rows(monkeypatch):
    """Pitch bound 15.5 deg: the outer follower's 15.0 deg is inside it but within 5 % of
    the span, so the attitude rows go back in once the plan without them verifies; that
    solve is made to fail (one IPOPT iteration: the options of the second "refined"
    stage, the first being the refinement's restarts), and the plan without them,
    verified and inside every bound, is kept."""
    import gpmform.planning as planning

    real = planning.stage_options
    calls = []

    def restore_fails(stage, solver="ipopt", user=None):
        opts = real(stage, solver, user)
        calls.append(stage)
        return {**opts, "max_iter": 1} if calls.count("refined") > 1 else opts

    scn = load_scenario(SHARP)
    scn = replace(scn, limits=replace(scn.limits, pitch_deg=15.5))
    monkeypatch.setattr(planning, "stage_options", restore_fails)
    p = plan(scn)
    assert calls.count("refined") == 2  # the restore was tried
    assert p.status == "verified"
    assert p.summary["screened_rows"] == {
        "held_out": ["follower_thrust", "follower_attitude", "follower_rates"],
        "restored": [],
    }
    m = screened_margins(p.model, p.states, p.controls)
    assert 0.0 <= m["follower_attitude"] < 0.05
    # the failed solve's iteration counts too
    hist = p.solution.stats["refinement"]
    assert p.summary["iterations"] == sum(h["iterations"] for h in hist) + 1
