"""Worked optimal-control examples with published answers, each a function returning a Problem.

Run one from the shell: ``python -m gpmform.examples brachistochrone``.

=================  ==============================================  ===========================
example            published answer                                source
=================  ==============================================  ===========================
brachistochrone    t_f* = 1.8016031225 s                           cycloid; Dymos test 1.8016
bryson_denham      J* = 4 (= 4 / (9 l), l = 1/9)                    Bryson & Ho (1975), sec. 3.11
moon_lander        integral T* dt = 1.4203126                      single-switch bang-bang
gong_kang_ross     J* = 3.35, lambda1 = 4, lambda2 = 64 / (2+t)^3  Gong, Kang & Ross (2006)
orbit_raising      r(t_f)* = 1.5252777 (maximised)                 Bryson & Ho (1975), sec. 2.7
goddard            h(t_f)* = 18550.872 ft (maximised)              GPOPS-II goddardRocket
=================  ==============================================  ===========================

Each :class:`Example` carries the relative error to that answer a solve must reach
(``tolerance``): :data:`SMOOTH_TOL` on smooth optima, :data:`NONSMOOTH_TOL` with a bang-bang
or singular arc (Moon lander, Goddard). ``tests/ocp/test_ocp_examples.py`` holds IPOPT and
SQP to it from the examples' own guesses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from gpmform import ocp

__all__ = [
    "brachistochrone",
    "bryson_denham",
    "moon_lander",
    "gong_kang_ross",
    "orbit_raising",
    "goddard",
    "EXAMPLES",
    "Example",
    "SMOOTH_TOL",
    "NONSMOOTH_TOL",
]

G0 = 9.80665  # standard gravity, m/s^2


def brachistochrone(nodes: int = 20, segments: int = 1) -> ocp.Problem:
    """Minimum-time slide from (0, 10) m at rest to x = 10 m, y = 5 m under g = 9.80665.

    States x, y (m), v (m/s); control theta (rad) measured from the downward vertical.
    Answer: t_f* = 1.8016031225 s (the cycloid through both points).
    """
    prob = ocp.Problem("brachistochrone")
    ph = prob.add_phase("main", t0=0.0, tf=ocp.Free(0.5, 10.0, guess=2.0))
    ph.add_state("x", initial=0.0, final=10.0, lower=0.0, upper=20.0, unit="m")
    ph.add_state("y", initial=10.0, final=5.0, lower=0.0, upper=20.0, unit="m")
    ph.add_state("v", initial=0.0, lower=0.0, upper=50.0, unit="m/s")
    ph.add_control("theta", lower=0.0, upper=np.pi, unit="rad")
    ph.set_dynamics(
        lambda t, x, u, p: [
            x.v * ca.sin(u.theta),
            -x.v * ca.cos(u.theta),
            G0 * ca.cos(u.theta),
        ]
    )
    ph.set_mayer(lambda start, end, p: end.t)
    ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
    return prob


def bryson_denham(nodes: int = 6, segments: int = 4, limit: float = 1.0 / 9.0) -> ocp.Problem:
    """Double integrator with the state constraint x <= l (Bryson & Ho 1975, sec. 3.11).

    x(0) = x(1) = 0, v(0) = 1, v(1) = -1, J = 1/2 integral u^2 dt. For l <= 1/6 the answer is
    J* = 4 / (9 l); with l = 1/9, J* = 4. The constraint is active on [3l, 1 - 3l].
    """
    prob = ocp.Problem("bryson_denham")
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", initial=0.0, final=0.0, lower=-10.0, upper=limit)
    ph.add_state("v", initial=1.0, final=-1.0, lower=-10.0, upper=10.0)
    ph.add_control("u", lower=-50.0, upper=50.0)
    ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
    ph.set_lagrange(lambda t, x, u, p: 0.5 * u.u**2)
    ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
    return prob


def moon_lander(nodes: int = 6, segments: int = 4) -> ocp.Problem:
    """Soft landing with least fuel (Meditch 1964), in normalised units.

    h' = v, v' = -g + T/m, m' = -T/E with g = 1, E = 2.349; h(0) = 1, v(0) = -0.783, m(0) = 1;
    h(tf) = v(tf) = 0; 0 <= T <= 1.227; free tf; minimise integral T dt. The optimum is a
    single switch from free fall to full thrust (integral T* dt = 1.4203126, exact value
    of the bang-bang solution; see ``tests/ocp/test_ocp_examples.py`` for its closed form).
    """
    g, e_exh, t_max = 1.0, 2.349, 1.227
    prob = ocp.Problem("moon_lander")
    ph = prob.add_phase("main", t0=0.0, tf=ocp.Free(0.1, 5.0, guess=1.5))
    ph.add_state("h", initial=1.0, final=0.0, lower=0.0, upper=2.0)
    ph.add_state("v", initial=-0.783, final=0.0, lower=-5.0, upper=5.0)
    ph.add_state("m", initial=1.0, lower=0.2, upper=1.0)
    ph.add_control("T", lower=0.0, upper=t_max)
    ph.set_dynamics(lambda t, x, u, p: [x.v, -g + u.T / x.m, -u.T / e_exh])
    ph.set_lagrange(lambda t, x, u, p: u.T)
    ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
    return prob


def gong_kang_ross(nodes: int = 20, segments: int = 1) -> ocp.Problem:
    """x1' = x2^3, x2' = u, x(0) = (0, 1), tf = 2, J = 4 x1(2) + x2(2) + 4 integral u^2 dt.

    Gong, Kang & Ross (2006), "A pseudospectral method for the optimal control of
    constrained feedback linearizable systems", IEEE TAC 51(7). The answer is
    x2 = 4/(2+t)^2, u = -8/(2+t)^3, J* = 3.35 and the costates lambda1 = 4,
    lambda2 = 64/(2+t)^3.
    """
    prob = ocp.Problem("gong_kang_ross")
    ph = prob.add_phase("main", t0=0.0, tf=2.0)
    ph.add_state("x1", initial=0.0, lower=-10, upper=10)
    ph.add_state("x2", initial=1.0, lower=-10, upper=10)
    ph.add_control("u", lower=-10, upper=10)
    ph.set_dynamics(lambda t, x, u, p: [x.x2**3, u.u])
    ph.set_lagrange(lambda t, x, u, p: 4.0 * u.u**2)
    ph.set_mayer(lambda start, end, p: 4.0 * end.x.x1 + end.x.x2)
    ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
    return prob


def orbit_raising(nodes: int = 10, segments: int = 16) -> ocp.Problem:
    """Largest circular orbit reached in a fixed time (Bryson & Ho 1975, sec. 2.7).

    Normalised units (mu = 1, r(0) = 1): states r, theta, radial and tangential speed u, v,
    and mass m; constant thrust T = 0.1405, m' = -0.0749, tf = 3.32. The control is the
    thrust direction as a unit vector (w_r, w_t) with w_r^2 + w_t^2 = 1 (an angle would
    wrap around). The orbit at tf is circular: u(tf) = 0, v(tf) = sqrt(1 / r(tf)).
    Answer: r(tf)* = 1.5252777 (maximised). The guess is the start orbit with tangential
    thrust (a zero thrust direction would make the unit-vector row's gradient vanish).
    """
    thrust, mdot = 0.1405, 0.0749
    prob = ocp.Problem("orbit_raising", maximize=True)
    ph = prob.add_phase("main", t0=0.0, tf=3.32)
    ph.add_state("r", initial=1.0, lower=0.5, upper=5.0)
    ph.add_state("theta", initial=0.0, lower=-np.pi, upper=4.0 * np.pi)
    ph.add_state("u", initial=0.0, final=0.0, lower=-5.0, upper=5.0)
    ph.add_state("v", initial=1.0, lower=-5.0, upper=5.0)
    ph.add_state("m", initial=1.0, lower=0.1, upper=1.0)
    ph.add_control("w_r", lower=-1.1, upper=1.1)
    ph.add_control("w_t", lower=-1.1, upper=1.1)
    ph.set_dynamics(
        lambda t, x, u, p: [
            x.u,
            x.v / x.r,
            x.v**2 / x.r - 1.0 / x.r**2 + thrust * u.w_r / x.m,
            -x.u * x.v / x.r + thrust * u.w_t / x.m,
            -mdot,
        ]
    )
    ph.add_path_constraint("unit", lambda t, x, u, p: u.w_r**2 + u.w_t**2, lower=1.0, upper=1.0)
    ph.add_event_constraint(
        "circular", lambda s, e, p: e.x.v - 1.0 / ca.sqrt(e.x.r), lower=0.0, upper=0.0
    )
    ph.set_mayer(lambda start, end, p: end.x.r)
    ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
    t = np.array([0.0, 3.32])
    ph.set_guess(
        t=t,
        x={
            "r": [1.0, 1.0],
            "theta": [0.0, 3.32],
            "u": [0.0, 0.0],
            "v": [1.0, 1.0],
            "m": [1.0, 1.0 - mdot * 3.32],
        },
        u={"w_r": [0.0, 0.0], "w_t": [1.0, 1.0]},
    )
    return prob


#: GPOPS-II goddardRocket constants (ft, s, slug, lbf): c^2 = 3.264 g H, T_max = 2 m0 g,
#: sigma = 0.711 T_max / c^2 (= 5.4915e-5)
_G0, _H_REF, _M0 = 32.174, 23800.0, 3.0
_C2 = 3.264 * _G0 * _H_REF
GODDARD = {
    "g": _G0,
    "h_ref": _H_REF,
    "c": float(np.sqrt(_C2)),
    "m0": _M0,
    "mf": 1.0,
    "t_max": 2.0 * _M0 * _G0,
    "sigma": 0.711 * 2.0 * _M0 * _G0 / _C2,
}


def goddard(nodes: int = 8, segments: int = 2) -> ocp.Problem:
    """Goddard rocket, greatest altitude, in three phases (GPOPS-II goddardRocket).

    h' = v, v' = (T - D) / m - g, m' = -T / c with D = sigma v^2 exp(-h / 23800),
    g = 32.174, c = 1580.9425, sigma = 5.4915e-5; h(0) = v(0) = 0, m(0) = 3, m(tf) = 1.
    Boost at full thrust T = 2 m0 g = 193.044, a singular arc held by its path constraint
    (the singular surface m g - (1 + v / c) D = 0, on which the thrust is the singular
    control), then a coast with T = 0; the phases are joined by :meth:`Problem.link` (states
    and time) and every phase time is free. Answer: h(tf)* = 18550.872 ft (maximised).
    """
    k = GODDARD
    g, sigma, c, h_ref, t_max = k["g"], k["sigma"], k["c"], k["h_ref"], k["t_max"]

    def drag(x):
        return sigma * x.v**2 * ca.exp(-x.h / h_ref)

    def dynamics(t, x, u, p):
        return [x.v, (u.T - drag(x)) / x.m - g, -u.T / c]

    prob = ocp.Problem("goddard", maximize=True)
    thrust = {"boost": (t_max, t_max), "singular": (0.0, t_max), "coast": (0.0, 0.0)}
    phases = []
    for i, (name, (t_lo, t_hi)) in enumerate(thrust.items()):
        t0 = 0.0 if i == 0 else ocp.Free(0.0, 100.0, guess=15.0 * i)
        ph = prob.add_phase(name, t0=t0, tf=ocp.Free(1.0, 100.0, guess=15.0 * (i + 1)))
        ph.add_state("h", initial=0.0 if i == 0 else None, lower=0.0, upper=30000.0, unit="ft")
        ph.add_state(
            "v",
            initial=0.0 if i == 0 else None,
            lower=0.0,
            upper=1500.0,
            final=(0.0, None) if i == 2 else None,
            unit="ft/s",
        )
        ph.add_state(
            "m",
            initial=k["m0"] if i == 0 else None,
            lower=0.2 * k["m0"],
            upper=k["m0"],
            final=k["mf"] if i == 2 else None,
            unit="slug",
        )
        ph.add_control("T", lower=t_lo, upper=t_hi, unit="lbf")
        ph.set_dynamics(dynamics)
        ph.set_mesh(ocp.Mesh.uniform(segments, nodes))
        ph.set_guess(
            t=np.array([15.0 * i, 15.0 * (i + 1)]),
            x={
                "h": [6000.0 * i, 6000.0 * (i + 1)],
                "v": [500.0, 500.0],
                "m": [3.0 - 2.0 / 3.0 * i, 3.0 - 2.0 / 3.0 * (i + 1)],
            },
            u={"T": [t_max * (2 - i) / 2] * 2},
        )
        phases.append(ph)
    phases[1].add_path_constraint(
        "singular_surface",
        lambda t, x, u, p: x.m * g - (1.0 + x.v / c) * drag(x),
        lower=0.0,
        upper=0.0,
        scale=k["m0"] * g,
    )
    prob.link(phases[0], phases[1])
    prob.link(phases[1], phases[2])
    phases[2].set_mayer(lambda start, end, p: end.x.h)
    return prob


#: relative distance to the published objective an example's solve must reach: smooth
#: optima, and optima with a bang-bang or singular arc (Moon lander, Goddard)
SMOOTH_TOL, NONSMOOTH_TOL = 1e-6, 1e-5


@dataclass(frozen=True)
class Example:
    """A worked example: its builder, the published objective, how we solve it, and the
    relative error to the published objective its solve must reach (``tolerance``)."""

    build: Callable[..., ocp.Problem]
    objective: float
    refine: ocp.RefineOptions | None
    source: str
    tolerance: float = SMOOTH_TOL

    def relative_error(self, objective: float) -> float:
        """``|objective - published| / |published|`` (NaN for a failed solve's NaN)."""
        return abs(objective - self.objective) / abs(self.objective)


EXAMPLES: dict[str, Example] = {
    "brachistochrone": Example(brachistochrone, 1.8016031225, None, "cycloid; Dymos 1.8016"),
    "bryson_denham": Example(
        bryson_denham, 4.0, ocp.RefineOptions(tol=1e-7, max_iterations=10), "4/(9 l), l = 1/9"
    ),
    "moon_lander": Example(
        moon_lander,
        1.4203126,
        ocp.RefineOptions(tol=1e-8, max_iterations=12),
        "bang-bang",
        NONSMOOTH_TOL,
    ),
    "gong_kang_ross": Example(gong_kang_ross, 3.35, None, "Gong, Kang & Ross 2006"),
    "orbit_raising": Example(orbit_raising, 1.5252777, None, "Bryson & Ho 1975"),
    "goddard": Example(goddard, 18550.872, None, "GPOPS-II goddardRocket", NONSMOOTH_TOL),
}
