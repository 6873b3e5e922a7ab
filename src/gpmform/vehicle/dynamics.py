"""Twelve-state quadrotor dynamics in a wind field (seed paper, written second order).

One implementation, :func:`rhs`, serves CasADi symbols (inside the optimiser) and NumPy
arrays (simulation); :func:`dynamics_function` wraps it in a :class:`casadi.Function`.
Every term is at least C^1 in state and control (smooth |.| and smooth induced velocity).
The equations are listed in ``docs/model.md``.

Frames: world axes x, y, z with z up; body axes x forward, y left, z up (along thrust).
Attitude: ZYX Euler angles, R = Rz(psi) Ry(theta) Rx(phi) maps body to world.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gpmform._backend import ops_for

from .params import VehicleParams

__all__ = [
    "CONTROL_NAMES",
    "CONTROL_UNITS",
    "MOMENT_AXES",
    "N_CONTROLS",
    "N_STATES",
    "STATE_NAMES",
    "STATE_UNITS",
    "aero_forces",
    "dynamics_function",
    "rhs",
    "rotation_body_to_world",
    "thrust_axis_world",
]

STATE_NAMES: tuple[str, ...] = (
    "x", "y", "z", "vx", "vy", "vz",
    "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
)  # fmt: skip
STATE_UNITS: tuple[str, ...] = (
    "m", "m", "m", "m/s", "m/s", "m/s",
    "rad", "rad", "rad", "rad/s", "rad/s", "rad/s",
)  # fmt: skip
CONTROL_NAMES: tuple[str, ...] = ("U1", "U2", "U3", "U4")
CONTROL_UNITS: tuple[str, ...] = ("N", "N*m", "N*m", "N*m")
#: Which body axis each moment control acts about. Follows the seed: U2 drives pitch
#: (theta, body y), U3 drives roll (phi, body x), U4 drives yaw (psi, body z).
MOMENT_AXES: dict[str, str] = {"U2": "pitch", "U3": "roll", "U4": "yaw"}
N_STATES = 12
N_CONTROLS = 4


def _as_input(v: Any) -> Any:
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return v
    return np.asarray(v, dtype=float)


def lateral_accel(vx: Any, vy: Any, ax: Any, ay: Any) -> Any:
    """Horizontal acceleration across the horizontal velocity [m/s^2], signed (left
    positive): (v x a)_z / sqrt(vx^2 + vy^2 + 1e-4), the 1e-4 m^2/s^2 keeping it smooth at
    rest. The bank limit's row and check (g tan(phi_max) bounds it); CasADi or NumPy."""
    op = ops_for(vx, vy, ax, ay)
    return (vx * ay - vy * ax) / op.sqrt(vx**2 + vy**2 + 1e-4)


def rotation_body_to_world(phi: Any, theta: Any, psi: Any) -> list[list[Any]]:
    """Rotation matrix R = Rz(psi) Ry(theta) Rx(phi) as nested lists of entries.

    Parameters
    ----------
    phi, theta, psi : float, ndarray or casadi scalar
        Roll, pitch, yaw [rad].

    Returns
    -------
    list of 3 lists of 3 entries
        ``R[i][j]``; column j is body axis j expressed in world axes.
    """
    op = ops_for(phi, theta, psi)
    cf, sf = op.cos(phi), op.sin(phi)
    ct, st = op.cos(theta), op.sin(theta)
    cp, sp = op.cos(psi), op.sin(psi)
    return [
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]


def thrust_axis_world(phi: Any, theta: Any, psi: Any) -> tuple[Any, Any, Any]:
    """Body z axis in world axes: the seed's thrust direction terms.

    Returns ``(cos phi sin theta cos psi + sin phi sin psi,
    cos phi sin theta sin psi - sin phi cos psi, cos theta cos phi)``.
    """
    r = rotation_body_to_world(phi, theta, psi)
    return r[0][2], r[1][2], r[2][2]


def aero_forces(
    state: Any, control: Any, v_wind_world: Any, params: VehicleParams
) -> dict[str, Any]:
    """Aerodynamic force terms of :func:`rhs`, for inspection and tests.

    Parameters
    ----------
    state : ndarray, shape (12,), or casadi (12, 1)
    control : ndarray, shape (4,), or casadi (4, 1)
    v_wind_world : ndarray, shape (3,), or casadi (3, 1)
        Wind velocity in world axes [m/s].
    params : VehicleParams

    Returns
    -------
    dict
        ``"drag_world"`` (3 entries, N), ``"wind_lift"`` F_w (scalar, N, along the thrust
        axis), ``"induced_velocity"`` V_d (m/s), ``"axial_inflow"`` w_ax (m/s),
        ``"wind_moment_body"`` (3 entries, N m; the physical moment, i.e. minus the
        seed's tau_w).
    """
    p = params
    op = ops_for(state, control, v_wind_world)
    x, u, w = _as_input(state), _as_input(control), _as_input(v_wind_world)
    phi, theta, psi = x[6], x[7], x[8]
    r = rotation_body_to_world(phi, theta, psi)
    ez = (r[0][2], r[1][2], r[2][2])
    v_rel = (x[3] - w[0], x[4] - w[1], x[5] - w[2])
    # smooth |v_rel| (C-infinity; exceeds |v_rel| by at most speed_smooth_mps)
    speed = op.sqrt(v_rel[0] ** 2 + v_rel[1] ** 2 + v_rel[2] ** 2 + p.speed_smooth_mps**2)
    k_drag = 0.5 * p.air_density * p.body_area_m2 * p.drag_coeff
    drag = tuple(-k_drag * speed * vr for vr in v_rel)
    # air flowing through the rotor disc from below (along +body z) counts positive
    w_ax = -(v_rel[0] * ez[0] + v_rel[1] * ez[1] + v_rel[2] * ez[2])
    # smooth, odd momentum-theory induced velocity: sqrt(U1 / (2 rho A)) for U1 >> eps
    u1 = u[0]
    two_rho_a = 2.0 * p.air_density * p.rotor_area_m2
    v_ind = u1 / (np.sqrt(two_rho_a) * op.sqrt(op.sqrt(u1 * u1 + p.thrust_smooth_N**2)))
    f_w = two_rho_a * w_ax * v_ind
    # drag acts at the centre of pressure h above the centre of mass: M = r_cp x F_body
    f_bx = r[0][0] * drag[0] + r[1][0] * drag[1] + r[2][0] * drag[2]
    f_by = r[0][1] * drag[0] + r[1][1] * drag[1] + r[2][1] * drag[2]
    h = p.cp_offset_m
    moment = (-h * f_by, h * f_bx, 0.0 * f_bx)
    return {
        "drag_world": drag,
        "wind_lift": f_w,
        "induced_velocity": v_ind,
        "axial_inflow": w_ax,
        "wind_moment_body": moment,
    }


def rhs(
    state: Any,
    control: Any,
    v_wind_world: Any,
    params: VehicleParams,
    *,
    dv_wind_dt: Any = None,
) -> Any:
    """Time derivative of the 12-state quadrotor in a wind field.

    Parameters
    ----------
    state : ndarray, shape (12,) or (12, N); or casadi SX/MX/DM, shape (12, 1)
        ``[x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot]``
        in m, m/s, rad, rad/s (world frame, z up).
    control : ndarray, shape (4,) or (4, N); or casadi, shape (4, 1)
        ``[U1, U2, U3, U4]``: total thrust [N]; pitch, roll, yaw moments [N m]
        (see :data:`MOMENT_AXES`).
    v_wind_world : ndarray, shape (3,) or (3, N); or casadi, shape (3, 1)
        Wind velocity at the vehicle in world axes [m/s].
    params : VehicleParams
    dv_wind_dt : same kind as ``v_wind_world``, optional
        Rate of change of the wind seen by the vehicle [m/s^2]; adds the pressure-gradient
        and added-mass force rho V_b (1 + C_a) dV_w/dt. ``None`` means zero (steady air).

    Returns
    -------
    state_dot : ndarray, shape (12,) or (12, N); or casadi, shape (12, 1)
        Same kind as the inputs (CasADi if any input is a CasADi value).
    """
    p = params
    op = ops_for(state, control, v_wind_world, dv_wind_dt)
    x, u = _as_input(state), _as_input(control)
    forces = aero_forces(x, u, v_wind_world, p)
    ez = thrust_axis_world(x[6], x[7], x[8])
    lift = u[0] + forces["wind_lift"]
    drag = forces["drag_world"]
    m = p.mass_kg
    acc = [(lift * ez[i] + drag[i]) / m for i in range(3)]
    if dv_wind_dt is not None:
        dw = _as_input(dv_wind_dt)
        k_pg = p.air_density * p.body_volume_m3 * (1.0 + p.added_mass_coeff)
        acc = [acc[i] + k_pg * dw[i] / m for i in range(3)]
    acc[2] = acc[2] - p.gravity

    dphi, dtheta, dpsi = x[9], x[10], x[11]
    mx, my, mz = forces["wind_moment_body"]
    # seed: sum(tau) = tau_d - tau_f - tau_w, with tau_w = -(r_cp x F_drag)
    ddphi = ((p.iyy - p.izz) * dtheta * dpsi + u[2] - p.damping_roll * dphi + mx) / p.ixx
    ddtheta = ((p.izz - p.ixx) * dphi * dpsi + u[1] - p.damping_pitch * dtheta + my) / p.iyy
    ddpsi = ((p.ixx - p.iyy) * dphi * dtheta + u[3] - p.damping_yaw * dpsi + mz) / p.izz

    parts = [x[3], x[4], x[5], acc[0], acc[1], acc[2], dphi, dtheta, dpsi, ddphi, ddtheta, ddpsi]
    return op.stack(parts)


def dynamics_function(params: VehicleParams, *, with_wind_rate: bool = False) -> ca.Function:
    """:func:`rhs` as a :class:`casadi.Function` for fast numeric evaluation.

    Parameters
    ----------
    params : VehicleParams
    with_wind_rate : bool
        If True, a fourth input ``dv_wind_dt`` (3) is added.

    Returns
    -------
    casadi.Function
        ``f(x[12], u[4], v_wind[3]) -> xdot[12]`` (plus ``dv_wind_dt[3]`` if requested).
        Maps over columns with ``f.map(N)``.
    """
    xs = ca.SX.sym("x", N_STATES)
    us = ca.SX.sym("u", N_CONTROLS)
    ws = ca.SX.sym("v_wind", 3)
    if with_wind_rate:
        dws = ca.SX.sym("dv_wind_dt", 3)
        out = rhs(xs, us, ws, params, dv_wind_dt=dws)
        return ca.Function(
            "quadrotor_rhs", [xs, us, ws, dws], [out],
            ["x", "u", "v_wind", "dv_wind_dt"], ["xdot"],
        )  # fmt: skip
    out = rhs(xs, us, ws, params)
    return ca.Function("quadrotor_rhs", [xs, us, ws], [out], ["x", "u", "v_wind"], ["xdot"])
