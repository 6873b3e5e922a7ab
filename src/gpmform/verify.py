"""Dense-grid verification of a plan: a solver "success" is not a verified plan.

Every vehicle's interpolated trajectory is sampled at ``samples_per_second`` (>= 20 Hz) and
checked for

* the dynamics residual ``|dx/dt - f(t, x, u)|`` (dx/dt of the state polynomial, f the
  model in the scenario's wind at the vehicle's own position), SI units per state;
* state and control bound violations (including the ceiling, the bank limit and rotor
  thrusts that would need a negative rotor speed squared);
* the horizontal clearance from every keep-out cylinder (>= R_s) and the height above the
  exact terrain (>= the ground clearance);
* the formation error ``|p_L - p_i - offset_i|`` per axis (in the ``heading`` frame from the
  slot turned with the leader and scaled by the formation scale s) and the terminal position
  error.

``status`` is ``"verified"`` only if every check passes its threshold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gpmform.formation import FormationModel
from gpmform.formation.model import GROUND_CONTACT_M
from gpmform.vehicle import lateral_accel, rotor_speeds_squared
from gpmform.world.clearance import (
    checked_state_bounds,
    ground_clearance,
    min_separation,
    obstacle_clearance,
)

__all__ = ["Check", "verify_samples"]


@dataclass(frozen=True)
class Check:
    """One line of the verification table."""

    name: str
    value: float
    limit: float
    sense: str  # "<=" or ">="
    unit: str

    @property
    def passed(self) -> bool:
        # NaN (a broken evaluation) fails; +inf is "nothing to be near" (no keep-out, a
        # single vehicle) and passes a ">=" check
        if np.isnan(self.value):
            return False
        return self.value <= self.limit if self.sense == "<=" else self.value >= self.limit

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": float(self.value),
            "limit": float(self.limit),
            "sense": self.sense,
            "unit": self.unit,
            "passed": bool(self.passed),
        }


def verify_samples(
    model: FormationModel,
    t: np.ndarray,
    states: np.ndarray,
    controls: np.ndarray,
    state_rates: np.ndarray,
    scale: np.ndarray | None = None,
) -> tuple[list[Check], dict[str, Any]]:
    """Run every check on sampled trajectories.

    Parameters
    ----------
    model : FormationModel
    t : ndarray, shape (M,)
    states : ndarray, shape (V, M, 12)
    controls : ndarray, shape (V, M, 4)
    state_rates : ndarray, shape (V, M, 12)
        dx/dt of each vehicle's interpolated state.
    scale : ndarray, shape (M,), optional
        The formation scale s of a reconfiguring formation: the formation error is measured
        from the scaled slots s r_i (else s = 1).

    Returns
    -------
    checks : list of Check
    details : dict
        Per-vehicle extremes and the sampled formation error (V, M, 3), residual (V, M, 12).
    """
    scn = model.scenario
    lim, ver = scn.limits, scn.verification
    n_v, m = states.shape[0], t.size
    f_map = model.rhs_fun.map(m)
    resid = np.empty_like(states)
    for i in range(n_v):
        f = np.asarray(f_map(t[None, :], states[i].T, controls[i].T)).T
        resid[i] = state_rates[i] - f
    # bounds: states, ceiling, controls, bank, rotor feasibility
    sb = checked_state_bounds(model.state_bounds, lim.ceiling_m)
    cb = model.control_bounds
    s_viol = np.maximum(sb[:, 0] - states, 0.0) + np.maximum(states - sb[:, 1], 0.0)
    s_viol = np.where(np.isfinite(s_viol), s_viol, 0.0)
    c_viol = np.maximum(cb[:, 0] - controls, 0.0) + np.maximum(controls - cb[:, 1], 0.0)
    v, a_world = states[..., 3:6], state_rates[..., 3:6]
    a_lat = lateral_accel(v[..., 0], v[..., 1], a_world[..., 0], a_world[..., 1])
    bank_viol = np.maximum(np.abs(a_lat) - model.max_lateral_accel, 0.0)
    w2 = np.stack(
        [np.asarray(rotor_speeds_squared(controls[i].T, model.params)).T for i in range(n_v)]
    )
    rotor_viol = np.maximum(-w2 * model.params.k_thrust, 0.0)  # N of "pulling" thrust
    bound_viol = max(
        float(s_viol.max(initial=0.0)),
        float(c_viol.max(initial=0.0)),
        float(bank_viol.max(initial=0.0)),
        float(rotor_viol.max(initial=0.0)),
    )
    # clearances
    px, py, pz = states[..., 0], states[..., 1], states[..., 2]
    obs = obstacle_clearance(model.keepouts, px, py, model.zones)
    min_obs = float(obs.min())
    ground = ground_clearance(model.terrain, px, py, pz)
    # the formation flight keeps limits.ground_clearance_m; a take-off or landing phase
    # only the ground itself (it starts or ends there)
    # a plan without ground phases is its formation flight (a free time's end included)
    t_a, t_b = model.flight_span() if model.has_ground_phases else (float(t[0]), float(t[-1]))
    in_flight = (t >= t_a - 1e-9) & (t <= t_b + 1e-9)
    flying = np.where(in_flight, ground, np.inf)
    min_ground = float(flying.min())
    # the closest two vehicles come to each other (any pair, any sample)
    min_sep = min_separation(states[..., 0:3])
    # formation and terminal errors
    form = model.formation_error(states, scale)
    max_form = float(np.abs(form[1:]).max(initial=0.0))
    # the goal slots at full size: a reconfiguring formation arrives at s = 1
    # at the formation flight's end (between two samples before a landing: linear in
    # time there, an error of a h^2 / 8 at most)
    end = np.stack([[np.interp(t_b, t, states[i, :, j]) for j in (0, 1, 2, 8)]
                    for i in range(n_v)])  # fmt: skip
    goal = model.slot_positions(np.asarray(scn.mission.goal_m), float(end[0, 3]))
    term = float(np.max(np.linalg.norm(end[:, 0:3] - goal, axis=1)))
    kin = np.abs(resid[..., [0, 1, 2, 6, 7, 8]]).max()
    dyn = np.abs(resid[..., [3, 4, 5, 9, 10, 11]]).max()
    checks = [
        Check(
            "dynamics residual, kinematic rows",
            float(kin),
            ver.max_dynamics_residual,
            "<=",
            "m/s, rad/s",
        ),
        Check(
            "dynamics residual, acceleration rows",
            float(dyn),
            ver.max_dynamics_residual,
            "<=",
            "m/s^2, rad/s^2",
        ),
        Check("bound violation", bound_viol, ver.max_bound_violation, "<=", "SI"),
        Check("obstacle clearance", min_obs, lim.safety_distance_m, ">=", "m"),
        Check("terrain clearance", min_ground, lim.ground_clearance_m, ">=", "m"),
        *(
            [Check("height above ground", float(ground.max()), lim.max_agl_m, "<=", "m")]
            if lim.max_agl_m is not None
            else []
        ),
        *_ground_phase_checks(model, t, states, ground, in_flight),
        Check("formation error", max_form, ver.max_formation_error_m, "<=", "m"),
        Check("vehicle separation", min_sep, scn.formation.min_separation_m, ">=", "m"),
        Check("terminal position error", term, ver.max_terminal_error_m, "<=", "m"),
    ]
    per_vehicle = _per_vehicle(
        model, resid, s_viol, c_viol, bank_viol, w2, states, a_lat, obs, flying, form
    )
    details = {
        "per_vehicle": per_vehicle,
        "residual": resid,
        "rotor_speeds_squared": w2,  # (V, M, 4) [(rad/s)^2], may be negative if infeasible
        "formation_error": form,
        "obstacle_clearance": obs,
        "terrain_clearance": ground,
        "lateral_accel": a_lat,  # (V, M) [m/s^2], the bank limit's measure
        "max_dynamics_residual": float(max(kin, dyn)),
        "max_dynamics_residual_by_state": np.abs(resid).max(axis=(0, 1)).tolist(),
        "worst_vehicle_residual": int(np.argmax(np.abs(resid).max(axis=(1, 2)))),
        "max_bound_violation": bound_viol,
        "min_obstacle_clearance_m": min_obs,
        "min_terrain_clearance_m": min_ground,
        "min_separation_m": min_sep,
        "max_formation_error_m": max_form,
        "terminal_position_error_m": term,
    }
    return checks, details


def _ground_phase_checks(
    model: FormationModel,
    t: np.ndarray,
    states: np.ndarray,
    ground: np.ndarray,
    in_flight: np.ndarray,
) -> list[Check]:
    """The checks of a take-off and a landing (none without them): no vehicle below the
    raw ground in them; at the take-off's first and the landing's last sample the lowest
    vehicle on the ground (within the smooth surface's gap to the data, ``terrain.above_m``
    + ``below_m``, and ``verification.max_terminal_error_m``), every other within
    ``GROUND_CONTACT_M`` of its own ground, and every vehicle at rest."""
    ends = [0 if p.name == "takeoff" else t.size - 1 for p in model.phases if p.on_ground]
    if not ends:
        return []
    ver, ter = model.scenario.verification, model.terrain
    low = float(np.min(ground[:, ~in_flight]))
    contact = max(float(np.min(ground[:, k])) for k in ends)
    highest = max(float(np.max(ground[:, k])) for k in ends)
    speed = max(float(np.max(np.linalg.norm(states[:, k, 3:6], axis=1))) for k in ends)
    return [
        Check("take-off and landing ground clearance", low, -ver.max_bound_violation, ">=", "m"),
        Check(
            "on the ground at take-off and landing",
            contact,
            ter.above_m + ter.below_m + ver.max_terminal_error_m,
            "<=",
            "m",
        ),
        Check(
            "every vehicle by its ground at take-off and landing",
            highest,
            GROUND_CONTACT_M,
            "<=",
            "m",
        ),  # fmt: skip
        Check("at rest at take-off and landing", speed, ver.max_bound_violation, "<=", "m/s"),
    ]


def _per_vehicle(model, resid, s_viol, c_viol, bank_viol, w2, states, a_lat, obs, ground,
                 form) -> list[dict[str, Any]]:  # fmt: skip
    """Every check's extreme for each vehicle: in a transformed plan the followers are
    derived, so each one's residual and margins are reported, not assumed."""
    kin, dyn = [0, 1, 2, 6, 7, 8], [3, 4, 5, 9, 10, 11]
    v_max = model.state_bounds[3:6, 1]
    out = []
    for i, name in enumerate(model.names):
        out.append(
            {
                "vehicle": name,
                "residual_kinematic": float(np.abs(resid[i][:, kin]).max()),
                "residual_acceleration": float(np.abs(resid[i][:, dyn]).max()),
                "bound_violation": float(
                    max(
                        s_viol[i].max(initial=0.0),
                        c_viol[i].max(initial=0.0),
                        bank_viol[i].max(initial=0.0),
                        np.maximum(-w2[i] * model.params.k_thrust, 0.0).max(initial=0.0),
                    )
                ),
                "max_speed_ratio": float(np.max(np.abs(states[i][:, 3:6]) / v_max)),
                "max_bank_ratio": float(np.max(np.abs(a_lat[i])) / model.max_lateral_accel),
                "min_rotor_thrust_N": float(np.min(w2[i]) * model.params.k_thrust),
                "min_obstacle_clearance_m": float(np.min(obs[i])),
                "min_terrain_clearance_m": float(np.min(ground[i])),
                "max_formation_error_m": float(np.abs(form[i]).max()),
            }
        )
    return out
