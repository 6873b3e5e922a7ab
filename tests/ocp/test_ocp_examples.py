"""The worked examples against their published answers, under every solver.

References
----------
brachistochrone  t_f* = 1.8016031225 s: the cycloid through (0, 10) and (10, 5) m with
                 g = 9.80665 (Dymos ``test_ex_brachistochrone.py`` uses 1.8016); H = -1.
Bryson-Denham    J* = 4 / (9 l) = 4 for l = 1/9 (Bryson & Ho 1975, sec. 3.11).
Moon lander      J* = integral of T: free fall, then full thrust to h = v = 0. Computed
                 here in closed form (:func:`moon_lander_reference`), = 1.4203126.
Gong-Kang-Ross   J* = 3.35, lambda1 = 4, lambda2 = 64 / (2 + t)^3 (Gong, Kang & Ross 2006).
Orbit raising    r(t_f)* = 1.5252777 (Bryson & Ho 1975, sec. 2.7).
Goddard rocket   h(t_f)* = 18550.872 ft, three phases with a singular arc (GPOPS-II
                 ``goddardRocket``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gpmform import ocp
from gpmform.examples import (
    EXAMPLES,
    brachistochrone,
    bryson_denham,
    goddard,
    gong_kang_ross,
    moon_lander,
    orbit_raising,
)

SOLVERS = ["ipopt", "sqp"]


def moon_lander_reference(
    h0: float = 1.0, v0: float = -0.783, g: float = 1.0, e: float = 2.349, t_max: float = 1.227
) -> tuple[float, float, float]:
    """Fuel, switch time and final time of the bang-bang Moon landing (m0 = 1).

    After free fall to (h1, v1) at t_s, full thrust for tau gives, with a = T / E,
    ``v = v1 - g tau - E ln(1 - a tau)`` and
    ``h = h1 + v1 tau - g tau^2 / 2 + E (tau + (1 - a tau) ln(1 - a tau) / a)``.
    For each t_s the burn ends when v = 0; t_s is then chosen so that h = 0 there.
    """
    a = t_max / e

    def burn(ts: float) -> tuple[float, float]:
        h1, v1 = h0 + v0 * ts - 0.5 * g * ts**2, v0 - g * ts

        def v(tau: float) -> float:
            return v1 - g * tau - e * math.log(1 - a * tau)

        tau = brentq(v, 1e-12, (1 - 1e-12) / a)
        lg = math.log(1 - a * tau)
        h = h1 + v1 * tau - 0.5 * g * tau**2 + e * (tau + (1 - a * tau) * lg / a)
        return h, tau

    ts = brentq(lambda s: burn(s)[0], 0.0, 1.0, xtol=1e-15)
    tau = burn(ts)[1]
    return t_max * tau, ts, ts + tau


def test_moon_lander_reference_is_the_published_value():
    j, ts, tf = moon_lander_reference()
    assert abs(j - 1.4203126) < 1e-7
    assert 0 < ts < tf


@pytest.mark.parametrize("solver", SOLVERS)
def test_brachistochrone_single_20_node_interval(solver):
    prob = brachistochrone(nodes=20, segments=1)
    sol = ocp.Transcription(prob, solver).solve()
    assert sol.success, sol.status
    assert sol.stats["nodes"] == 20
    assert abs(sol.final_time - 1.8016031225) < 1e-7
    # minimum time, no running cost, time-invariant: H = -1 along the whole arc
    np.testing.assert_allclose(sol.phase().hamiltonian_nodes, -1.0, atol=1e-5)


@pytest.mark.parametrize("solver", SOLVERS)
def test_bryson_denham_with_mesh_refinement(solver):
    ex = EXAMPLES["bryson_denham"]
    sol = ocp.solve(bryson_denham(), solver, refine=ex.refine)
    assert sol.success, sol.status
    assert abs(sol.objective - 4.0) < 1e-4
    assert len(sol.stats["refinement"]) > 1


@pytest.mark.parametrize("solver", SOLVERS)
def test_moon_lander_with_mesh_refinement(solver):
    j_ref, _, tf_ref = moon_lander_reference()
    ex = EXAMPLES["moon_lander"]
    sol = ocp.solve(moon_lander(), solver, refine=ex.refine)
    assert sol.success, sol.status
    assert abs(sol.objective - 1.4203126) < 1e-5
    assert abs(sol.objective - j_ref) < 1e-5
    assert abs(sol.final_time - tf_ref) < 1e-4


@pytest.mark.parametrize("solver", SOLVERS)
def test_gong_kang_ross_costates(solver):
    sol = ocp.Transcription(gong_kang_ross(nodes=20), solver).solve()
    assert sol.success, sol.status
    assert abs(sol.objective - 3.35) < 1e-8
    ps = sol.phase()
    t = ps.t_nodes
    np.testing.assert_allclose(ps.costate_nodes[:, 0], 4.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ps.costate_nodes[:, 1], 64 / (2 + t) ** 3, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ps.costate_t0, [4.0, 8.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ps.costate_tf, [4.0, 1.0], rtol=0, atol=1e-6)
    # the state and control closed forms too
    np.testing.assert_allclose(ps.x_nodes[:, 1], 4 / (2 + t) ** 2, atol=1e-7)
    np.testing.assert_allclose(ps.u_nodes[:, 0], -8 / (2 + t) ** 3, atol=1e-6)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_solvers_agree(name):
    ex = EXAMPLES[name]
    j = {s: ocp.solve(ex.build(), s, refine=ex.refine).objective for s in SOLVERS}
    assert abs(j["ipopt"] - j["sqp"]) < 1e-5 * max(1.0, abs(ex.objective))


@pytest.mark.parametrize("solver", SOLVERS)
def test_orbit_raising_reaches_the_published_radius(solver):
    sol = ocp.solve(orbit_raising(), solver)
    assert sol.success, sol.status
    assert abs(sol.objective - 1.5252777) / 1.5252777 < 1e-6
    ps = sol.phase()
    # the end orbit is circular, the thrust direction a unit vector at every node
    assert abs(ps.final_state[2]) < 1e-8
    assert abs(ps.final_state[3] - 1 / math.sqrt(ps.final_state[0])) < 1e-8
    np.testing.assert_allclose(np.hypot(ps.u_nodes[:, 0], ps.u_nodes[:, 1]), 1.0, atol=1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
def test_goddard_three_phases_reach_the_published_altitude(solver):
    sol = ocp.solve(goddard(), solver)
    assert sol.success, sol.status
    assert abs(sol.objective - 18550.872) / 18550.872 < 1e-5
    boost, singular, coast = (sol.phase(n) for n in ("boost", "singular", "coast"))
    # linked phases: each starts where and when the previous ends
    for a, b in ((boost, singular), (singular, coast)):
        assert b.t0 == pytest.approx(a.tf, abs=1e-8)
        np.testing.assert_allclose(b.x_points[0], a.final_state, rtol=1e-8, atol=1e-6)
    # the singular arc's thrust lies strictly between its bounds, the coast ends at m = 1
    assert 0.0 < singular.u_nodes.min() and singular.u_nodes.max() < 193.044
    assert coast.final_state[2] == pytest.approx(1.0, abs=1e-9)


def test_a_failing_sqp_reports_failure_and_no_objective():
    """Two SQP iterations cannot raise the orbit: the status says so, the objective is NaN
    and the last iterate's value is labelled as such."""
    sol = ocp.solve(orbit_raising(), "sqp", {"max_iter": 2})
    assert not sol.success
    assert sol.status != "Solve_Succeeded"
    assert math.isnan(sol.objective) and math.isnan(sol.stats["objective"])
    assert sol.stats["last_iterate"] is True
    assert math.isfinite(sol.stats["last_objective"])
    assert abs(sol.stats["last_objective"] - 1.5252777) > 1e-3
    assert "nan" in repr(sol)
    assert math.isnan(sol.stats["refinement"][-1]["objective"])


def test_a_successful_solve_is_not_labelled_a_last_iterate():
    sol = ocp.solve(gong_kang_ross(), "ipopt")
    assert sol.success and sol.stats["last_iterate"] is False
    assert "last_objective" not in sol.stats


def test_the_sqp_budget_holds_inside_a_qp():
    """A budget far below one QP's time: IPOPT inside the QP is given the time left, so
    the solve stops at about the budget, labelled, instead of finishing its QPs."""
    budget = 0.3
    sol = ocp.Transcription(
        orbit_raising(nodes=10, segments=64), "sqp", {"max_wall_time_s": budget}
    ).solve()
    assert sol.status == "Maximum_WallTime_Exceeded"
    assert not sol.success and math.isnan(sol.objective)
    # the reference: the same NLP without a budget takes several times longer
    full = ocp.Transcription(orbit_raising(nodes=10, segments=64), "sqp").solve()
    assert full.success
    assert sol.stats["solve_time_s"] < budget + 0.5 * full.stats["solve_time_s"]
