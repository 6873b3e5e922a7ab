"""Least-squares multiplier estimates (``Transcription.multiplier_estimate``) and SQP's start."""

from __future__ import annotations

import numpy as np
import pytest

from gpmform import ocp
from gpmform.examples import bryson_denham, gong_kang_ross, moon_lander


@pytest.mark.parametrize("make", [bryson_denham, moon_lander], ids=["bryson-denham", "moon"])
def test_estimate_at_the_optimum_is_the_solvers_multipliers(make):
    # independent reference: IPOPT's multipliers at its optimum (tol 1e-10). With LICQ and
    # the active set read off the point, the least-squares fit is the KKT multiplier
    tr = ocp.Transcription(make(), "ipopt", {"tol": 1e-10})
    sol = tr.solve()
    assert sol.success
    lam_x, lam_g = tr.multiplier_estimate(sol._z_scaled)
    ref_g, ref_x = sol._lam_g, sol._lam_x
    scale = max(np.max(np.abs(ref_g)), np.max(np.abs(ref_x)))
    np.testing.assert_allclose(lam_g, ref_g, atol=1e-6 * scale)
    np.testing.assert_allclose(lam_x, ref_x, atol=1e-6 * scale)


def test_estimate_fits_only_the_active_rows():
    # a point strictly inside every bound: no bound multipliers; the collocation rows are
    # equalities (always active), so their multipliers fit the objective gradient
    prob = ocp.Problem("free")
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", lower=-1.0, upper=1.0)
    ph.add_control("u", lower=-1.0, upper=1.0)
    ph.set_dynamics(lambda t, x, u, p: [u.u])
    ph.set_lagrange(lambda t, x, u, p: u.u**2 + x.x**2)
    ph.set_mesh(ocp.Mesh.uniform(2, 3))
    tr = ocp.Transcription(prob, "ipopt")
    z = np.full(tr.nz, 0.1)
    lam_x, lam_g = tr.multiplier_estimate(z)
    assert np.all(lam_x == 0.0)
    assert np.any(lam_g != 0.0)


def test_the_estimate_is_what_sqp_starts_from(monkeypatch):
    tr = ocp.Transcription(bryson_denham(nodes=5, segments=3), "sqp")
    first = tr.solve()
    seen = {}
    real = tr._solver.solve

    def spy(args, **kw):
        seen.update(args)
        return real(args, **kw)

    monkeypatch.setattr(tr._solver, "solve", spy)
    tr.solve(guess=first)
    lam_x, lam_g = tr.multiplier_estimate(tr.initial_vector(first))
    np.testing.assert_array_equal(seen["lam_g0"], lam_g)
    np.testing.assert_array_equal(seen["lam_x0"], lam_x)
    assert np.any(lam_g != 0.0)


def test_sqp_start_multipliers_by_start_point_and_option():
    tr = ocp.Transcription(bryson_denham(nodes=5, segments=3), "sqp")
    cold = tr.solve()  # from the phase's rough guess: zero multipliers
    assert cold.success
    assert cold.stats["start_multipliers"] == "zero"
    assert cold.stats["objective"] == pytest.approx(4.0, rel=2e-2)  # J* = 4 (Bryson & Ho)
    assert tr.solve(warm=cold).stats["start_multipliers"] == "solution"
    again = tr.solve(guess=cold)  # from a solution: the least-squares fit
    assert again.stats["start_multipliers"] == "least-squares"
    assert again.stats["objective"] == pytest.approx(cold.stats["objective"], rel=1e-8)
    forced = ocp.Transcription(
        bryson_denham(nodes=5, segments=3), "sqp", {"start_multipliers": "least-squares"}
    ).solve()
    # its default guess has u = 0, a zero objective gradient: the fit is all zero
    assert forced.stats["start_multipliers"] == "zero"
    forced = ocp.Transcription(gong_kang_ross(), "sqp", {"start_multipliers": "least-squares"})
    sol = forced.solve()
    assert sol.stats["start_multipliers"] == "least-squares"
    assert sol.stats["objective"] == pytest.approx(3.35, abs=1e-6)  # J* = 3.35 (GKR)
    ipopt = ocp.Transcription(bryson_denham(nodes=5, segments=3), "ipopt").solve()
    assert ipopt.stats["start_multipliers"] == "solver"  # IPOPT fits its own
    with pytest.raises(ocp.SolverError, match="start_multipliers"):
        ocp.Transcription(bryson_denham(), "sqp", {"start_multipliers": "lsq"})
    with pytest.raises(ocp.SolverError, match="start_multipliers is an SQP option"):
        ocp.Transcription(bryson_denham(), "ipopt", {"start_multipliers": "zero"})
