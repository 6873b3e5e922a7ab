"""Engine API: maximize, a problem-level objective, simulate(), the mesh-tolerance status
and per-phase refinement tolerances, each against a closed form or a finer mesh."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gpmform import ocp
from gpmform.examples import brachistochrone, gong_kang_ross


def _two_phase_integrator(objective) -> ocp.Problem:
    """x' = u on [0, 1] and [1, 2], x(0) = 0, x(2) = 1, linked; running cost u^2."""
    prob = ocp.Problem("two integrators")
    a = prob.add_phase("a", t0=0.0, tf=1.0)
    b = prob.add_phase("b", t0=1.0, tf=2.0)
    for ph, ini, fin in ((a, 0.0, None), (b, None, 1.0)):
        ph.add_state("x", initial=ini, final=fin, lower=-5, upper=5)
        ph.add_control("u", lower=-5, upper=5)
        ph.set_dynamics(lambda t, x, u, p: [u.u])
        ph.set_lagrange(lambda t, x, u, p: u.u**2)
        ph.set_mesh(ocp.Mesh.uniform(2, 4))
    prob.link(a, b, time=False)
    prob.set_objective(objective)
    return prob


def test_maximize_reaches_the_closed_form_and_reports_the_maximum():
    # max x(1) with x'' = u, |u| <= 1, from rest: u = 1, x(1) = 1/2
    prob = ocp.Problem("max reach", maximize=True)
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", initial=0.0, lower=-10, upper=10)
    ph.add_state("v", initial=0.0, lower=-10, upper=10)
    ph.add_control("u", lower=-1.0, upper=1.0)
    ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
    ph.set_mayer(lambda s, e, p: e.x.x)
    ph.set_mesh(ocp.Mesh.uniform(2, 5))
    for solver in ("ipopt", "sqp"):
        sol = ocp.solve(prob, solver)
        assert sol.success, sol.status
        assert sol.objective == pytest.approx(0.5, abs=1e-8)
        np.testing.assert_allclose(sol.phase().u_nodes[:, 0], 1.0, atol=1e-6)


def test_a_problem_objective_mixes_phases_integrals_and_boundary_values():
    # J = int_a u^2 + int_b u^2 + 10 (x_a(1) - 0.2)^2: with x_a(1) = s the optimum is
    # u = s on a, 1 - s on b, J = s^2 + (1 - s)^2 + 10 (s - 0.2)^2, minimal at s = 1/4
    def objective(ends, p):
        return ends["a"].integral + ends["b"].integral + 10 * (ends["a"].end.x.x - 0.2) ** 2

    for solver in ("ipopt", "sqp"):
        sol = ocp.solve(_two_phase_integrator(objective), solver)
        assert sol.success, sol.status
        assert sol.objective == pytest.approx(0.65, abs=1e-9)
        assert sol.phase("a").final_state[0] == pytest.approx(0.25, abs=1e-9)


def test_a_problem_objective_may_weigh_an_integral_nonlinearly():
    # J = (int_a u^2)^2 + int_b u^2: u = s on a, 1 - s on b; J = s^4 + (1 - s)^2,
    # 4 s^3 = 2 (1 - s) -> s = 0.5898, from NumPy's roots
    s = next(r.real for r in np.roots([4, 0, 2, -2]) if abs(r.imag) < 1e-12)
    sol = ocp.solve(
        _two_phase_integrator(lambda ends, p: ends["a"].integral ** 2 + ends["b"].integral),
        "ipopt",
    )
    assert sol.success
    assert sol.objective == pytest.approx(s**4 + (1 - s) ** 2, abs=1e-9)


def test_a_problem_objective_refuses_phase_mayer_terms():
    prob = _two_phase_integrator(lambda ends, p: ends["a"].integral)
    prob.phase("b").set_mayer(lambda s, e, p: e.x.x)
    with pytest.raises(ocp.ProblemError, match="set_objective"):
        ocp.Transcription(prob)


@pytest.mark.parametrize("method", ["DOP853", "RK45", "Radau"])
def test_simulate_follows_the_closed_form_under_the_collocated_controls(method):
    # Gong-Kang-Ross: x2 = 4 / (2 + t)^2 and x1 = int_0^t x2^3 = (64/5) (2^-5 - (2 + t)^-5)
    sol = ocp.solve(gong_kang_ross(nodes=20), "ipopt")
    sim = sol.simulate(method=method, rtol=1e-11, atol=1e-12)["main"]
    assert sim.success
    t = sim.t
    x2 = 4 / (2 + t) ** 2
    x1 = 64 / 5 * (1 / 2**5 - 1 / (2 + t) ** 5)  # integral of x2^3 from 0
    tol = 1e-6 if method == "Radau" else 1e-8
    np.testing.assert_allclose(sim.x[:, 1], x2, atol=tol)
    np.testing.assert_allclose(sim.x[:, 0], x1, atol=tol)
    assert sim.max_deviation < 1e-6


def test_simulate_shows_the_deviation_of_a_coarse_mesh():
    # the same controls on a 3-node mesh fly a trajectory visibly off the collocated one
    coarse = ocp.solve(brachistochrone(nodes=3), "ipopt").simulate()["main"]
    fine = ocp.solve(brachistochrone(nodes=20), "ipopt").simulate()["main"]
    assert coarse.max_deviation > 1e3 * fine.max_deviation
    assert fine.max_deviation < 1e-5


def test_a_mesh_that_misses_its_tolerance_says_so_and_warns():
    ref = ocp.solve(brachistochrone(nodes=30), "ipopt").final_time  # the finer mesh
    with pytest.warns(ocp.MeshToleranceWarning, match="main"):
        sol = ocp.solve(
            brachistochrone(nodes=4), "ipopt", refine=ocp.RefineOptions(tol=1e-8, max_iterations=0)
        )
    assert sol.success  # the NLP did converge ...
    assert sol.status.endswith(ocp.MESH_NOT_CONVERGED)  # ... but not to the tolerance
    assert sol.stats["max_error"] > 1e-8
    assert abs(sol.final_time - ref) > 1e-8
    # a mesh that meets it is plain success, without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", ocp.MeshToleranceWarning)
        ok = ocp.solve(
            brachistochrone(nodes=30), "ipopt", refine=ocp.RefineOptions(tol=1e-6, max_iterations=0)
        )
    assert ok.status == "Solve_Succeeded"


def test_per_phase_tolerances_refine_each_phase_to_its_own():
    # Gong-Kang-Ross split at t = 1 into two linked phases; J* = 3.35
    prob = ocp.Problem("gkr two phases")
    phs = []
    for name, t0, tf in (("a", 0.0, 1.0), ("b", 1.0, 2.0)):
        ph = prob.add_phase(name, t0=t0, tf=tf)
        ph.add_state("x1", initial=0.0 if name == "a" else None, lower=-10, upper=10)
        ph.add_state("x2", initial=1.0 if name == "a" else None, lower=-10, upper=10)
        ph.add_control("u", lower=-10, upper=10)
        ph.set_dynamics(lambda t, x, u, p: [x.x2**3, u.u])
        ph.set_lagrange(lambda t, x, u, p: 4.0 * u.u**2)
        ph.set_mesh(ocp.Mesh.uniform(1, 3))
        phs.append(ph)
    phs[1].set_mayer(lambda s, e, p: 4.0 * e.x.x1 + e.x.x2)
    prob.link(*phs, time=False)
    opts = ocp.RefineOptions(tol=1e-9, phase_tol={"b": 1e-3}, max_iterations=10)
    sol = ocp.solve(prob, "ipopt", refine=opts)
    assert sol.stats["mesh_converged"], sol.stats["refinement"]
    err = ocp.estimate_errors(sol)
    assert err["a"].max() <= 1e-9 and err["b"].max() <= 1e-3
    assert err["b"].max() > 1e-9  # b was left at its looser tolerance
    assert sol.phase("b").mesh.n_nodes < sol.phase("a").mesh.n_nodes
    assert sol.objective == pytest.approx(3.35, abs=1e-3)


def test_joined_phases_are_the_rest_to_rest_closed_form():
    # min int u^2, x'' = u, rest to rest from 0 to 1 over T = 2, split at 0.7 s into two
    # linked phases on different meshes: x = 3 s^2 - 2 s^3 (s = t/T), u = 6/T^2 - 12 t/T^3
    # (cubic: the collocation polynomials hold it exactly)
    T, split = 2.0, 0.7
    prob = ocp.Problem("rest to rest")
    phases = []
    for name, t0, tf, mesh, ini, fin in (
        ("a", 0.0, split, ocp.Mesh.uniform(2, 4), (0.0, 0.0), (None, None)),
        ("b", split, T, ocp.Mesh.uniform(3, 5), (None, None), (1.0, 0.0)),
    ):
        ph = prob.add_phase(name, t0=t0, tf=tf)
        ph.add_state("x", initial=ini[0], final=fin[0], lower=-5, upper=5)
        ph.add_state("v", initial=ini[1], final=fin[1], lower=-5, upper=5)
        ph.add_control("u", lower=-10, upper=10)
        ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
        ph.set_lagrange(lambda t, x, u, p: u.u**2)
        ph.set_mesh(mesh)
        phases.append(ph)
    prob.link(*phases, time=False)
    sol = ocp.solve(prob, "ipopt", {"tol": 1e-12}, refine=None)
    assert sol.success
    whole = ocp.join_phases(list(sol.phases.values()))
    assert (whole.t0, whole.tf) == (0.0, T)
    assert whole.mesh.n_segments == 5 and whole.mesh.orders == (4, 4, 5, 5, 5)
    t = np.linspace(0.0, T, 37)
    x, u, xd = whole.interpolate(t, derivative=True)
    s = t / T
    np.testing.assert_allclose(x[:, 0], 3 * s**2 - 2 * s**3, atol=1e-8)
    np.testing.assert_allclose(x[:, 1], (6 * s - 6 * s**2) / T, atol=1e-8)
    np.testing.assert_allclose(xd[:, 1], 6 / T**2 - 12 * t / T**3, atol=1e-7)
    np.testing.assert_allclose(u[:, 0], 6 / T**2 - 12 * t / T**3, atol=1e-7)
    # the joined quadrature is both phases': J = 12 / T^3
    assert whole.quadrature_weights @ whole.u_nodes[:, 0] ** 2 == pytest.approx(12 / T**3, rel=1e-9)
    # within each phase the joined polynomial is that phase's own
    for ps in sol.phases.values():
        tt = np.linspace(ps.t0, ps.tf, 9)[1:-1]
        np.testing.assert_allclose(whole.interpolate(tt)[0], ps.interpolate(tt)[0], atol=1e-13)


def test_join_phases_refuses_phases_that_do_not_meet():
    sol = ocp.solve(_two_phase_integrator(lambda ends, p: ends["a"].integral), "ipopt", refine=None)
    a, b = sol.phases["a"], sol.phases["b"]
    with pytest.raises(ValueError, match="ends at"):
        ocp.join_phases([b, a])
