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

import functools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gpmform import ocp
from gpmform.examples import EXAMPLES, NONSMOOTH_TOL, SMOOTH_TOL, orbit_raising

SOLVERS = ["ipopt", "sqp"]

#: finer meshes than the examples' own, for the slow versions of the published-optimum test
FINER = {
    "brachistochrone": {"nodes": 40},
    "bryson_denham": {"nodes": 10, "segments": 8},
    "moon_lander": {"nodes": 8, "segments": 8},
    "gong_kang_ross": {"nodes": 40},
    "orbit_raising": {"nodes": 10, "segments": 32},
    "goddard": {"nodes": 12, "segments": 4},
}

#: the statuses a failed solve may report (never success, never empty)
FAILURES = {
    "Maximum_Iterations_Exceeded",
    "Maximum_WallTime_Exceeded",
    "Line_Search_Failed",
    "QP_Failed",
    "Invalid_Start_Point",
    "Evaluation_Failed",
}


@functools.cache
def solved(name: str, solver: str) -> ocp.Solution:
    """The example ``name`` on its own mesh and guess, solved once per test module."""
    ex = EXAMPLES[name]
    return ocp.solve(ex.build(), solver, refine=ex.refine)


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


def test_the_tolerances_are_the_stated_ones():
    bang_bang_or_singular = {"moon_lander", "goddard"}
    for name, ex in EXAMPLES.items():
        assert ex.tolerance == (NONSMOOTH_TOL if name in bang_bang_or_singular else SMOOTH_TOL)
    assert SMOOTH_TOL == 1e-6 and NONSMOOTH_TOL == 1e-5


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_published_optimum(name, solver):
    """Every example, from its own cold guess, reaches its published objective (module
    docstring) to its relative tolerance, with SQP as with IPOPT."""
    ex = EXAMPLES[name]
    sol = solved(name, solver)
    assert sol.success and sol.status == "Solve_Succeeded", sol.status
    assert ex.relative_error(sol.objective) <= ex.tolerance


@pytest.mark.slow
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_published_optimum_on_a_finer_mesh(name, solver):
    ex = EXAMPLES[name]
    sol = ocp.solve(ex.build(**FINER[name]), solver, refine=ex.refine)
    assert sol.success and sol.status == "Solve_Succeeded", sol.status
    assert ex.relative_error(sol.objective) <= ex.tolerance


@pytest.mark.parametrize("solver", SOLVERS)
def test_brachistochrone_single_20_node_interval(solver):
    sol = solved("brachistochrone", solver)
    assert sol.stats["nodes"] == 20 and len(sol.stats["refinement"]) == 1
    assert abs(sol.final_time - 1.8016031225) < 1e-7
    # minimum time, no running cost, time-invariant: H = -1 along the whole arc
    np.testing.assert_allclose(sol.phase().hamiltonian_nodes, -1.0, atol=1e-5)


@pytest.mark.parametrize("solver", SOLVERS)
def test_bryson_denham_with_mesh_refinement(solver):
    sol = solved("bryson_denham", solver)
    assert abs(sol.objective - 4.0) < 4e-6
    assert len(sol.stats["refinement"]) > 1


@pytest.mark.parametrize("solver", SOLVERS)
def test_moon_lander_with_mesh_refinement(solver):
    j_ref, _, tf_ref = moon_lander_reference()
    sol = solved("moon_lander", solver)
    assert abs(sol.objective - j_ref) < 1e-5 * j_ref
    assert abs(sol.final_time - tf_ref) < 1e-4


@pytest.mark.parametrize("solver", SOLVERS)
def test_gong_kang_ross_costates(solver):
    sol = solved("gong_kang_ross", solver)
    assert sol.stats["nodes"] == 20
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


@pytest.mark.parametrize("solver", SOLVERS)
def test_orbit_raising_ends_on_a_circular_orbit(solver):
    ps = solved("orbit_raising", solver).phase()
    # the end orbit is circular, the thrust direction a unit vector at every node
    assert abs(ps.final_state[2]) < 1e-8
    assert abs(ps.final_state[3] - 1 / math.sqrt(ps.final_state[0])) < 1e-8
    np.testing.assert_allclose(np.hypot(ps.u_nodes[:, 0], ps.u_nodes[:, 1]), 1.0, atol=1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
def test_goddard_three_linked_phases_and_a_singular_arc(solver):
    sol = solved("goddard", solver)
    boost, singular, coast = (sol.phase(n) for n in ("boost", "singular", "coast"))
    # linked phases: each starts where and when the previous ends
    for a, b in ((boost, singular), (singular, coast)):
        assert b.t0 == pytest.approx(a.tf, abs=1e-8)
        np.testing.assert_allclose(b.x_points[0], a.final_state, rtol=1e-8, atol=1e-6)
    # the singular arc's thrust lies strictly between its bounds, the coast ends at m = 1
    assert 0.0 < singular.u_nodes.min() and singular.u_nodes.max() < 193.044
    assert coast.final_state[2] == pytest.approx(1.0, abs=1e-9)


#: an IPOPT that stops at its start point: every QP of gpmform's SQP fails
_FAILING_QP = {
    "qpsol_options": {
        "nlpsol": "ipopt",
        "nlpsol_options": {"ipopt.max_iter": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"},
        "error_on_fail": False,
    }
}


def assert_labelled_failure(sol: ocp.Solution) -> None:
    """A failed solve: not success, a named failure status, a NaN objective everywhere it
    could be read as a result, the last iterate's value only under its label."""
    assert not sol.success
    assert sol.status in FAILURES, sol.status
    assert math.isnan(sol.objective) and math.isnan(sol.stats["objective"])
    assert sol.stats["last_iterate"] is True
    assert "last_objective" in sol.stats
    assert "nan" in repr(sol)
    for h in sol.stats.get("refinement", []):
        assert h["status"] == "Solve_Succeeded" or math.isnan(h["objective"])


@pytest.mark.parametrize(
    ("name", "solver", "options", "status"),
    [
        ("orbit_raising", "sqp", {"max_iter": 2}, "Maximum_Iterations_Exceeded"),
        ("goddard", "sqp", {"max_iter": 3}, "Maximum_Iterations_Exceeded"),
        ("gong_kang_ross", "sqp", _FAILING_QP, "QP_Failed"),
        ("gong_kang_ross", "sqpmethod", {"max_iter": 1}, "Maximum_Iterations_Exceeded"),
        ("goddard", "sqpmethod", {"max_iter": 3}, "Maximum_Iterations_Exceeded"),
    ],
    ids=["sqp-iterations", "sqp-three-phases", "sqp-qp-fails", "sqpmethod", "sqpmethod-goddard"],
)
def test_a_failing_sqp_reports_failure_and_labels_its_objective(name, solver, options, status):
    """Too few iterations, or QPs that all fail: the status says which, the objective is
    NaN and the last iterate's value is labelled as such (never the published one)."""
    ex = EXAMPLES[name]
    sol = ocp.solve(ex.build(), solver, options, refine=ex.refine)
    assert sol.status == status
    assert_labelled_failure(sol)
    last = sol.stats["last_objective"]
    assert not ex.relative_error(last) <= ex.tolerance


def test_a_successful_solve_is_not_labelled_a_last_iterate():
    sol = solved("gong_kang_ross", "ipopt")
    assert sol.success and sol.stats["last_iterate"] is False
    assert "last_objective" not in sol.stats


def test_the_sqp_budget_holds_inside_a_qp():
    """A budget below one QP's time: IPOPT inside the QP is given the time left, so the
    solve stops at about the budget, labelled, instead of finishing its QP. The reference:
    the same NLP's first SQP iteration alone, without a budget."""

    def run(**options):
        return ocp.Transcription(orbit_raising(nodes=10, segments=64), "sqp", options).solve()

    one = run(max_iter=1)
    budget = 0.25 * one.stats["solve_time_s"]
    sol = run(max_wall_time_s=budget)
    assert sol.status == "Maximum_WallTime_Exceeded"
    assert_labelled_failure(sol)
    assert sol.stats["solve_time_s"] < budget + 0.5 * one.stats["solve_time_s"]
