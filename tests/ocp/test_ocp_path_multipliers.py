"""Path-constraint rows and their multipliers at a solution (``Solution.path_constraint``),
checked against the objective's sensitivity to the bound (finite differences of re-solves)."""

from __future__ import annotations

import numpy as np
import pytest

from gpmform import ocp


def _problem(v_max: float, weight: float = 0.5) -> ocp.Problem:
    """x'' = u on [0, 1], rest to rest from 0 to 0.2, min weight ∫u² dt, with v <= v_max.
    Without the bound the optimum peaks at v = 0.3 (t = 0.5); v_max = 0.25 makes it active
    on an arc."""
    prob = ocp.Problem("di-speed")
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", initial=0.0, final=0.2, lower=-10.0, upper=10.0)
    ph.add_state("v", initial=0.0, final=0.0, lower=-10.0, upper=10.0)
    ph.add_control("u", lower=-10.0, upper=10.0)
    ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
    ph.set_lagrange(lambda t, x, u, p: weight * u.u**2)
    ph.add_path_constraint("speed", lambda t, x, u, p: x.v, lower=-1.0, upper=v_max, scale=0.5)
    ph.set_mesh(ocp.Mesh.uniform(10, 5))
    return prob


def _solve(v_max: float) -> ocp.Solution:
    sol = ocp.Transcription(_problem(v_max), "ipopt", {"tol": 1e-12}).solve()
    assert sol.success
    return sol


def test_active_path_rows_and_their_multipliers_match_the_bound_sensitivity():
    sol = _solve(0.25)
    rows = sol.path_constraint("speed")
    ph = sol.phase()
    assert rows["value"].shape == (ph.t_nodes.size, 1)
    np.testing.assert_allclose(rows["value"][:, 0], ph.x_nodes[:, 1], atol=1e-12)
    assert rows["upper"][0] == pytest.approx(0.25) and rows["lower"][0] == pytest.approx(-1.0)
    lam = rows["multiplier"][:, 0]
    active = rows["value"][:, 0] > 0.25 - 1e-7
    assert active.sum() >= 3  # an arc on the bound, with positive multipliers (upper bound)
    assert np.all(lam[active] > 0) and np.all(np.abs(lam[~active]) < 1e-6)
    # every node's bound moved by d: dJ = -sum_k lam_k d (central difference of re-solves)
    d = 1e-4
    dj = (_solve(0.25 + d).objective - _solve(0.25 - d).objective) / (2 * d)
    assert -lam.sum() == pytest.approx(dj, rel=1e-4)


def test_unknown_path_constraint_is_named():
    with pytest.raises(KeyError, match="no path constraint 'bank'; known: \\['speed'\\]"):
        _solve(0.25).path_constraint("bank")


def test_multipliers_keep_their_solve_objective_scale_after_another_solve():
    """A second solve of the same transcription (another guess: another automatic
    objective scale) leaves the first solution's multipliers as they were."""
    prob = _problem(0.25, weight=500.0)  # J(optimum) ~ 300: the automatic scale 1/J
    tr = ocp.Transcription(prob, "ipopt", {"tol": 1e-12})
    s1 = tr.solve()
    before = s1.path_constraint("speed")["multiplier"].copy()
    scale1 = tr.objective_scale
    s2 = tr.solve(guess=s1)
    assert tr.objective_scale != pytest.approx(scale1)  # the case this test is about
    np.testing.assert_allclose(s1.path_constraint("speed")["multiplier"], before, rtol=1e-12)
    np.testing.assert_allclose(
        s2.path_constraint("speed")["multiplier"], before, rtol=1e-5, atol=1e-5
    )
