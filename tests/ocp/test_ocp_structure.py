"""Structured NLP derivatives (gpmform.ocp.structure) against CasADi's own AD of the same NLP."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gpmform import examples, ocp
from gpmform.formation import build_joint, build_model, build_transformed
from gpmform.scenario import load_scenario

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny(kind: str, free: bool = False) -> ocp.Problem:
    scn = load_scenario(TINY)
    if free:
        scn = replace(scn, mission=replace(scn.mission, duration_range_s=(40.0, 80.0)))
    model = build_model(scn)
    mesh = ocp.Mesh.with_breaks(0.0, scn.mission.duration_s, scn.wind.breakpoints(), 4, 4)
    return build_transformed(model, mesh) if kind == "transformed" else build_joint(model, mesh)


def _parameter_and_free_time() -> ocp.Problem:
    """A static parameter in the dynamics and cost, and a free final time."""
    prob = ocp.Problem("param_free")
    ph = prob.add_phase("main", t0=0.0, tf=ocp.Free(0.5, 3.0, guess=1.2))
    ph.add_state("x", initial=0.0, final=1.0)
    ph.add_state("v", initial=0.0)
    ph.add_control("a", lower=-2.0, upper=2.0)
    prob.add_parameter("k", lower=0.1, upper=5.0, guess=1.0)
    ph.set_dynamics(lambda t, x, u, p: [x.v, p.k * u.a - 0.1 * x.v * t])
    ph.set_lagrange(lambda t, x, u, p: u.a**2 + 0.3 * (p.k - 1.0) ** 2 + t * x.v**2)
    ph.set_mesh(ocp.Mesh.uniform(2, 4))
    return prob


PROBLEMS = {
    "bryson_denham": lambda: examples.bryson_denham(nodes=5, segments=3),
    "gong_kang_ross": lambda: examples.gong_kang_ross(nodes=8, segments=2),
    "tiny_transformed": lambda: _tiny("transformed"),
    "tiny_joint": lambda: _tiny("joint"),
    # free phase times and parameters enter each node as inputs (transcription._with_globals)
    "brachistochrone_free_tf": lambda: examples.brachistochrone(nodes=6, segments=2),
    "goddard_free_phase_times": lambda: examples.goddard(nodes=4, segments=2),
    "parameter_and_free_time": _parameter_and_free_time,
    "tiny_transformed_free_duration": lambda: _tiny("transformed", free=True),
}


def _reference(tr: ocp.Transcription):
    """CasADi AD of the NLP as the solver sees it: jac(g), and the Lagrangian Hessian."""
    nlp = tr._nlp
    fg = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
    x, p = ca.SX.sym("x", nlp["x"].shape[0]), ca.SX.sym("p", nlp["p"].shape[0])
    f, g = fg(x, p)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", g.shape[0])
    jac = ca.Function("J", [x, p], [ca.jacobian(g, x)])
    hes = ca.Function("H", [x, p, lf, lg], [ca.hessian(lf * f + ca.dot(lg, g), x)[0]])
    grad = ca.Function("G", [x, p], [f, ca.gradient(f, x)])
    return jac, hes, grad


@pytest.mark.parametrize("solver", ["ipopt", "sqp", "sqpmethod"])
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_structured_derivatives_equal_casadi_ad(name, solver):
    """Exact to rounding; ``sqpmethod`` lifts the free globals (a copy per node)."""
    prob = PROBLEMS[name]()
    tr = ocp.Transcription(prob, solver, derivatives="structured")
    funs = tr._derivatives
    jac_ref, hes_ref, grad_ref = _reference(tr)
    rng = np.random.default_rng(7)
    z0 = tr.initial_vector()
    p0 = np.concatenate((tr.constants_vector(), [0.37]))
    for _ in range(3):
        z = z0 + 0.1 * rng.standard_normal(tr.nz) * (1.0 + np.abs(z0))
        lf = float(rng.uniform(0.5, 2.0))
        lg = rng.standard_normal(tr.n_constraints)
        j_ref = np.asarray(ca.densify(jac_ref(z, p0)))
        h_ref = np.asarray(ca.densify(hes_ref(z, p0, lf, lg)))
        if solver == "ipopt":
            g, j = funs["jac_g"](z, p0)
            f, gf = funs["grad_f"](z, p0)
            h = np.asarray(ca.densify(funs["hess_lag"](z, p0, lf, lg)))
            h_ref = np.triu(h_ref)
        else:
            f, gf, g, j = funs["jac_fg"](z, p0)
            h = np.asarray(ca.densify(funs["hess_lag"](z, p0, lf, lg)))
        f_ref, gf_ref = grad_ref(z, p0)
        np.testing.assert_allclose(float(f), float(f_ref), rtol=1e-12)
        gf_ref = np.asarray(gf_ref).ravel()
        assert np.max(np.abs(np.asarray(gf).ravel() - gf_ref)) <= 1e-9 * (
            1.0 + np.max(np.abs(gf_ref))
        )
        j = np.asarray(ca.densify(j))
        g_ref = np.asarray(tr._g_fun(z, p0[:-1])).ravel()
        np.testing.assert_allclose(np.asarray(g).ravel(), g_ref, rtol=1e-12, atol=1e-12)
        # tolerance: rounding only (both are exact derivatives of the same expressions)
        assert np.max(np.abs(j - j_ref)) <= 1e-9 * (1.0 + np.max(np.abs(j_ref)))
        assert np.max(np.abs(h - h_ref)) <= 1e-9 * (1.0 + np.max(np.abs(h_ref)))


def test_free_final_time_keeps_structured_derivatives():
    tr = ocp.Transcription(examples.brachistochrone(nodes=8), "ipopt")
    assert tr._derivatives is not None, tr.derivatives_reason
    assert tr.derivatives_reason == ""


def test_free_final_time_solves_agree_with_casadi_ad():
    """Brachistochrone: both derivative paths reach the same optimum, the cycloid's
    t_f* = 1.8016031225 s (examples.brachistochrone)."""
    sols = [
        ocp.Transcription(examples.brachistochrone(nodes=12), "ipopt", derivatives=d).solve()
        for d in ("structured", "casadi")
    ]
    for s in sols:
        assert s.success, s.status
    assert abs(sols[0].objective - sols[1].objective) < 1e-8
    assert abs(sols[0].phase().tf - sols[1].phase().tf) < 1e-7
    assert abs(sols[0].phase().tf - 1.8016031225) < 1e-6


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_structured_and_casadi_solves_agree(solver):
    """Gong-Kang-Ross: both derivative paths reach J = 3.35 (closed form, see examples)."""
    sols = [
        ocp.Transcription(examples.gong_kang_ross(nodes=20), solver, derivatives=d).solve()
        for d in ("structured", "casadi")
    ]
    for s in sols:
        assert s.success
        assert abs(s.objective - 3.35) < 1e-7
    assert abs(sols[0].objective - sols[1].objective) < 1e-8
