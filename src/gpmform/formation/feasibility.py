"""Pre-solve feasibility checks of a formation scenario, in the keys and units the user wrote.

Each check rejects only what cannot be planned (the optimiser would run and fail):
a start state outside the Table-2 limits, a thrust limit below the weight, a flight
corridor between terrain and ceiling that is closed, and solver options the solver
refuses. :func:`check_feasible` runs them all; ``gpmform scenario check`` and ``plan``
call it through :func:`gpmform.planning.precheck`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from gpmform.ocp.solvers import OptionError, SolverError, check_options

from .model import FormationModel

__all__ = ["FeasibilityError", "check_feasible", "check_start_state", "check_hover",
           "check_corridor", "check_solver_options"]  # fmt: skip


class FeasibilityError(ValueError):
    """A scenario that cannot be planned; the message names the keys and the fix."""


_AXES = ("x", "y", "z")
_ANGLES = (("roll", "roll_deg"), ("pitch", "pitch_deg"), ("yaw", "yaw_deg"))


def check_feasible(model: FormationModel, solver_base: dict | None = None) -> None:
    """Every check of this module, cheapest first; ``solver_base``: the planner's own
    solver options (see :func:`check_solver_options`).

    Raises
    ------
    FeasibilityError
    """
    check_start_state(model)
    check_hover(model)
    check_corridor(model)
    check_solver_options(model, solver_base)


def check_start_state(model: FormationModel) -> None:
    """The start velocity, attitude and rates within the Table-2 limits (the NLP fixes the
    start state, so a start outside its bounds has no solution)."""
    m, lim = model.scenario.mission, model.scenario.limits
    for i, v in enumerate(m.start_velocity_mps):
        if abs(v) > lim.velocity_mps:
            raise FeasibilityError(
                f"mission.start_velocity_mps[{i}] ({_AXES[i]}) = {v:g} m/s is outside "
                f"limits.velocity_mps = {lim.velocity_mps:g} m/s (per axis); lower the start "
                "velocity or raise the limit"
            )
    for i, ((what, key), deg) in enumerate(zip(_ANGLES, m.start_attitude_deg, strict=True)):
        bound = getattr(lim, key)
        if abs(deg) > bound:
            raise FeasibilityError(
                f"mission.start_attitude_deg[{i}] ({what}) = {deg:g} deg is outside "
                f"limits.{key} = {bound:g} deg; lower the start {what} or raise limits.{key}"
            )
    for i, rate in enumerate(m.start_rates_degps):
        if abs(math.radians(rate)) > lim.rate_radps:
            raise FeasibilityError(
                f"mission.start_rates_degps[{i}] = {rate:g} deg/s "
                f"({math.radians(rate):.4g} rad/s) is outside limits.rate_radps = "
                f"{lim.rate_radps:g} rad/s ({math.degrees(lim.rate_radps):.4g} deg/s); lower "
                "the start rate or raise the limit"
            )


def check_hover(model: FormationModel) -> None:
    """Hover within the limits: the thrust limit above the weight m g, and, in the steady
    wind (its weighted part), the thrust and tilt that hold a vehicle still against the
    wind's drag (the goal is reached in hover). Not a bound over the whole flight: gusts,
    ramps and random wind come on top."""
    p, lim = model.params, model.scenario.limits
    weight = p.hover_thrust_N
    if lim.u1_N[1] <= weight:
        raise FeasibilityError(
            f"limits.u1_N: the thrust limit {lim.u1_N[1]:g} N is not above the weight "
            f"m g = {weight:.4g} N (vehicle.mass_kg = {p.mass_kg:g} kg, vehicle.gravity = "
            f"{p.gravity:g} m/s^2): the vehicles cannot hold their height; raise "
            f"limits.u1_N[1] above {weight:.4g} N or lower vehicle.mass_kg"
        )
    w = steady_wind(model)
    speed = float(np.linalg.norm(w))
    if speed == 0.0:
        return
    u1, tilt, drag, _, _ = hover_in_wind(p, w)
    max_tilt = max(math.radians(lim.roll_deg), math.radians(lim.pitch_deg))
    if tilt > max_tilt:
        raise FeasibilityError(
            f"wind.steady: holding still in the steady wind ({speed:.3g} m/s weighted, drag "
            f"{drag:.3g} N) needs a tilt of {math.degrees(tilt):.3g} deg, beyond "
            f"limits.roll_deg / limits.pitch_deg ({math.degrees(max_tilt):.3g} deg); lower "
            "the wind or raise the attitude limits"
        )
    if u1 > lim.u1_N[1]:
        raise FeasibilityError(
            f"limits.u1_N: holding still in the steady wind ({speed:.3g} m/s weighted, drag "
            f"{drag:.3g} N) needs U1 = {u1:.4g} N, above the thrust limit {lim.u1_N[1]:g} N "
            f"(weight m g = {weight:.4g} N); raise limits.u1_N[1] or lower wind.steady"
        )


def steady_wind(model: FormationModel) -> np.ndarray:
    """The steady component of the scenario's wind times its weight, world axes [m/s]."""
    wind = model.wind
    names = getattr(wind, "names", ())
    if "steady" not in names:
        return np.zeros(3)
    k = names.index("steady")
    v = np.asarray(wind.component("steady").velocity_world(0.0, np.zeros(3)), dtype=float)
    return wind.weights[k] * v.ravel()


class Hover(NamedTuple):
    """A vehicle holding still in a constant wind."""

    u1_N: float
    tilt_rad: float
    drag_N: float
    roll_rad: float
    pitch_rad: float


def hover_in_wind(params: Any, wind: np.ndarray) -> Hover:
    """U1, tilt, drag and attitude (yaw 0) of a vehicle holding still in the constant ``wind``:
    its thrust axis along m g e_z minus the drag, U1 that axis's force less the rotor's
    wind lift (a fixed point, solved by iteration)."""
    from gpmform.vehicle.dynamics import aero_forces

    x = np.zeros(12)
    u = np.array([params.hover_thrust_N, 0.0, 0.0, 0.0])
    drag = np.asarray(aero_forces(x, u, wind, params)["drag_world"], dtype=float).ravel()
    f = np.array([0.0, 0.0, params.hover_thrust_N]) - drag
    # R = Rz(0) Ry(theta) Rx(phi): body z = (cos phi sin theta, -sin phi, cos phi cos theta)
    theta = math.atan2(f[0], f[2])
    phi = math.atan2(-f[1], math.hypot(f[0], f[2]))
    x[6], x[7] = phi, theta
    need = float(np.linalg.norm(f))
    u1 = need
    for _ in range(50):
        u[0] = u1
        lift = float(np.asarray(aero_forces(x, u, wind, params)["wind_lift"]))
        u1 = need - lift
    tilt = math.acos(min(1.0, f[2] / need))
    return Hover(u1, tilt, float(np.linalg.norm(drag)), phi, theta)


def check_corridor(model: FormationModel) -> None:
    """Room for the formation between terrain + clearance and the ceiling at the start and
    at the goal, with the margin the NLP adds on both sides (``solver.constraint_margin_m``).

    The formation moves vertically as one (the leader's height z_L minus each offset), so
    z_L must clear the highest floor and stay under the lowest ceiling of all vehicles.
    """
    scn = model.scenario
    lim, margin = scn.limits, scn.solver.constraint_margin_m
    off = model.offsets
    for what, p in (("start", scn.mission.start_m), ("goal", scn.mission.goal_m)):
        q = np.asarray(p) - off
        ground = np.asarray(scn.terrain.height(q[:, 0], q[:, 1]), dtype=float)
        floor = ground + lim.ground_clearance_m + margin + off[:, 2]  # in z_L
        top = lim.ceiling_m - margin + off[:, 2]
        i = int(np.argmax(floor))
        if floor[i] > top.min():
            raise FeasibilityError(
                f"limits.ceiling_m = {lim.ceiling_m:g} m: at the {what} there is no room for "
                f"{model.names[i]} between the terrain ({ground[i]:.2f} m) + "
                f"limits.ground_clearance_m + solver.constraint_margin_m (together "
                f"{ground[i] + lim.ground_clearance_m + margin:.2f} m) and the ceiling - "
                f"margin ({lim.ceiling_m - margin:.2f} m); raise limits.ceiling_m or lower "
                "the clearance or the margin"
            )


def check_solver_options(model: FormationModel, base: dict | None = None) -> None:
    """``solver.options`` accepted by the chosen solver (names, types and ranges), each
    over the options the planner sets itself; ``base``: the planner's options merged with
    the scenario's (so a nested table such as ``qpsol_options`` is checked as merged,
    with the planner's QP solver)."""
    scn = model.scenario
    user = scn.solver.options
    merged = base or {}
    own = {k: v for k, v in merged.items() if k not in user}
    given = {k: merged.get(k, v) for k, v in user.items()}  # nested tables as merged
    try:
        check_options(scn.solver.name, given, own)
    except OptionError as exc:
        raise FeasibilityError(
            f"solver.options.{exc.key}: {exc.reason} (solver.name = {scn.solver.name!r}); fix "
            "or remove it"
        ) from None
    except SolverError as exc:
        raise FeasibilityError(f"solver.options: {exc}") from None


#: the scenario keys behind each constraint family of the formation problems
_FAMILIES = {
    "obstacle_clearance": "keep-out clearance (terrain.peaks, limits.safety_distance_m)",
    "terrain_clearance": "terrain clearance (limits.ground_clearance_m, terrain)",
    "rotor_thrust": "rotor thrust >= 0 (limits.u1_N, limits.u2_Nm..u4_Nm, vehicle)",
    "bank_limit": "follower bank limit (formation.max_bank_deg)",
    "formation_error": "formation keeping (formation.tolerance_m)",
    "separation_sq": "vehicle separation (formation.min_separation_m)",
    "start_state": "start state (mission.start_*)",
}


def explain_violation(violations: list[dict]) -> str:
    """One line naming the most violated constraint family of a failed solve's last
    iterate, where in time, and the scenario keys behind it ("" if nothing is violated).

    ``violations``: :meth:`gpmform.ocp.Solution.violations` (largest first).
    """
    worst = next((v for v in violations if v["scaled"] > 0), None)
    if worst is None:
        return ""
    if worst["kind"] == "dynamics":
        what = (
            f"the dynamics of state {worst['name']!r} (the vehicles cannot follow the path "
            "within limits.u1_N, u2_Nm..u4_Nm, the attitude and rate limits)"
        )
    elif worst["kind"] == "path":
        what = _FAMILIES.get(worst["name"], f"constraint {worst['name']!r}")
    else:
        what = f"{worst['kind']} {worst['name']!r}"
    when = f" at t = {worst['time']:.2f} s" if worst.get("time") is not None else ""
    return f"most violated at the last iterate: {what}{when}, by {worst['violation']:.3g}"
