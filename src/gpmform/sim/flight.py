"""Closed-loop flight of a plan: every vehicle tracks its planned trajectory in a given wind.

The closed loop (vehicle dynamics, controller, integral of the position error) is integrated
by classical fixed-step RK4 on the plan's sample grid divided into ``substeps``; the
controller is evaluated at every RK stage (a continuous-time controller). The vehicle model
is the planner's own :func:`gpmform.vehicle.rhs` (compiled with the control law into one
CasADi function, mapped over the vehicles), fed with the wind at each vehicle's position.
The reference between plan samples is interpolated linearly.

Recorded on the plan's grid: states, controls, rotor speeds, tracking error
``|p_i - p_i,ref|``, formation error ``|p_L - p_i - offset_i|`` (Euclidean, so at least the
per-axis error the planner bounds), clearance from the keep-out cylinders (horizontal
distance to the wall, >= R_s required) and above the exact terrain, and shaft power.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from gpmform.planfolder import Plan
from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES, power_components, rhs, shaft_power
from gpmform.wind import WindField
from gpmform.world.clearance import (
    checked_state_bounds,
    ground_clearance,
    min_separation,
    obstacle_clearance,
)

from .controller import TrackingGains, control_law

__all__ = ["Flight", "fly"]


@dataclass
class Flight:
    """A flown trajectory. Dimensions: V vehicles, M samples (the plan's grid).

    Attributes
    ----------
    t : ndarray, shape (M,)
    states : ndarray, shape (V, M, 12)
    controls : ndarray, shape (V, M, 4)
    rotor_speeds : ndarray, shape (V, M, 4)           [rad/s]
    tracking_error : ndarray, shape (V, M)            [m]
    formation_error : ndarray, shape (V, M)           [m], zero for the leader
    obstacle_clearance : ndarray, shape (V, M)        [m] to the nearest cylinder wall
    terrain_clearance : ndarray, shape (V, M)         [m]
    shaft_power : ndarray, shape (V, M)               [W], the rotor coefficients' k_d w^3
    saturated : ndarray of bool, shape (V, M)         a control limit was active
    power : dict of ndarray, shape (V, M)             [W] ``"shaft"`` and ``"electrical"``
                                                      in the plan's power model
                                                      (``vehicle.power_components``) and
                                                      the wind flown
    limits : dict                                     the thresholds the metrics use (the
                                                      state-bound one adds the plan's own
                                                      violation)
    terrain_floor : ndarray, shape (M,), optional     [m] the least clearance each sample
                                                      allows (``FormationModel.ground_floor``:
                                                      0 in a take-off or landing); default
                                                      ``limits["ground_clearance_m"]``
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    rotor_speeds: np.ndarray
    tracking_error: np.ndarray
    formation_error: np.ndarray
    obstacle_clearance: np.ndarray
    terrain_clearance: np.ndarray
    shaft_power: np.ndarray
    saturated: np.ndarray
    limits: dict[str, Any] = field(default_factory=dict)
    power: dict[str, np.ndarray] = field(default_factory=dict)
    terrain_floor: np.ndarray | None = None

    @property
    def energy_J(self) -> np.ndarray:
        """Shaft energy of each vehicle [J], shape (V,)."""
        return np.trapezoid(self.shaft_power, self.t, axis=1)

    @property
    def formation_error_max_t(self) -> np.ndarray:
        """Worst follower's formation error at each sample [m], shape (M,)."""
        return self.formation_error.max(axis=0)

    def bound_excess(self) -> dict[str, float]:
        """The worst violation of each state and control bound, by name (``state.vx``,
        ``control.U1``; 0 where kept) over every vehicle and sample, in SI units."""
        lim = self.limits
        out = {}
        for kind, names, values, bounds in (
            ("state", STATE_NAMES, self.states, lim["state_bounds"]),
            ("control", CONTROL_NAMES, self.controls, lim["control_bounds"]),
        ):
            b = np.asarray(bounds, dtype=float)
            viol = np.maximum(b[:, 0] - values, 0.0) + np.maximum(values - b[:, 1], 0.0)
            viol = np.where(np.isfinite(viol), viol, 0.0)
            for j, name in enumerate(names):
                if np.isfinite(b[j]).any():
                    out[f"{kind}.{name}"] = float(viol[..., j].max(initial=0.0))
        return out

    def metrics(self) -> dict[str, Any]:
        """Scalar summary and constraint flags of the flight: per family (formation,
        clearances, ceiling, separation, the state bounds together) and per bound
        (``keeps_bound``), each with its worst excess past its limit (``excess``, > 0 where
        broken, in the limit's units)."""
        lim = self.limits
        s = self.states
        bounds = self.bound_excess()
        states_only = [v for k, v in bounds.items() if k.startswith("state.")]
        min_sep = min_separation(s[..., 0:3])
        m: dict[str, Any] = {
            "max_formation_error_m": float(self.formation_error.max()),
            "max_tracking_error_m": float(self.tracking_error.max()),
            "rms_tracking_error_m": float(np.sqrt(np.mean(self.tracking_error**2))),
            "min_obstacle_clearance_m": float(self.obstacle_clearance.min()),
            "min_terrain_clearance_m": float(self.terrain_clearance.min()),
            "max_altitude_m": float(s[..., 2].max()),
            "max_state_bound_violation": max(states_only, default=0.0),
            "min_separation_m": min_sep,
            "energy_J": float(self.energy_J.sum()),
            **{
                f"{k}_Wh": float(np.trapezoid(v, self.t, axis=1).sum() / 3600.0)
                for k, v in self.power.items()
            },
            "terminal_error_m": float(self.tracking_error[:, -1].max()),
            "saturated_fraction": float(self.saturated.mean()),
            "finite": bool(np.all(np.isfinite(s))),
        }
        allowed = lim["max_bound_violation"]
        excess = {
            "formation": m["max_formation_error_m"] - lim["formation_tolerance_m"],
            "obstacles": lim["safety_distance_m"] - m["min_obstacle_clearance_m"],
            "terrain": (
                lim["ground_clearance_m"] - m["min_terrain_clearance_m"]
                if self.terrain_floor is None
                else float(np.max(self.terrain_floor[None, :] - self.terrain_clearance))
            ),
            "ceiling": m["max_altitude_m"] - lim["ceiling_m"],
            **(
                {"above_ground": float(self.terrain_clearance.max()) - lim["max_agl_m"]}
                if lim.get("max_agl_m") is not None
                else {}
            ),
            "separation": lim["min_separation_m"] - min_sep,
            "state_bounds": m["max_state_bound_violation"] - allowed,
        }
        keeps = {k: bool(v <= 0.0 and m["finite"]) for k, v in excess.items()}
        m["keeps"] = keeps
        m["keeps_all"] = all(keeps.values())
        m["keeps_bound"] = {k: bool(v <= allowed and m["finite"]) for k, v in bounds.items()}
        m["excess"] = {**excess, **{k: v - allowed for k, v in bounds.items()}}
        return m


def fly(
    plan: Any,
    wind: WindField | None = None,
    *,
    gains: TrackingGains | None = None,
    substeps: int = 1,
    initial_error: np.ndarray | None = None,
) -> Flight:
    """Fly ``plan`` closed loop through ``wind``.

    Parameters
    ----------
    plan : gpmform.Plan
    wind : WindField, optional
        NumPy-evaluable field; default the planning wind (the scenario's own). A field that
        depends on time only (every seed component but shear, and Dryden turbulence) is
        evaluated once on the whole time grid; otherwise at every RK stage.
    gains : TrackingGains, optional
    substeps : int
        RK4 steps per plan sample interval (>= 1).
    initial_error : ndarray, shape (V, 12) or (12,), optional
        Added to the planned initial states.

    Returns
    -------
    Flight
    """
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1 (got {substeps!r})")
    substeps = int(substeps)
    model = plan.model
    wind = model.scenario.wind if wind is None else wind
    gains = gains or TrackingGains()
    n_v, m = plan.states.shape[0], plan.t.size
    t_grid = np.asarray(plan.t, dtype=float)
    dt = float(t_grid[1] - t_grid[0])
    h = dt / substeps
    n_steps = (m - 1) * substeps
    # reference at every half step (the RK4 stage times), linear between plan samples
    ref = np.concatenate((plan.states, plan.controls), axis=2)  # (V, M, 16)
    half = np.arange(2 * n_steps + 1) / (2 * substeps)  # in plan-sample units
    j = np.minimum(np.floor(half).astype(int), m - 2)
    wgt = (half - j)[None, :, None]
    ref_h = (1.0 - wgt) * ref[:, j] + wgt * ref[:, j + 1]  # (V, 2 n_steps + 1, 16)
    t_h = t_grid[0] + half * dt
    stage_fun, step_fun = _closed_loop_functions(model, gains, h)
    y = np.zeros((n_v, 15))
    y[:, :12] = plan.states[:, 0]
    if initial_error is not None:
        y[:, :12] += np.broadcast_to(np.asarray(initial_error, dtype=float), (n_v, 12))
    states = np.full((n_v, m, 12), np.nan)
    controls = np.full((n_v, m, 4), np.nan)
    saturated = np.ones((n_v, m), dtype=bool)
    lim = gains.integral_limit_m_s
    contact = _ground_contact(model, t_grid[0] + np.arange(n_steps + 1) * h)

    if _time_only(wind):
        t_mat = np.broadcast_to(t_h, (n_v, t_h.size))
        w_h = np.asarray(wind.velocity_world(t_mat, np.zeros((3, n_v, t_h.size))), dtype=float)
        w_h = np.broadcast_to(w_h, (3, n_v, t_h.size))
        step = step_fun.map(n_v)
        for k in range(n_steps):
            i0 = 2 * k
            y_new, u, sat = step(
                y.T, ref_h[:, i0].T, ref_h[:, i0 + 1].T, ref_h[:, i0 + 2].T,
                w_h[:, :, i0], w_h[:, :, i0 + 1], w_h[:, :, i0 + 2],
            )  # fmt: skip
            if k % substeps == 0:
                s = k // substeps
                states[:, s], controls[:, s] = y[:, :12], np.asarray(u).T
                saturated[:, s] = np.asarray(sat).ravel() > 0.5
            y = contact(k + 1, np.asarray(y_new).T)
            if not np.all(np.isfinite(y)):
                break
    else:
        stage = stage_fun.map(n_v)

        def f(i: int, yy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            v_w = np.asarray(wind.velocity_world(np.full(n_v, t_h[i]), yy[:, 0:3].T))
            yd, u, sat = stage(yy.T, ref_h[:, i].T, np.broadcast_to(v_w, (3, n_v)))
            return np.asarray(yd).T, np.asarray(u).T, np.asarray(sat).ravel() > 0.5

        for k in range(n_steps):
            i0 = 2 * k
            k1, u, sat = f(i0, y)
            if k % substeps == 0:
                s = k // substeps
                states[:, s], controls[:, s], saturated[:, s] = y[:, :12], u, sat
            k2 = f(i0 + 1, y + 0.5 * h * k1)[0]
            k3 = f(i0 + 1, y + 0.5 * h * k2)[0]
            k4 = f(i0 + 2, y + h * k3)[0]
            y = contact(k + 1, y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
            y[:, 12:] = np.clip(y[:, 12:], -lim, lim)
            if not np.all(np.isfinite(y)):
                break
    if np.all(np.isfinite(y)):  # the final sample
        v_w = np.asarray(wind.velocity_world(np.full(n_v, t_h[-1]), y[:, 0:3].T))
        _, u, sat = stage_fun.map(n_v)(y.T, ref_h[:, -1].T, np.broadcast_to(v_w, (3, n_v)))
        states[:, -1], controls[:, -1] = y[:, :12], np.asarray(u).T
        saturated[:, -1] = np.asarray(sat).ravel() > 0.5
    return _record(plan, states, controls, saturated, wind)


def _ground_contact(model: Any, t_steps: np.ndarray) -> Any:
    """``contact(k, y)``: the ground holding up a vehicle at step k of a take-off or landing
    phase (``FormationModel.ground_floor`` 0 there): below the terrain's data it is put back
    on it and its sinking stopped (an inelastic contact). In the formation flight nothing
    holds it up, so a vehicle that sinks below the ground there is a broken clearance."""
    on_ground = model.ground_floor(t_steps) <= 0.0 if model.has_ground_phases else None
    terrain = model.terrain

    def contact(k: int, y: np.ndarray) -> np.ndarray:
        if on_ground is None or not on_ground[min(k, on_ground.size - 1)]:
            return y
        ground = np.asarray(terrain.height_exact(y[:, 0], y[:, 1]), dtype=float).ravel()
        below = y[:, 2] < ground
        if np.any(below):
            y = y.copy()
            y[below, 2] = ground[below]
            y[below, 5] = np.maximum(y[below, 5], 0.0)
        return y

    return contact


def _closed_loop_functions(model: Any, gains: TrackingGains, h: float) -> tuple[Any, Any]:
    """CasADi functions of one vehicle's closed loop (cached per model, gains and step).

    ``stage(y[15], ref[16], v_wind[3]) -> (ydot, u, active)`` with y = [x (12), integral of
    the position error (3)]; ``step(y, ref0, ref_half, ref1, w0, w_half, w1) -> (y_next,
    u0, active0)``: one classical RK4 step of length h for a wind known at the stage times.
    The dynamics are :func:`gpmform.vehicle.rhs` (the planner's model, written once).
    """
    key = (id(model), gains, h)
    hit = _FUNCTIONS.get(key)
    if hit is not None and hit[0] is model:
        return hit[1], hit[2]
    params, bounds = model.params, model.control_bounds
    rate_limits = (
        np.minimum(-model.state_bounds[9:12, 0], model.state_bounds[9:12, 1])
        if gains.limit_rates
        else None
    )
    lim = gains.integral_limit_m_s
    y = ca.SX.sym("y", 15)
    r = ca.SX.sym("ref", 16)
    w = ca.SX.sym("v_wind", 3)

    def ydot(yy: Any, rr: Any, ww: Any) -> tuple[Any, Any, Any]:
        x, integ = yy[0:12], yy[12:15]
        u, e_p, active = control_law(
            x, integ, rr[0:12], rr[12:16], params, bounds, gains, rate_limits
        )
        xdot = rhs(x, u, ww, params)
        # anti-windup: an integral at its clamp stops growing outward
        de = ca.vertcat(
            *[ca.if_else(ca.logic_and(ca.fabs(integ[i]) >= lim, e_p[i] * integ[i] > 0), 0.0,
                         e_p[i]) for i in range(3)]
        )  # fmt: skip
        return ca.vertcat(xdot, de), u, active

    yd, u, act = ydot(y, r, w)
    stage = ca.Function("closed_loop", [y, r, w], [yd, u, act], ["y", "ref", "v_wind"],
                        ["ydot", "u", "active"])  # fmt: skip
    r0, rm, r1 = (ca.SX.sym(n, 16) for n in ("ref0", "ref_half", "ref1"))
    w0, wm, w1 = (ca.SX.sym(n, 3) for n in ("w0", "w_half", "w1"))
    k1, u0, a0 = ydot(y, r0, w0)
    k2 = ydot(y + 0.5 * h * k1, rm, wm)[0]
    k3 = ydot(y + 0.5 * h * k2, rm, wm)[0]
    k4 = ydot(y + h * k3, r1, w1)[0]
    y1 = y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    y1 = ca.vertcat(y1[0:12], ca.fmin(ca.fmax(y1[12:15], -lim), lim))
    step = ca.Function("closed_loop_rk4", [y, r0, rm, r1, w0, wm, w1], [y1, u0, a0])
    if len(_FUNCTIONS) > 16:
        _FUNCTIONS.clear()
    _FUNCTIONS[key] = (model, stage, step)
    return stage, step


_FUNCTIONS: dict[Any, tuple[Any, Any, Any]] = {}


def _time_only(field: Any) -> bool:
    """True if ``field`` provably ignores position (then it can be sampled on a time grid)."""
    from gpmform.wind import DrydenTurbulence, HybridWind

    from .flight_wind import PartialWind, ShiftedWind, SuperposedWind

    if isinstance(field, DrydenTurbulence):
        return True
    if isinstance(field, ShiftedWind):
        return _time_only(field.field)
    if isinstance(field, SuperposedWind):
        return all(_time_only(f) for f in field.fields)
    if isinstance(field, PartialWind):
        return all(_time_only(c) for c, _ in field.parts)
    if isinstance(field, HybridWind):
        return all(_time_only(c) for c in field.components)
    try:
        t, p = ca.SX.sym("t"), ca.SX.sym("p", 3)
        v = ca.vertcat(field.velocity_world(t, p))
        return ca.jacobian(v, p).nnz() == 0
    except Exception:  # a numeric-only field of unknown form: evaluate per stage
        return False


def _record(
    plan: Plan, states: np.ndarray, controls: np.ndarray, saturated: np.ndarray, wind: Any
) -> Flight:
    model = plan.model
    scn = model.scenario
    params = model.params
    n_v = states.shape[0]
    from gpmform.vehicle import rotor_speeds_squared

    w2 = np.stack([np.asarray(rotor_speeds_squared(controls[i].T, params)).T for i in range(n_v)])
    omega = np.sqrt(np.maximum(w2, 0.0))
    power_kd = np.stack([np.asarray(shaft_power(omega[i].T, params)).ravel() for i in range(n_v)])
    pos = states[..., 0:3]
    tracking = np.linalg.norm(pos - plan.states[..., 0:3], axis=2)
    # the model's frame, from the plan's scaled slots for a reconfiguring formation
    formation = np.linalg.norm(model.formation_error(states, plan.scale), axis=2)
    px, py = pos[..., 0], pos[..., 1]
    obs = obstacle_clearance(model.keepouts, px, py, model.zones)
    ground = ground_clearance(model.terrain, px, py, pos[..., 2])
    sb = checked_state_bounds(model.state_bounds, scn.limits.ceiling_m)
    # a flight is not blamed for the plan's own bound violation (judged by the planner)
    plan_viol = np.maximum(sb[:, 0] - plan.states, 0.0) + np.maximum(plan.states - sb[:, 1], 0.0)
    plan_viol = float(np.where(np.isfinite(plan_viol), plan_viol, 0.0).max(initial=0.0))
    limits = {
        "formation_tolerance_m": scn.formation.tolerance_m,
        "safety_distance_m": scn.limits.safety_distance_m,
        "ground_clearance_m": scn.limits.ground_clearance_m,
        "ceiling_m": scn.limits.ceiling_m,
        "max_agl_m": scn.limits.max_agl_m,
        "min_separation_m": scn.formation.min_separation_m,
        "max_bound_violation": scn.verification.max_bound_violation + plan_viol,
        "state_bounds": sb.tolist(),
        "control_bounds": model.control_bounds.tolist(),
    }
    # the plan's power model in the wind flown (the plan's Wh are the same model's)
    # (one row of times per vehicle, as the closed loop evaluates it)
    t_mat = np.broadcast_to(np.asarray(plan.t, dtype=float), (n_v, plan.t.size))
    w_all = np.asarray(wind.velocity_world(t_mat, np.moveaxis(states[..., 0:3], 2, 0)), float)
    w_all = np.broadcast_to(w_all, (3, n_v, plan.t.size))
    power: dict[str, list[np.ndarray]] = {"shaft": [], "electrical": []}
    for i in range(n_v):
        pc = power_components(states[i].T, controls[i].T, w_all[:, i], params)
        for k in power:
            power[k].append(np.asarray(pc[k], dtype=float).ravel())

    def nan_to(a: np.ndarray, nan: float) -> np.ndarray:  # infinities stay infinite
        return np.nan_to_num(a, nan=nan, posinf=np.inf, neginf=-np.inf)

    return Flight(
        plan.t,
        states,
        controls,
        omega,
        nan_to(tracking, nan=np.inf),
        nan_to(formation, nan=np.inf),
        nan_to(obs, nan=-np.inf),
        nan_to(ground, nan=-np.inf),
        power_kd,
        saturated,
        limits,
        {k: np.stack(v) for k, v in power.items()},
        model.ground_floor(plan.t) if model.has_ground_phases else None,
    )
