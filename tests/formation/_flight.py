"""A smooth flight of the transformed phase (``model.layout``) integrated by SciPy, the
independent reference the derived followers are checked against."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def _inputs(t: float, hover: float, scaling: bool) -> tuple[np.ndarray, np.ndarray]:
    """The phase controls and their time derivatives: small roll and pitch moments, U1''
    and U4'' of a breathing thrust and a slow yaw swing, a smooth scale snap."""
    u = [2e-4 * math.sin(1.3 * t), -2e-4 * math.cos(0.9 * t),
         -hover * 0.02 * 0.49 * math.sin(0.7 * t), -3e-3 * 0.25 * math.sin(0.5 * t)]  # fmt: skip
    ud = [2e-4 * 1.3 * math.cos(1.3 * t), 2e-4 * 0.9 * math.sin(0.9 * t),
          -hover * 0.02 * 0.343 * math.cos(0.7 * t), -3e-3 * 0.125 * math.cos(0.5 * t)]  # fmt: skip
    if scaling:
        u.append(-0.008 * math.sin(0.8 * t))
        ud.append(-0.0064 * math.cos(0.8 * t))
    return np.array(u), np.array(ud)


def phase_flight(model, leader_x0: np.ndarray, scale0=(0.8, -0.03, 0.01, 0.0)):
    """(t, x, u, x', u') of the phase over 10..16 s at 601 samples (DOP853, tolerance
    1e-11): the leader from ``leader_x0``, U1 and U4 (chained) from hover and 0 with
    the rates of the inputs' swing, the scale chain from ``scale0``."""
    lay = model.layout
    hover = model.params.hover_thrust_N
    parts = [np.asarray(leader_x0, dtype=float)]
    if lay.chained:
        t0 = 10.0  # U1 = hover (1 + 0.02 sin 0.7 t), U4 = 3e-3 sin 0.5 t at t0
        parts.append([hover * (1 + 0.02 * math.sin(0.7 * t0)), 3e-3 * math.sin(0.5 * t0),
                      hover * 0.014 * math.cos(0.7 * t0), 1.5e-3 * math.cos(0.5 * t0)])  # fmt: skip
    if lay.scaling:
        parts.append(scale0)
    x0 = np.concatenate([np.asarray(p, dtype=float) for p in parts])
    assert x0.size == lay.nx

    def f(t, x):
        u, _ = _inputs(t, hover, lay.scaling)
        lead = np.asarray(model.rhs_fun(t, lay.state(x), lay.controls(x, u))).ravel()
        return np.concatenate((lead, np.asarray(lay.extra_rhs(x, u), dtype=float)))

    t = np.linspace(10.0, 16.0, 601)
    sol = solve_ivp(f, (t[0], t[-1]), x0, t_eval=t, rtol=1e-11, atol=1e-11, method="DOP853")
    u = np.array([_inputs(tk, hover, lay.scaling)[0] for tk in t])
    ud = np.array([_inputs(tk, hover, lay.scaling)[1] for tk in t])
    xd = np.array([f(tk, xk) for tk, xk in zip(t, sol.y.T, strict=True)])
    return t, sol.y.T, u, xd, ud


def derived(model, t, x, u, slot):
    """The follower in ``slot`` along the flight: (x_i, u_i, a_i), one row per sample."""
    xi, ui, ai = model.follower_fun.map(t.size)(t[None, :], x.T, u.T, slot)
    return np.asarray(xi).T, np.asarray(ui).T, np.asarray(ai).T


def assert_flies_its_own_dynamics(model, t, x, u, slot, *, atol: float = 1e-4):
    """The follower's state, put into its own vehicle model with its controls, against
    central differences of that state (step 0.01 s: error about h^2/6 |x'''|): every
    one of its 12 rows, kinematic and dynamic."""
    h = t[1] - t[0]
    xi, ui, ai = derived(model, t, x, u, slot)
    own = np.asarray(model.rhs_fun.map(t.size)(t[None, :], xi.T, ui.T)).T
    np.testing.assert_allclose(own[:, 3:6], ai, atol=1e-9)
    fd = (xi[2:] - xi[:-2]) / (2 * h)
    np.testing.assert_allclose(fd, own[1:-1], atol=atol)
    return xi, ui, own
