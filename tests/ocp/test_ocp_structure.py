"""Structured NLP derivatives (gpmform.ocp.structure) against CasADi's own AD of the same NLP."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gpmform import examples, ocp
from gpmform.formation import build_joint, build_model, build_transformed
from gpmform.scenario import load_scenario

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny(kind: str) -> ocp.Problem:
    scn = load_scenario(TINY)
    model = build_model(scn)
    mesh = ocp.Mesh.with_breaks(0.0, scn.mission.duration_s, scn.wind.breakpoints(), 4, 4)
    return build_transformed(model, mesh) if kind == "transformed" else build_joint(model, mesh)


PROBLEMS = {
    "bryson_denham": lambda: examples.bryson_denham(nodes=5, segments=3),
    "gong_kang_ross": lambda: examples.gong_kang_ross(nodes=8, segments=2),
    "tiny_transformed": lambda: _tiny("transformed"),
    "tiny_joint": lambda: _tiny("joint"),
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


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_structured_derivatives_equal_casadi_ad(name, solver):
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


def test_free_final_time_falls_back_with_a_reason():
    prob = examples.brachistochrone(nodes=8)
    tr = ocp.Transcription(prob, "ipopt")
    assert tr._derivatives is None
    assert "depend on the unknowns" in tr.derivatives_reason
    with pytest.raises(ocp.ProblemError, match="structured derivatives are not available"):
        ocp.Transcription(examples.brachistochrone(nodes=8), "ipopt", derivatives="structured")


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
