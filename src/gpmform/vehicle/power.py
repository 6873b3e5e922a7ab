"""Rotor power in wind by momentum theory: induced, profile, parasitic and climb power.

Every rotor (area A/4) carries its share of the thrust the vehicle's dynamics apply along
the thrust axis, T = U1 + F_w (the inverse mixer of (U1 + F_w, U2, U3, U4)), in the
air-relative flow seen by the discs: the axial component V_perp = v_rel . e_z^b (positive
when the disc moves along its axis, as in a climb or in forward flight with the nose down)
and the edgewise component V_par = |v_rel x e_z^b|. Per rotor (Leishman, *Principles of
Helicopter Aerodynamics*, ch. 2, 3, 5; Johnson, *Helicopter Theory*, ch. 2-5):

    v_i = T / (2 rho A_r sqrt(V_par^2 + (V_perp + v_i)^2))     Glauert's inflow equation
    P   = kappa T v_i + T V_perp + c_0 w^3 (1 + K mu^2),  mu = V_par / (w R)

and over the four rotors T V_perp sums to the parasitic power D |v_rel|, the climb power
m g v_rel,z and the rate of kinetic energy relative to the air (an identity of the
dynamics). Electrical power is shaft power / drivetrain efficiency. Written once for CasADi
symbols and NumPy arrays; every expression is C^inf (the equations: ``docs/model.md``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gpmform._backend import ops_for

from .dynamics import aero_forces, thrust_axis_world
from .mixer import rotor_speeds_squared
from .params import VehicleParams

__all__ = [
    "NEWTON_ITERATIONS",
    "electrical_power",
    "induced_velocity",
    "level_flight_power",
    "power_components",
    "profile_coefficient",
    "rotor_power",
]

#: Newton steps on Glauert's equation from the axial-flow root (an upper bound of the
#: root, from which the iteration decreases monotonically): residual below 1e-15 over
#: |V_perp|/v_h <= 3, V_par/v_h <= 3 (tests/vehicle/test_power.py).
NEWTON_ITERATIONS = 10
#: Smoothing of |T| and of w^2 near zero [N]: relative effect below 3e-9 at the NLP's 0.18 N
#: rotor floor (eps^2 / (2 T^2) on |T|, x1.5 on T^1.5).
POWER_THRUST_SMOOTH_N = 1e-5


def _as_input(v: Any) -> Any:
    return v if ops_for(v).casadi else np.asarray(v, dtype=float)


def induced_velocity(thrust: Any, v_perp: Any, v_par_sq: Any, area_m2: float, rho: float) -> Any:
    """Induced velocity [m/s] of one rotor by Glauert's momentum-theory inflow equation.

    Solves v = T / (2 rho A sqrt(V_par^2 + (V_perp + v)^2)) in the form
    x^2 (b^2 + (a + x)^2) = 1, x = v / v_h, a = V_perp / v_h, b = V_par / v_h,
    v_h = sqrt(|T| / (2 rho A)), by :data:`NEWTON_ITERATIONS` Newton steps from the axial
    root x_0 = (sqrt(a^2 + 4) - a) / 2 (exact for b = 0, above the root otherwise).

    The root taken is the largest, the normal working state's: in descent
    (V_perp < 0) it continues the climb branch through the vortex-ring region
    (-2 < V_perp / v_h < 0), where momentum theory does not hold and measured induced
    power is higher (``docs/model.md``).

    Parameters
    ----------
    thrust : float, ndarray or casadi scalar
        Rotor thrust T [N] (its smooth magnitude is used).
    v_perp : same kind
        Axial air-relative speed of the disc along its thrust axis [m/s].
    v_par_sq : same kind
        Squared edgewise air-relative speed [m^2/s^2].
    area_m2, rho : float
        Disc area of this rotor [m^2], air density [kg/m^3].
    """
    op = ops_for(thrust, v_perp, v_par_sq)
    t_abs = op.sqrt(thrust * thrust + POWER_THRUST_SMOOTH_N**2)
    v_h = op.sqrt(t_abs / (2.0 * rho * area_m2))
    a = v_perp / v_h
    b2 = v_par_sq / (v_h * v_h)
    x = 0.5 * (op.sqrt(a * a + 4.0) - a)
    for _ in range(NEWTON_ITERATIONS):
        s = b2 + (a + x) ** 2
        g = x * x * s - 1.0
        dg = 2.0 * x * s + 2.0 * x * x * (a + x)
        x = x - g / dg
    return x * v_h


def profile_coefficient(params: VehicleParams) -> float:
    """c_0 [W/(rad/s)^3] of the hover profile power c_0 w^3 of one rotor.

    ``"coefficients"`` reading: c_0 = k_d - kappa k_T^(3/2) / sqrt(2 rho A_r), so that hover
    power is k_d sum(w^3). ``"figure_of_merit"`` reading: c_0 = (1/FM - kappa) k_T^(3/2) /
    sqrt(2 rho A_r), so that hover power is the ideal induced power / FM.
    """
    p = params
    ideal = p.k_thrust**1.5 / math.sqrt(2.0 * p.air_density * p.rotor_area_m2 / 4.0)
    if p.power_reading == "coefficients":
        return p.k_torque - p.induced_power_factor * ideal
    return (1.0 / p.figure_of_merit - p.induced_power_factor) * ideal


def rotor_power(
    thrust: Any, omega_sq: Any, v_perp: Any, v_par_sq: Any, params: VehicleParams
) -> dict[str, Any]:
    """Shaft power terms of one rotor [W].

    Parameters
    ----------
    thrust : float, ndarray or casadi scalar
        Rotor thrust [N].
    omega_sq : same kind
        Squared rotor speed [(rad/s)^2] (sets the profile power).
    v_perp, v_par_sq : same kind
        Axial air-relative speed [m/s], squared edgewise speed [m^2/s^2].
    params : VehicleParams

    Returns
    -------
    dict
        ``"induced"`` kappa T v_i, ``"axial"`` T V_perp, ``"profile"``
        c_0 w^3 (1 + K mu^2), ``"induced_velocity"`` v_i [m/s].
    """
    p = params
    op = ops_for(thrust, omega_sq, v_perp, v_par_sq)
    area = p.rotor_area_m2 / 4.0
    v_i = induced_velocity(thrust, v_perp, v_par_sq, area, p.air_density)
    t_abs = op.sqrt(thrust * thrust + POWER_THRUST_SMOOTH_N**2)
    w_eps = POWER_THRUST_SMOOTH_N / p.k_thrust
    omega = op.sqrt(op.sqrt(omega_sq * omega_sq + w_eps * w_eps))
    radius = math.sqrt(area / math.pi)
    c0 = profile_coefficient(p)
    # c0 w^3 (1 + K V_par^2 / (w R)^2)
    profile = c0 * (omega**3 + p.profile_power_K * omega * v_par_sq / radius**2)
    return {
        "induced": p.induced_power_factor * t_abs * v_i,
        "axial": thrust * v_perp,
        "profile": profile,
        "induced_velocity": v_i,
    }


def power_components(
    state: Any, control: Any, v_wind_world: Any, params: VehicleParams
) -> dict[str, Any]:
    """Power of one vehicle at one instant (or columns of instants) [W].

    Parameters
    ----------
    state : ndarray, shape (12,) or (12, N); or casadi (12, 1)
    control : ndarray, shape (4,) or (4, N); or casadi (4, 1)
    v_wind_world : ndarray, shape (3,) or (3, N); or casadi (3, 1)
        Wind at the vehicle [m/s].
    params : VehicleParams

    Returns
    -------
    dict
        ``"induced"``, ``"profile"``, ``"parasitic"`` (D |v_rel|), ``"climb"``
        (m g v_rel,z), ``"acceleration"`` (the rest of T V_perp: the rate of kinetic
        energy relative to the air), ``"shaft"`` (their sum), ``"electrical"``
        (shaft / drivetrain efficiency), and ``"axial_ratio"`` V_perp / v_h (below about
        -0.3 with little edgewise flow is the vortex-ring region).
    """
    p = params
    x, u, w = _as_input(state), _as_input(control), _as_input(v_wind_world)
    op = ops_for(x, u, w)
    forces = aero_forces(x, u, w, p)
    ez = thrust_axis_world(x[6], x[7], x[8])
    v_rel = (x[3] - w[0], x[4] - w[1], x[5] - w[2])
    v_perp = v_rel[0] * ez[0] + v_rel[1] * ez[1] + v_rel[2] * ez[2]
    cross = (
        v_rel[1] * ez[2] - v_rel[2] * ez[1],
        v_rel[2] * ez[0] - v_rel[0] * ez[2],
        v_rel[0] * ez[1] - v_rel[1] * ez[0],
    )
    v_par_sq = cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2
    f_w = forces["wind_lift"]
    # rotor thrusts: the mixer's shares of (U1 + F_w, U2, U3, U4); speeds from U alone
    shares = rotor_speeds_squared(op.stack([u[0] + f_w, u[1], u[2], u[3]]), p)
    omega_sq = rotor_speeds_squared(op.stack([u[0], u[1], u[2], u[3]]), p)
    induced = profile = axial = 0.0
    for i in range(4):
        r = rotor_power(p.k_thrust * shares[i], omega_sq[i], v_perp, v_par_sq, p)
        induced = induced + r["induced"]
        profile = profile + r["profile"]
        axial = axial + r["axial"]
    drag = forces["drag_world"]
    parasitic = -(drag[0] * v_rel[0] + drag[1] * v_rel[1] + drag[2] * v_rel[2])
    climb = p.mass_kg * p.gravity * v_rel[2]
    shaft = induced + profile + axial
    t_abs = op.sqrt((u[0] + f_w) ** 2 + POWER_THRUST_SMOOTH_N**2)
    v_h = op.sqrt(t_abs / (2.0 * p.air_density * p.rotor_area_m2))
    return {
        "induced": induced,
        "profile": profile,
        "parasitic": parasitic,
        "climb": climb,
        "acceleration": axial - parasitic - climb,
        "shaft": shaft,
        "electrical": shaft / p.drivetrain_efficiency,
        "axial_ratio": v_perp / v_h,
    }


def electrical_power(state: Any, control: Any, v_wind_world: Any, params: VehicleParams) -> Any:
    """Electrical power drawn from the battery [W]: shaft power / drivetrain efficiency."""
    return power_components(state, control, v_wind_world, params)["electrical"]


def level_flight_power(airspeed_mps: Any, params: VehicleParams) -> np.ndarray:
    """Electrical power [W] of steady level flight in still air at ``airspeed_mps``.

    Trim: the thrust T = sqrt((m g)^2 + D^2) tilted forward by atan(D / (m g)); U1 solves
    U1 + F_w(U1) = T with the dynamics' wind lift. NumPy only (pre-solve estimates).
    """
    p = params
    v = np.atleast_1d(np.asarray(airspeed_mps, dtype=float))
    k_drag = 0.5 * p.air_density * p.body_area_m2 * p.drag_coeff
    drag = k_drag * np.sqrt(v**2 + p.speed_smooth_mps**2) * v
    weight = p.mass_kg * p.gravity
    tilt = np.arctan2(drag, weight)
    thrust = np.hypot(weight, drag)
    # U1 + 2 rho A V_d(U1) w_ax = T with w_ax = -V sin(tilt), V_d = sqrt(U1 / (2 rho A)):
    # s^2 - c V sin(tilt) s - T = 0 in s = sqrt(U1), c = sqrt(2 rho A)
    c = math.sqrt(2.0 * p.air_density * p.rotor_area_m2)
    q = c * v * np.sin(tilt)
    u1 = (0.5 * (q + np.sqrt(q * q + 4.0 * thrust))) ** 2
    zeros = np.zeros_like(v)
    state = np.stack([zeros] * 3 + [v] + [zeros] * 3 + [tilt] + [zeros] * 4)
    control = np.stack([u1, zeros, zeros, zeros])
    return np.asarray(power_components(state, control, np.zeros((3, v.size)), p)["electrical"])
