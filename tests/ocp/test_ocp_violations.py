"""Row violations of the last iterate: which named group of rows is violated, and where."""

from __future__ import annotations

import numpy as np
import pytest

from gpmform import ocp


def _double_integrator(x_final: float, path_lower: float | None = None) -> ocp.Problem:
    """x'' = u, |u| <= 1 on [0, 1], from rest at 0 to rest at ``x_final``: reachable only
    for |x_final| <= 1/4 (bang-bang, half the time each way)."""
    prob = ocp.Problem("di")
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", initial=0.0, final=x_final, lower=-10.0, upper=10.0)
    ph.add_state("v", initial=0.0, final=0.0, lower=-10.0, upper=10.0)
    ph.add_control("u", lower=-1.0, upper=1.0)
    ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
    ph.set_lagrange(lambda t, x, u, p: 0.5 * u.u**2)
    if path_lower is not None:
        ph.add_path_constraint("floor", lambda t, x, u, p: x.x - path_lower * t, lower=0.0)
    ph.set_mesh(ocp.Mesh.uniform(8, 5))
    return prob


def test_a_feasible_optimum_violates_no_group():
    sol = ocp.Transcription(_double_integrator(0.2), "ipopt").solve()
    assert sol.success
    v = sol.violations()
    assert {d["name"] for d in v} >= {"x", "v"}
    assert max(d["violation"] for d in v) < 1e-7


def test_an_unreachable_goal_is_blamed_on_the_dynamics():
    # x(1) = 2 needs |u| = 8 on average: the defects cannot all vanish within |u| <= 1
    sol = ocp.Transcription(_double_integrator(2.0), "ipopt").solve()
    assert not sol.success
    worst = sol.violations()[0]
    assert worst["kind"] == "dynamics" and worst["name"] in ("x", "v")
    assert worst["violation"] > 1e-3
    # the reported row really is violated by that much: recompute it from g
    tr = sol._transcription
    g = np.asarray(tr._g_fun(sol._z_scaled, sol._constants)).ravel()
    r = worst["row"]
    scaled = max(tr.lbg[r] - g[r], g[r] - tr.ubg[r], 0.0)
    assert scaled * tr.g_scale[r] == pytest.approx(worst["violation"], rel=1e-12)
    if worst["node"] is not None:
        assert 0.0 <= worst["time"] <= 1.0


def test_a_path_constraint_group_names_its_node_time():
    # x(t) >= 0.6 t is impossible near t = 1 with x(1) = 0.2: the path group is violated
    sol = ocp.Transcription(_double_integrator(0.2, path_lower=0.6), "ipopt").solve()
    assert not sol.success
    by_name = {d["name"]: d for d in sol.violations()}
    floor = by_name["floor"]
    assert floor["kind"] == "path" and floor["violation"] > 0
    # at its node the constraint x - 0.6 t >= 0 fails by the reported amount (or the
    # dynamics carry the violation instead; then the path group is the smaller one)
    ph = sol.phase()
    k = floor["node"]
    assert floor["time"] == pytest.approx(ph.t_nodes[k])
    assert max(0.0, -(ph.x_nodes[k, 0] - 0.6 * ph.t_nodes[k])) == pytest.approx(
        floor["violation"], rel=1e-9, abs=1e-12
    )
