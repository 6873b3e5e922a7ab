"""Warm re-planning on one built NLP (gpmform.replan) and its pieces."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gpmform import PlanningError, Replanner
from gpmform.scenario import load_scenario
from gpmform.wind import ForecastWind

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def replanner(tiny_plan):
    return Replanner(tiny_plan)


def test_forecast_wind_numeric_equals_symbolic_and_shifts_breakpoints():
    base = load_scenario(TINY).wind
    fw = ForecastWind(base, 12.0, (0.5, -0.25, 0.0))
    t = np.linspace(0.0, 40.0, 9)
    p = np.vstack([np.linspace(0, 160, 9), np.linspace(-5, 5, 9), np.full(9, 2.0)])
    v = fw.velocity_world(t, p)
    ref = np.asarray(base.velocity_world(t + 12.0, p)) + np.array([[0.5], [-0.25], [0.0]])
    np.testing.assert_allclose(v, ref, rtol=0, atol=1e-12)
    ts, ps = ca.SX.sym("t"), ca.SX.sym("p", 3)
    sh, b = ca.SX.sym("sh"), ca.SX.sym("b", 3)
    f = ca.Function("w", [ts, ps, sh, b], [ForecastWind(base, sh, b).velocity_world(ts, ps)])
    for k in range(t.size):
        np.testing.assert_allclose(
            np.asarray(f(t[k], p[:, k], 12.0, [0.5, -0.25, 0.0])).ravel(), v[:, k], atol=1e-12
        )
    # the gust starts at 20 s and ends at 30 s: on the re-plan clock 8 s and 18 s
    assert fw.breakpoints() == tuple(b - 12.0 for b in base.breakpoints() if b > 12.0)
    assert 8.0 in fw.breakpoints()


def test_replan_at_time_zero_reproduces_the_plan(tiny_plan, replanner):
    """Same problem (start as constants and an event row instead of bounds): same optimum."""
    fresh = Replanner(tiny_plan)
    again = fresh.replan(0.0)
    assert again.status == "verified"
    j0 = tiny_plan.summary["objective"]
    assert abs(again.summary["objective"] - j0) <= 1e-4 * j0


def test_replan_moves_start_and_takes_new_wind(tiny_plan, replanner):
    T = tiny_plan.scenario.mission.duration_s
    t_now = 0.25 * T
    x_old = tiny_plan.solution.phase().interpolate(np.array([t_now]))[0][0]
    new = replanner.replan(t_now, wind_bias=(0.4, 0.3, 0.0))
    assert new.status == "verified", [c.as_dict() for c in new.checks if not c.passed]
    ps = new.solution.phase()
    assert ps.t0 == 0.0 and abs(ps.tf - (T - t_now)) < 1e-9
    np.testing.assert_allclose(ps.x_points[0], x_old, atol=1e-7)
    goal = np.asarray(tiny_plan.scenario.mission.goal_m)
    assert np.linalg.norm(ps.x_points[-1, 0:3] - goal) < 1e-3
    assert new.summary["replan"]["t_now_s"] == t_now
    # the NLP was built once and is reused; the next re-plan is warm (multipliers)
    assert new.solution._transcription is None  # the physical-clock copy
    assert replanner._last_nlp._transcription is replanner.transcription
    later = replanner.replan(0.4 * T, wind_bias=(0.4, 0.3, 0.0))
    assert later.status == "verified"
    info = later.summary["replan"]
    assert info["warm_multipliers"] is True
    assert info["fast_iterations"] >= 1 and isinstance(info["polished"], bool)
    # a stronger head wind along the route costs energy (the route runs along +x)
    calm = Replanner(tiny_plan).replan(0.4 * T)
    head = Replanner(tiny_plan).replan(0.4 * T, wind_bias=(-1.0, 0.0, 0.0))
    assert head.summary["objective"] > calm.summary["objective"]


def test_retimed_solution_follows_the_clock(tiny_plan):
    sol = tiny_plan.solution
    r = sol.retimed(5.0, 0.5)
    a, b = sol.phase(), r.phase()
    t = np.linspace(a.t0, a.tf, 7)
    xa, ua, da = a.interpolate(t, derivative=True)
    xb, ub, db = b.interpolate(5.0 + 0.5 * t, derivative=True)
    np.testing.assert_allclose(xb, xa, atol=1e-12)
    np.testing.assert_allclose(ub, ua, atol=1e-12)
    np.testing.assert_allclose(db, da / 0.5, rtol=1e-10, atol=1e-12)
    assert abs(b.quadrature_weights.sum() - 0.5 * (a.tf - a.t0)) < 1e-9
    with pytest.raises(ValueError, match="factor must be > 0"):
        sol.retimed(0.0, 0.0)


def test_replan_bad_input(tiny_plan, replanner):
    T = tiny_plan.scenario.mission.duration_s
    with pytest.raises(PlanningError, match="t_now must be in"):
        replanner.replan(T)
    with pytest.raises(PlanningError, match="wind_bias needs 3"):
        replanner.replan(1.0, wind_bias=(1.0, 2.0))
    with pytest.raises(PlanningError, match="start_state needs the 12"):
        replanner.replan(1.0, start_state=[0.0] * 5)
