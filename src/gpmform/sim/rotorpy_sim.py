"""Fly a plan in RotorPy: its ``Multirotor`` dynamics under its ``SE3Control``.

A second opinion on the plan from a simulator that is not built on the planner's model:
RotorPy integrates the rigid body with quaternions, first-order rotor dynamics, rotor
speed limits, parasitic drag and rotor (H-force and inflow) drag, and its SE(3) geometric
controller (Lee, Leok and McClamroch) tracks the plan's position, velocity, acceleration
and yaw. Each vehicle flies alone from the plan's initial state, in the run's wind
evaluated at its own position (:class:`PlanWind`, a RotorPy wind profile).

Parameter mapping (:func:`quad_params`; gpmform's :class:`~gpmform.vehicle.VehicleParams`
and limits -> RotorPy's ``quad_params`` dict):

====================  =========================================================================
RotorPy               from gpmform
====================  =========================================================================
mass, Ixx, Iyy, Izz   mass_kg, ixx, iyy, izz (Table 1); products of inertia 0
rotor_pos             the mixer's "+" layout: (+d, 0, 0), (0, +d, 0), (-d, 0, 0), (0, -d, 0),
                      d = arm_m
rotor_directions      (-1, +1, -1, +1): the mixer's reaction torques -k_d w1^2, +k_d w2^2, ...
k_eta, k_m            k_thrust, k_torque (T = k w^2, Q = k_d w^2)
rotor_speed_max       sqrt(U1_max / (4 k_thrust)): the thrust limit spread over four rotors
                      (522 rad/s for the seed); rotor_speed_min 0
c_Dx, c_Dy, c_Dz      1/2 rho S C_d (gpmform's body drag -1/2 rho S C_d |v_rel| v_rel)
k_z                   2 rho A v_h / (4 w_h): the momentum-theory inflow term of gpmform's
                      model (dU1/dv_axial = -2 rho A v_induced) linearised at hover, where
                      RotorPy's is -w k_z v_z per rotor
k_d, k_h, k_flap      0 (gpmform has no rotor H-force, translational lift or flapping)
tau_m                 :data:`MOTOR_TIME_CONSTANT_S` (gpmform's rotors are instantaneous)
====================  =========================================================================

Left out on RotorPy's side: gpmform's linear rotational damping, its centre-of-pressure
moment and the pressure-gradient force of an accelerating wind.

Gains (:class:`SE3Gains`): RotorPy's attitude law is M = J (-kp_att e_R - kd_att e_w) + w x J w,
so the attitude gains are per unit inertia and set the attitude loop's natural frequency
(sqrt(kp_att)) and damping whatever the inertia; they are chosen for the Table-1 inertia
and the rotors' moment authority (d T_max / Ixx = 10 rad/s^2 on the seed). See
``docs/export.md`` for the tuning runs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gpmform.export.frames import body_rates, quaternions

__all__ = [
    "MOTOR_TIME_CONSTANT_S",
    "PlanWind",
    "RotorPyError",
    "SE3Gains",
    "fly_rotorpy",
    "quad_params",
    "require_rotorpy",
]

#: First-order time constant [s] of RotorPy's rotors (gpmform's have none): a value for
#: 10-inch propellers at 330 rad/s hover (RotorPy's own vehicles: 0.005-0.072 s).
MOTOR_TIME_CONSTANT_S = 0.03


class RotorPyError(RuntimeError):
    """RotorPy is missing; the message says what to install."""


def require_rotorpy() -> None:
    """Raise :class:`RotorPyError` unless RotorPy imports."""
    try:
        import rotorpy.controllers.quadrotor_control  # noqa: F401
        import rotorpy.vehicles.multirotor  # noqa: F401
    except ImportError:
        raise RotorPyError(
            "--simulator rotorpy needs RotorPy; install it with pip install 'gpmform[rotorpy]'"
        ) from None


@dataclass(frozen=True)
class SE3Gains:
    """Gains of RotorPy's SE3Control for the Table-1 vehicle.

    Position: per axis kp = w^2, kd = 2 zeta w with w_xy 2 rad/s and w_z 3 rad/s, zeta 1
    (RotorPy's defaults, 6.5 / 4, are for its 0.5 kg Hummingbird of a sixth of the
    inertia). Attitude: w_att 10 rad/s, zeta 0.9, about five times the position loop and
    within the moment authority for attitude errors up to about 0.1 rad. Control step
    ``step_s`` 0.02 s (50 Hz, a position-controller rate): on the seed's first 20 s, 0.01 s
    changed the worst tracking error by 12 % and took twice as long.
    """

    kp_pos: tuple[float, float, float] = (4.0, 4.0, 9.0)
    kd_pos: tuple[float, float, float] = (4.0, 4.0, 6.0)
    kp_att: float = 100.0
    kd_att: float = 18.0
    step_s: float = 0.02

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def quad_params(vehicle, limits, gains: SE3Gains | None = None) -> dict[str, Any]:
    """RotorPy's ``quad_params`` of a gpmform vehicle and its limits (mapping: module doc)."""
    gains = gains or SE3Gains()
    p = vehicle
    d = p.arm_m
    w_hover = math.sqrt(p.mass_kg * p.gravity / (4.0 * p.k_thrust))
    v_induced = math.sqrt(p.mass_kg * p.gravity / (2.0 * p.air_density * p.rotor_area_m2))
    c_d = 0.5 * p.air_density * p.body_area_m2 * p.drag_coeff
    return {
        "mass": p.mass_kg,
        "Ixx": p.ixx,
        "Iyy": p.iyy,
        "Izz": p.izz,
        "Ixy": 0.0,
        "Iyz": 0.0,
        "Ixz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {
            "r1": np.array([d, 0.0, 0.0]),
            "r2": np.array([0.0, d, 0.0]),
            "r3": np.array([-d, 0.0, 0.0]),
            "r4": np.array([0.0, -d, 0.0]),
        },
        "rotor_directions": np.array([-1, 1, -1, 1]),
        "rI": np.zeros(3),
        "c_Dx": c_d,
        "c_Dy": c_d,
        "c_Dz": c_d,
        "k_eta": p.k_thrust,
        "k_m": p.k_torque,
        "k_d": 0.0,
        "k_z": 2.0 * p.air_density * p.rotor_area_m2 * v_induced / (4.0 * w_hover),
        "k_h": 0.0,
        "k_flap": 0.0,
        "tau_m": MOTOR_TIME_CONSTANT_S,
        "rotor_speed_min": 0.0,
        "rotor_speed_max": math.sqrt(float(limits.u1_N[1]) / (4.0 * p.k_thrust)),
        "motor_noise_std": 0.0,
        "kp_att": gains.kp_att,
        "kd_att": gains.kd_att,
    }


class PlanWind:
    """A RotorPy wind profile (``update(t, position) -> wind``, world frame [m/s]) of a
    gpmform wind field, seen by vehicle ``index`` of ``n_vehicles``.

    gpmform's flight winds take one row per vehicle (the followers meet the random wind
    and the turbulence later than the leader), so the field is evaluated for all rows with
    this vehicle's position and its own row is returned.
    """

    def __init__(self, field, index: int, n_vehicles: int) -> None:
        self.field, self.index, self.n = field, int(index), int(n_vehicles)

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        p = np.repeat(np.asarray(position, dtype=float).reshape(3, 1), self.n, axis=1)
        w = np.asarray(self.field.velocity_world(np.full(self.n, float(t)), p), dtype=float)
        w = np.broadcast_to(w.reshape(3, -1), (3, self.n))
        return np.array(w[:, self.index])


def _initial_state(x12: np.ndarray, omega0: np.ndarray) -> dict[str, np.ndarray]:
    q = quaternions(np.asarray(x12[6:9], dtype=float))
    w = body_rates(np.asarray(x12[6:9], dtype=float), np.asarray(x12[9:12], dtype=float))
    return {
        "x": np.array(x12[0:3], dtype=float),
        "v": np.array(x12[3:6], dtype=float),
        "q": q,
        "w": w,
        "wind": np.zeros(3),
        "rotor_speeds": np.array(omega0, dtype=float),
    }


def _rk4_step(vehicle, state: dict, cmd: dict, h: float) -> dict:
    """One classical RK4 step of RotorPy's own state derivative (``Multirotor._s_dot_fn``)
    for the commanded rotor speeds held over the step, as ``Multirotor.step`` does with
    scipy's adaptive RK45 (4 derivative evaluations instead of 7-14 and no solver set-up;
    ``tests/sim/test_sim_rotorpy.py`` checks it against ``Multirotor.step``)."""
    from rotorpy.vehicles.multirotor import Multirotor

    w_cmd = np.clip(
        vehicle.get_cmd_motor_speeds(state, cmd), vehicle.rotor_speed_min, vehicle.rotor_speed_max
    )
    s = Multirotor._pack_state(state)
    k1 = vehicle._s_dot_fn(0.0, s, w_cmd)
    k2 = vehicle._s_dot_fn(0.0, s + 0.5 * h * k1, w_cmd)
    k3 = vehicle._s_dot_fn(0.0, s + 0.5 * h * k2, w_cmd)
    k4 = vehicle._s_dot_fn(0.0, s + h * k3, w_cmd)
    new = Multirotor._unpack_state(s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    new["q"] = new["q"] / np.linalg.norm(new["q"])
    new["rotor_speeds"] = np.clip(
        new["rotor_speeds"], vehicle.rotor_speed_min, vehicle.rotor_speed_max
    )
    return new


def fly_rotorpy(
    plan, wind, *, gains: SE3Gains | None = None, integrator: str = "rk4"
) -> dict[str, dict[str, float]]:
    """Fly every vehicle of ``plan`` in RotorPy through ``wind`` (a gpmform wind field).

    ``integrator``: ``"rk4"`` (fixed-step RK4 of RotorPy's dynamics at the control step)
    or ``"rotorpy"`` (``Multirotor.step``, scipy's RK45 per control step).

    Returns
    -------
    dict
        Per vehicle name: ``max_tracking_error_m``, ``rms_tracking_error_m`` (on the plan's
        sample grid), ``saturated_fraction`` (share of control steps where a commanded
        rotor speed was outside [0, rotor_speed_max] and clipped), ``max_rotor_speed_radps``
        and ``completed`` (False if the vehicle diverged: non-finite state or 100 m off).
    """
    require_rotorpy()
    if integrator not in ("rk4", "rotorpy"):
        raise ValueError(f"integrator must be 'rk4' or 'rotorpy' (got {integrator!r})")
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    from gpmform.export.curves import PlanCurves

    gains = gains or SE3Gains()
    params = quad_params(plan.scenario.vehicle, plan.scenario.limits, gains)
    dt_plan = float(plan.t[1] - plan.t[0])
    sub = max(1, int(round(dt_plan / gains.step_s)))
    h = dt_plan / sub
    t = plan.t[0] + np.arange((plan.t.size - 1) * sub + 1) * h
    curves = PlanCurves(plan)
    ref = curves(t)
    jerk = curves.jerk(t)
    out = {}
    for i, name in enumerate(plan.vehicle_names):
        omega0 = np.sqrt(np.clip(plan.rotor_speeds[i, 0] ** 2, 0.0, None))
        if not np.all(np.isfinite(omega0)):
            omega0 = np.full(4, math.sqrt(params["mass"] * 9.81 / (4 * params["k_eta"])))
        state = _initial_state(plan.states[i, 0], omega0)
        vehicle = Multirotor(params, initial_state=state, control_abstraction="cmd_motor_speeds")
        ctrl = SE3Control(params)
        ctrl.kp_pos, ctrl.kd_pos = np.array(gains.kp_pos), np.array(gains.kd_pos)
        profile = PlanWind(wind, i, plan.n_vehicles)
        err = np.full(plan.t.size, np.inf)
        saturated, w_max, completed = 0, 0.0, True
        for k in range(t.size):
            flat = {
                "x": ref.position[i, k],
                "x_dot": ref.velocity[i, k],
                "x_ddot": ref.acceleration[i, k],
                "x_dddot": jerk[i, k, 3:6],
                "x_ddddot": np.zeros(3),
                "yaw": ref.yaw[i, k],
                "yaw_dot": ref.yaw_rate[i, k],
            }
            if k % sub == 0:
                e = float(np.linalg.norm(state["x"] - flat["x"]))
                err[k // sub] = e
                if not (np.isfinite(e) and e < 100.0):
                    completed = False
                    break
            if k == t.size - 1:
                break
            state["wind"] = profile.update(t[k], state["x"])
            cmd = ctrl.update(t[k], state, flat)
            w_cmd = cmd["cmd_motor_speeds"]
            if np.any(w_cmd < params["rotor_speed_min"]) or np.any(
                w_cmd > params["rotor_speed_max"]
            ):
                saturated += 1
            if integrator == "rk4":
                state = _rk4_step(vehicle, state, cmd, h)
            else:
                state = vehicle.step(state, cmd, h)
            w_max = max(w_max, float(np.max(state["rotor_speeds"])))
        done = err[np.isfinite(err)]
        out[name] = {
            "max_tracking_error_m": float(done.max()) if completed else float("inf"),
            "rms_tracking_error_m": float(np.sqrt(np.mean(done**2))) if completed else float("inf"),
            "saturated_fraction": saturated / max(1, t.size - 1),
            "max_rotor_speed_radps": w_max,
            "completed": completed,
        }
    return out
