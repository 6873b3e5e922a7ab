"""The seed's method: optimise the leader only; every follower constraint becomes a leader one.

Follower i is ``p_i = p_L - offset_i`` with the leader's velocity, attitude and rates, so

* obstacle clearance of follower i from keep-out n:
  ``(x_L - x_Li - x_n)^2 + (y_L - y_Li - y_n)^2 >= (R_n + R_s)^2``, all pairs gathered in
  one conservative smooth minimum per node (``FormationModel.obstacle_softmin``);
* terrain clearance at every follower position: ``z_L - z_Li - terrain(x_L - x_Li, y_L - y_Li)
  >= clearance``;
* ceiling ``z_L - z_Li <= h_max`` for all i: a bound ``z_L <= h_max + min_i z_Li``;
* the turning (bank) limit: a rigidly translating formation gives every follower the
  leader's velocity and acceleration, so ``|a_lat,L| <= g tan(min_i phi_i,max)``.

The cost is the seed's energy index summed over all vehicles, each follower's controls
taken in its own local wind (``FormationModel.follower_u_fun``); in a wind that is the same
at every follower position they equal the leader's and J = N ∫|U_L|^2 dt.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from gpmform import ocp
from gpmform.vehicle import (
    CONTROL_NAMES,
    CONTROL_UNITS,
    STATE_NAMES,
    STATE_UNITS,
    rotor_speeds_squared,
)
from gpmform.wind import ForecastWind

from .cost import final_time, vehicle_cost, yaw_accel_weight
from .geometry import extreme_slots
from .model import (
    ZONE_SCALE_M,
    FormationModel,
    PhaseSpan,
    follower_controls,
    follower_motion,
    rhs_in_wind,
)

__all__ = [
    "build_transformed",
    "SCREENABLE",
    "SCREEN_MARGIN",
    "clearance_margin",
    "compact_keys",
    "held_followers",
    "release",
    "screen_key",
    "nlp_control_bounds",
    "nlp_state_bounds",
    "screened_margins",
    "state_scales",
    "control_scales",
    "boundary_conditions",
    "add_scale_states",
    "ceiling_offset",
    "terrain_row_bounds",
    "add_zone_rows",
]


def state_scales(model: FormationModel) -> np.ndarray:
    m = model.scenario.mission
    span = max(np.max(np.abs(m.start_m[:2])), np.max(np.abs(m.goal_m[:2])), 1.0)
    # the larger bound's magnitude: a yaw band about a heading may lie wholly below zero
    bounds = np.max(np.abs(model.state_bounds[3:]), axis=1)
    return np.array([span, span, model.scenario.limits.ceiling_m, *bounds])


def control_scales(model: FormationModel) -> np.ndarray:
    return np.max(np.abs(model.control_bounds), axis=1)


def boundary_conditions(model: FormationModel, phase: str = "leader") -> tuple[list, list]:
    """Initial and final conditions of the leader's 12 states (values, pairs or None) in
    ``phase`` (``model.phases``): the formation flight ``"leader"`` from ``start_m`` to
    ``goal_m`` (each end free but its position where a take-off or landing phase meets
    it), a ``"takeoff"`` from rest on the ground, a ``"landing"`` to rest on it."""
    m = model.scenario.mission
    span = {p.name: p for p in model.phases}
    free = [None] * 9
    if phase in ("takeoff", "landing"):
        g = span[phase]
        assert g.ground is not None  # a ground phase stands on the ground (mission_phases)
        ground = list(g.ground)
    if phase == "takeoff":
        return [*ground, 0.0, 0.0, 0.0, 0.0, 0.0, g.yaw, 0.0, 0.0, 0.0], [*m.start_m, *free]
    if phase == "landing":
        # the world frame's slots do not turn: its leader may land at any yaw
        yaw = g.yaw if model.rotating else None
        return [*m.goal_m, *free], [*ground, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0]
    init = [
        *m.start_m,
        *m.start_velocity_mps,
        *np.radians(m.start_attitude_deg[:2]),
        model.start_yaw,
        *np.radians(m.start_rates_degps),
    ]
    if "takeoff" in span:
        init = [*m.start_m, *free]
    final: list = [*m.goal_m] + [None] * 9
    if m.goal_hover and "landing" not in span:
        final[3:6] = [0.0, 0.0, 0.0]
        final[6:8] = [0.0, 0.0]
        final[9:12] = [0.0, 0.0, 0.0]
    return init, final


#: follower row families (``heading`` frame) the planner holds out of the NLP and checks on
#: the solution instead: a family that is inactive there changes neither the optimum nor
#: its multipliers. Thrust and attitude stay far from their bounds on every scenario
#: measured (follower thrust 21-58 % and pitch 37-45 % of the bound's span on the seed,
#: sharp_turn and gap) and cost 5-37 % of the heading seed's solve, back to back
#: (benchmarks/formation_frame.py); the followers' roll and pitch rates differ from the
#: leader's (bounded) ones by the formation's turn and scale rates only.
SCREENABLE = ("follower_thrust", "follower_attitude", "follower_rates")

#: follower row families that ``solver.screen_rows = "on"`` keeps in the first NLP only at
#: the slots that are vertices of the formation's hull, holding the other followers' rows
#: out until the solution comes near them: terrain clearance, bank limit and rotor thrust,
#: the rows that grow with the vehicle count (the verification still checks every vehicle;
#: docs/model.md). Not the default: on the seed's family every inner follower's terrain and
#: rotor rows come back, and the second solve costs more than the rows save
#: (benchmarks/README.md, scaling)
SCREENABLE_AT_SCALE = ("follower_terrain", "follower_bank", "follower_rotor")
#: every family a plan may hold out, by follower
SCREENABLE_ALL = SCREENABLE + SCREENABLE_AT_SCALE

#: a held-out family goes back into the NLP (and the NLP is solved again from its
#: solution) when, on the verification grid, it comes within this fraction of its
#: bound's span
SCREEN_MARGIN = 0.05


def _backed_off(bounds: np.ndarray, model: FormationModel, kind: str, names) -> np.ndarray:
    """``bounds`` (n, 2) shrunk by ``solver.bound_margin`` and each ``solver.backoff`` of
    ``kind`` ("state", "control"): the NLP's bounds (never the verification's)."""
    sv = model.scenario.solver
    out = _shrink(bounds, sv.bound_margin)
    for j, name in enumerate(names):
        value, relative = sv.backoff.get(f"{kind}.{name}", (0.0, False))
        if value and np.all(np.isfinite(out[j])):
            d = value * 0.5 * float(np.ptp(bounds[j])) if relative else value
            mid = 0.5 * (out[j, 0] + out[j, 1])
            out[j] = (min(out[j, 0] + d, mid), max(out[j, 1] - d, mid))
    return out


def nlp_state_bounds(model: FormationModel, *, boundaries: bool = False) -> np.ndarray:
    """The state bounds of every vehicle's NLP rows and variables (12, 2); with
    ``boundaries``, widened to the start and goal values the scenario fixes (the rows of
    derived followers, whose boundary values are the leader's: a margin or back-off never
    excludes them)."""
    sb = _backed_off(model.state_bounds, model, "state", STATE_NAMES)
    if boundaries:
        for ph in model.phases:
            init, final = boundary_conditions(model, ph.name)
            for j in range(3, 12):
                for v in (init[j], final[j]):
                    lo, hi = model.state_bounds[j]
                    if v is not None and lo <= v <= hi:
                        sb[j] = (min(sb[j, 0], v), max(sb[j, 1], v))
    return sb


def nlp_control_bounds(model: FormationModel) -> np.ndarray:
    """The control bounds of every vehicle's NLP rows and variables (4, 2)."""
    return _backed_off(model.control_bounds, model, "control", CONTROL_NAMES)


def clearance_margin(model: FormationModel, family: str) -> float:
    """``solver.constraint_margin_m`` plus the back-off of ``family`` ("obstacles",
    "terrain", "ceiling") [m]: what the NLP's clearance rows add to the limit."""
    sv = model.scenario.solver
    return sv.constraint_margin_m + sv.backoff.get(family, (0.0, False))[0]


def add_zone_rows(ph: ocp.Phase, model: FormationModel, points: Any) -> None:
    """The no-fly zone rows of every vehicle (``points(x)``: their horizontal positions)."""
    if model.zones:
        margin = clearance_margin(model, "obstacles")
        ph.add_path_constraint(
            "zone_clearance",
            lambda t, x, u, p: model.zone_clearance(points(x), margin),
            lower=0.0,
            upper=np.inf,
            scale=ZONE_SCALE_M,
        )


def terrain_row_bounds(model: FormationModel, *, on_ground: bool = False) -> tuple[float, float]:
    """(lower, upper) of every terrain clearance row, z - height(x, y) over the smooth
    surface: the ground clearance, and ``limits.max_agl_m`` (else no upper bound), each
    tightened by the margin and by how far the data can lie above (``terrain.above_m``) or
    below (``terrain.below_m``) the smooth surface, so the rows hold against the data.
    ``on_ground``: a take-off or landing phase, whose lower bound is the ground itself
    (0 above the data; no margin, since it starts or ends there)."""
    lim, ter = model.scenario.limits, model.terrain
    margin = clearance_margin(model, "terrain")
    upper = np.inf
    if lim.max_agl_m is not None:
        upper = lim.max_agl_m - margin - ter.below_m
    if on_ground:
        return ter.above_m, upper
    return lim.ground_clearance_m + margin + ter.above_m, upper


def _follower_thrust_bound(model: FormationModel) -> tuple[float, float]:
    """(U1_max of the follower rows, the span of Table 2's U1 bounds)."""
    span = float(np.ptp(model.control_bounds[0]))
    return float(nlp_control_bounds(model)[0, 1]), span


def _follower_attitude_bounds(model: FormationModel) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(state indices, lower, upper) of the follower attitude rows: pitch, and roll too
    when Table 2's roll bound is below 90 deg (the derived roll is within +-90 deg)."""
    sb = nlp_state_bounds(model, boundaries=True)
    att = [7] if model.scenario.limits.roll_deg >= 90.0 else [6, 7]
    return att, sb[att, 0], sb[att, 1]


def screened_margins(
    model: FormationModel,
    states: np.ndarray,
    controls: np.ndarray,
    *,
    per_follower: bool = False,
    rates: np.ndarray | None = None,
    t: np.ndarray | None = None,
) -> dict[str, float]:
    """The least margin of each :data:`SCREENABLE` family on the followers' sampled
    trajectories (``states`` (V, M, 12), ``controls`` (V, M, 4), vehicle 0 the leader), as
    a fraction of its bound's span (negative: violated); with the states' ``rates`` (and
    the samples' times ``t``, for a take-off's or landing's ground) also of each
    :data:`SCREENABLE_AT_SCALE` family. Empty without followers. With
    ``per_follower``, keyed ``"family:name"`` for every follower (``screen_key``)."""
    if states.shape[0] < 2:
        return {}
    u1_max, span = _follower_thrust_bound(model)
    att, lo, hi = _follower_attitude_bounds(model)
    rlo, rhi = _follower_rate_bounds(model)

    def least(vals, lo, hi):  # per follower
        return np.min(np.minimum(vals - lo, hi - vals) / (hi - lo), axis=(1, 2))

    per = {
        "follower_thrust": np.min(u1_max - controls[1:, :, 0], axis=1) / span,
        "follower_attitude": least(states[1:, :, att], lo, hi),
        "follower_rates": least(states[1:, :, 9:11], rlo, rhi),
    }
    if rates is not None:
        per.update(_grown_margins(model, states[1:], controls[1:], rates[1:], t))
    if not per_follower:
        return {f: float(np.min(v)) for f, v in per.items()}
    return {
        screen_key(f, name): float(v[i])
        for f, v in per.items()
        for i, name in enumerate(model.names[1:])
    }


def _grown_margins(
    model: FormationModel,
    states: np.ndarray,
    controls: np.ndarray,
    rates: np.ndarray,
    t: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per follower (``states`` etc. of the followers only), the least margin of the rows
    of :data:`SCREENABLE_AT_SCALE` as the NLP states them, as a fraction of a span: the
    terrain row over the smooth surface (of the ceiling's height, the row's scale), the
    bank row (of 2 g tan(phi_max)), the rotor-thrust floor (of a rotor's hover share)."""
    flight_lo, hi = terrain_row_bounds(model)
    lo: Any = flight_lo
    if t is not None and model.has_ground_phases:  # a take-off's or landing's row: the ground
        ground_lo = terrain_row_bounds(model, on_ground=True)[0]
        lo = np.where(model.ground_floor(t) > 0.0, flight_lo, ground_lo)
    scale = max(model.scenario.limits.ceiling_m, 1.0)
    agl = model.terrain_clearance(states[..., 0], states[..., 1], states[..., 2])
    a_max = model.max_lateral_accel
    a_lat = np.abs(model.lateral_accel(np.moveaxis(states[..., 3:6], -1, 0),
                                       np.moveaxis(rates[..., 3:6], -1, 0)))  # fmt: skip
    p = model.params
    share = p.hover_thrust_N / 4
    floor = rotor_floor(model)
    w2 = np.stack([np.asarray(rotor_speeds_squared(c.T, p)).T for c in controls])  # (F, M, 4)
    return {
        "follower_terrain": np.min(np.minimum(agl - lo, hi - agl), axis=1) / scale,
        "follower_bank": np.min(a_max - a_lat, axis=1) / (2.0 * a_max),
        "follower_rotor": np.min(p.k_thrust * w2 - floor, axis=(1, 2)) / share,
    }


def screen_key(family: str, follower: str) -> str:
    """The key that holds one follower's rows of a :data:`SCREENABLE` family out of the
    NLP (``screened`` may hold a family, all its followers, or such keys)."""
    return f"{family}:{follower}"


def held_followers(model: FormationModel, screened: tuple[str, ...], family: str) -> list[int]:
    """Indices (into the followers, 0 = the first) whose ``family`` rows are in the NLP."""
    if family in screened:
        return []
    names = model.names[1:]
    return [i for i, n in enumerate(names) if screen_key(family, n) not in screened]


def compact_keys(model: FormationModel, keys: Any) -> list[str]:
    """``keys`` of :func:`screen_key` with a family whose every follower is listed named
    once by the family (the summary's ``screened_rows``)."""
    keys = list(dict.fromkeys(keys))
    out: list[str] = []
    for k in keys:
        fam = k.split(":")[0]
        every = [screen_key(fam, n) for n in model.names[1:]]
        if k in SCREENABLE_ALL or not all(e in keys for e in every):
            out.append(k)
        elif fam not in out:
            out.append(fam)
    return out


def release(model: FormationModel, held: tuple[str, ...], near: list[str]) -> tuple[str, ...]:
    """``held`` without the ``near`` per-follower keys (a held family becomes its other
    followers' keys)."""
    out: list[str] = []
    for h in held:
        if h in SCREENABLE_ALL:
            keys = [screen_key(h, n) for n in model.names[1:]]
            if any(k in near for k in keys):
                out += [k for k in keys if k not in near]
            else:
                out.append(h)
        elif h not in near:
            out.append(h)
    return tuple(out)


def _follower_rate_bounds(model: FormationModel) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the follower roll- and pitch-rate rows (the yaw rate is the
    leader's)."""
    sb = nlp_state_bounds(model, boundaries=True)
    return sb[9:11, 0], sb[9:11, 1]


def _shrink(bounds: np.ndarray, frac: float) -> np.ndarray:
    """Move finite (lower, upper) pairs toward their middle by ``frac`` of the half-width."""
    out = bounds.astype(float).copy()
    finite = np.all(np.isfinite(out), axis=1)
    mid = 0.5 * (out[finite, 0] + out[finite, 1])
    half = 0.5 * (out[finite, 1] - out[finite, 0]) * (1.0 - frac)
    out[finite, 0], out[finite, 1] = mid - half, mid + half
    return out


def add_vehicle_states(
    ph: ocp.Phase,
    model: FormationModel,
    prefix: str,
    offset: np.ndarray,
    z_upper: float,
    *,
    free_start: bool = False,
    free_goal: bool = False,
    controls: bool = True,
    phase: str = "leader",
) -> None:
    """The 12 states and 4 controls of one vehicle (shifted by -offset) on a phase
    (``controls=False``: the states only; :func:`add_chained_controls` adds the rest).

    The NLP bounds are the scenario's shrunk by ``solver.bound_margin`` (a fraction, 1 %
    by default): the bounds hold at the nodes, and the margin keeps the polynomials
    between nodes inside the true bounds that the verification checks. The ceiling is
    lowered by ``solver.constraint_margin_m``. ``phase``: whose boundary conditions
    (:func:`boundary_conditions`).
    """
    init, final = boundary_conditions(model, phase)
    sx, su = state_scales(model), control_scales(model)
    sb = nlp_state_bounds(model)
    cb = nlp_control_bounds(model)
    z_upper = z_upper - clearance_margin(model, "ceiling")
    for j, name in enumerate(STATE_NAMES):
        ini, fin = init[j], final[j]
        if j < 3:
            ini = ini - offset[j]
            fin = None if (fin is None or free_goal) else fin - offset[j]
        lo, hi = sb[j]
        if j == 2:
            hi = z_upper
        for v in (ini, fin):  # never shrink past a given boundary value
            if v is not None and model.state_bounds[j, 0] <= v <= model.state_bounds[j, 1]:
                lo, hi = min(lo, v), max(hi, v)
        ph.add_state(
            f"{prefix}{name}",
            lower=lo,
            upper=hi,
            initial=None if free_start else ini,
            final=fin,
            unit=STATE_UNITS[j],
            scale=float(sx[j]),
        )
    if not controls:
        return
    for j, name in enumerate(CONTROL_NAMES):
        ph.add_control(
            f"{prefix}{name}",
            lower=float(cb[j, 0]),
            upper=float(cb[j, 1]),
            unit=CONTROL_UNITS[j],
            scale=float(su[j]),
        )


#: the time in which a chained control (the leader's U1, U4 in the heading frame) may
#: sweep its whole range: its rate is bounded by range / CHAIN_TIME_S, its second
#: derivative by range / CHAIN_TIME_S^2 (a motor's response, about 50 ms; the followers'
#: rate and rotor rows are what binds in practice)
CHAIN_TIME_S = 0.05
#: weight of the chained controls' second derivatives in the NLP cost [s^4] (U4'' in
#: U1's units): smooth thrust and yaw moment, so the followers' moments stay near the
#: leader's
CHAIN_WEIGHT = 1e-3


def add_chained_controls(
    ph: ocp.Phase, model: FormationModel, *, free_start: bool = False, phase: str = "leader"
) -> None:
    """The ``heading`` frame's leader controls (``formation.leader.LeaderLayout``): U1
    and U4 as states with their rates (bounded by range / :data:`CHAIN_TIME_S`); U2, U3
    and the second derivatives of U1, U4 as controls. U1 and U4 are free at both ends;
    their rates are 0 where the leader's attitude rates are fixed at 0 (a start at rest,
    ``mission.goal_hover``), so that the followers' rates are 0 there too (``free_start``:
    a re-plan's start is its current state; ``phase``: whose ends, as
    :func:`boundary_conditions` has them)."""
    cb = nlp_control_bounds(model)
    span = np.ptp(model.control_bounds, axis=1)
    init, final = boundary_conditions(model, phase)
    rest_start = not free_start and all(v == 0.0 for v in init[9:12])
    rest_end = all(v == 0.0 for v in final[9:12])
    for j in (0, 3):
        ph.add_state(CONTROL_NAMES[j], lower=float(cb[j, 0]), upper=float(cb[j, 1]),
                     unit=CONTROL_UNITS[j], scale=float(np.max(np.abs(cb[j]))))  # fmt: skip
    for j in (0, 3):
        hi = float(span[j] / CHAIN_TIME_S)
        ph.add_state(f"d{CONTROL_NAMES[j]}", lower=-hi, upper=hi,
                     initial=0.0 if rest_start else None,
                     final=0.0 if rest_end else None,
                     unit=f"{CONTROL_UNITS[j]}/s", scale=float(span[j]))  # fmt: skip
    for j in (1, 2):
        ph.add_control(CONTROL_NAMES[j], lower=float(cb[j, 0]), upper=float(cb[j, 1]),
                       unit=CONTROL_UNITS[j], scale=float(np.max(np.abs(cb[j]))))  # fmt: skip
    for j in (0, 3):
        hi = float(span[j] / CHAIN_TIME_S**2)
        ph.add_control(f"dd{CONTROL_NAMES[j]}", lower=-hi, upper=hi,
                       unit=f"{CONTROL_UNITS[j]}/s^2", scale=float(span[j]))  # fmt: skip


def add_scale_states(ph: ocp.Phase, model: FormationModel, *, snap: bool = False) -> None:
    """The formation scale of a reconfiguring formation: states s, s', s'' and the
    control s''' (the joint formulation), or with ``snap`` s''' a state too and s''''
    the control (the transformed one: its followers' angular accelerations contain
    s''''; ``formation.model.follower_motion``).

    s in [scale_min, 1] multiplies every slot; s', s'', s''' and s'''' are bounded by
    ``formation.max_scale_rate_per_s``, ``max_scale_accel_per_s2``,
    ``max_scale_jerk_per_s3`` and ``max_scale_snap_per_s4``. The formation starts and
    arrives at full size, at rest in s.
    """
    fm = model.scenario.formation
    ph.add_state("s", lower=fm.scale_min, upper=1.0, initial=1.0, final=1.0, scale=1.0)
    rate, acc = fm.max_scale_rate_per_s, fm.max_scale_accel_per_s2
    jerk, snap_max = fm.max_scale_jerk_per_s3, fm.max_scale_snap_per_s4
    ph.add_state("ds", lower=-rate, upper=rate, initial=0.0, final=0.0, unit="1/s", scale=rate)
    ph.add_state("dds", lower=-acc, upper=acc, initial=0.0, final=0.0, unit="1/s^2", scale=acc)
    if not snap:
        ph.add_control("ddds", lower=-jerk, upper=jerk, unit="1/s^3", scale=jerk)
        return
    ph.add_state("ddds", lower=-jerk, upper=jerk, initial=0.0, final=0.0, unit="1/s^3",
                 scale=jerk)  # fmt: skip
    ph.add_control("dddds", lower=-snap_max, upper=snap_max, unit="1/s^4", scale=snap_max)


def ceiling_offset(model: FormationModel) -> float:
    """min_i (p_L - p_i)_z over the scales the formation can take: the ceiling bound of
    z_L is ``h_max + ceiling_offset`` (a slot above the leader at full size binds)."""
    off_z = model.offsets[:, 2]
    s_min = model.scenario.formation.scale_min if model.scaling else 1.0
    return float(np.min(np.minimum(off_z, s_min * off_z)))


def rotor_floor(model: FormationModel) -> float:
    """The least rotor thrust the NLP asks [N]: min(15 x ``solver.bound_margin``, 15 %)
    of a rotor's hover share (:func:`add_rotor_constraint`)."""
    share = model.params.hover_thrust_N / 4
    return min(15.0 * model.scenario.solver.bound_margin, 0.15) * share


def add_rotor_constraint(
    ph: ocp.Phase,
    model: FormationModel,
    blocks: list[slice],
    *,
    name: str = "rotor_thrust",
    controls: Callable[..., list[Any]] | None = None,
) -> None:
    """Each rotor's thrust k_T w_i^2 >= 0 (the mixer's inverse): U1..U4 must be reachable.
    The rows are named ``name``; ``controls(t, x, u, p)`` gives each bounded vehicle's
    U1..U4 (default: the ``blocks`` of the phase's controls; derived followers pass theirs).

    Table 2 allows |U2|, |U3| <= 0.67 N m, but with the 0.075 m arm a moment needs a thrust
    difference U/d across the rotors: near hover (4.9 N in all) at most about 0.18 N m is
    reachable. Without this constraint a plan can ask for negative rotor speeds squared.

    Like the bounds, the NLP asks a little more than the physics: each rotor's thrust is at
    least min(15 x ``solver.bound_margin``, 15 %) of its hover share (0.18 N on the seed), so
    the polynomials between nodes stay at or above zero at the NLP's exact optimum, not only
    at a barrier solver's stopping point (with 5 % the seed's exact optimum on its first
    mesh pulls 0.024 N at t = 0.85 s, where the start's roll relaxes; with 15 % its least
    rotor thrust is 0.10 N; docs/model.md).
    """
    p = model.params
    floor = rotor_floor(model)

    def vehicle_controls(t, x, u, prm):  # U1..U4 of each vehicle whose rotors are bounded
        return [u.vec[b] for b in blocks]

    each = controls or vehicle_controls

    def rotor_thrust(t, x, u, prm):
        out: list[Any] = []
        for ui in each(t, x, u, prm):
            w2 = rotor_speeds_squared(ui, p)
            out.extend(p.k_thrust * w2[i] for i in range(4))
        return out

    ph.add_path_constraint(
        name,
        rotor_thrust,
        lower=floor,
        upper=np.inf,
        scale=max(model.params.hover_thrust_N / 4, 1e-3),
    )


def build_transformed(
    model: FormationModel,
    mesh: ocp.Mesh | dict[str, ocp.Mesh],
    *,
    replan: bool = False,
    screened: tuple[str, ...] = (),
) -> ocp.Problem:
    """The transformed (leader-only) problem of a formation: one phase per mission phase
    (``model.phases``: the formation flight ``"leader"``, with a take-off before and a
    landing after it when the mission has them), linked state by state at the junctions;
    ``mesh``: the formation flight's mesh, or one per phase name.

    ``screened``: follower row families of :data:`SCREENABLE` left out of the NLP (the
    ``heading`` frame; the caller checks them on the solution, :func:`screened_margins`).

    With ``replan``, the same problem as a family of re-plans that one built NLP solves
    (:class:`gpmform.replan.Replanner`): the phase clock tau runs over [0, T] and the
    mission clock is ``t = t_shift + time_scale * tau`` (so the rest of the mission,
    [t_shift, T], takes ``time_scale = (T - t_shift) / T``); the wind is
    ``ForecastWind(wind, t_shift, wind_bias)`` and the start state is the constant
    ``x_start`` (an event row, not a bound). All four are problem constants; their
    defaults (0, 1, 0, the scenario's start) give the plain problem.
    """
    scn = model.scenario
    if replan and model.scaling:
        raise ValueError(
            "formation.scale_min < 1: re-planning a reconfiguring formation is not supported; "
            "set formation.scale_min = 1 to re-plan"
        )
    prob = ocp.Problem(f"{scn.name}-transformed")
    if replan and model.has_ground_phases:
        raise ValueError(
            "mission.takeoff / mission.landing: re-planning a mission with take-off or "
            "landing phases is not supported; re-plan its formation flight without them"
        )
    meshes = mesh if isinstance(mesh, dict) else {"leader": mesh}
    phases: list[ocp.Phase] = []
    for span in model.phases:
        ph = _leader_phase(prob, model, span, meshes[span.name], replan=replan, screened=screened)
        if phases:
            prob.link(phases[-1], ph, states=_linked_states(phases[-1], ph), time=False)
        phases.append(ph)
    return prob


def _linked_states(a: ocp.Phase, b: ocp.Phase) -> list[str]:
    """The states a phase junction links: all but those both phases fix there (a row
    for those would repeat their bounds and leave the constraints degenerate)."""

    def fixed(pair) -> bool:
        return pair is not None and pair[0] == pair[1]

    return [
        va.name
        for va, vb in zip(a.states, b.states, strict=True)
        if not (fixed(va.final) and fixed(vb.initial))
    ]


def _leader_phase(
    prob: ocp.Problem,
    model: FormationModel,
    span: PhaseSpan,
    mesh: ocp.Mesh,
    *,
    replan: bool,
    screened: tuple[str, ...],
) -> ocp.Phase:
    """One phase of the transformed problem (``span``: the formation flight, a take-off or
    a landing; the same states, controls and rows, each with its own ends and ground)."""
    scn = model.scenario
    lim = scn.limits
    off = model.offsets
    # the formation flight alone may have a free final time; a re-plan's and every phase
    # of a mission with ground phases have their span's
    free = not replan and not model.has_ground_phases
    ph = prob.add_phase(span.name, t0=span.t0, tf=final_time(scn) if free else span.tf)

    # ceiling at every follower: z_L - z_Li <= h_max
    add_vehicle_states(
        ph, model, "", np.zeros(3), lim.ceiling_m + ceiling_offset(model), free_start=replan,
        controls=not model.rotating, phase=span.name,
    )  # fmt: skip
    if model.rotating:  # the phase vectors of formation.leader.LeaderLayout
        add_chained_controls(ph, model, free_start=replan, phase=span.name)
    if model.scaling:
        add_scale_states(ph, model, snap=True)
    if replan:
        init, _ = boundary_conditions(model)
        prob.add_constant("t_shift", 0.0)
        prob.add_constant("time_scale", 1.0)
        prob.add_constant("wind_bias", np.zeros(3))
        prob.add_constant("x_start", np.asarray(init, dtype=float))

        def rhs_in(p):  # the model in the replan's wind, on the replan's clock
            wind = ForecastWind(model.wind, p["t_shift"], p["wind_bias"])
            return lambda tt, xx, uu: rhs_in_wind(wind, model.params, tt, xx, uu)

        def clock(t, p):
            return p["time_scale"] * t

        def speed(p):
            return p["time_scale"]

        ph.add_event_constraint(
            "start_state",
            lambda s, e, p: s.x.vec[0:12] - p["x_start"],
            lower=0.0,
            upper=0.0,
            scale=state_scales(model),
        )
    else:

        def rhs_in(p):
            return model.rhs

        def clock(t, p):
            return t

        def speed(p):
            return 1.0

    layout = model.layout
    ph.set_dynamics(
        lambda t, x, u, p: speed(p) * layout.phase_rhs(rhs_in(p), clock(t, p), x.vec, u.vec)
    )

    if model.rotating:
        add_rotating_follower_constraints(
            ph, model, rhs_in, clock, speed, replan=replan, screened=screened,
            on_ground=span.on_ground,
        )  # fmt: skip
        ph.enforce_at_segment_ends(path=("rotor_thrust",))
        ph.set_mesh(mesh)
        return ph

    def obstacles(t, x, u, p):
        return model.obstacle_softmin(
            [(x.vec[0] - o[0], x.vec[1] - o[1]) for o in off], clearance_margin(model, "obstacles")
        )

    if model.keepouts:
        ph.add_path_constraint("obstacle_clearance", obstacles, lower=1.0, upper=np.inf, scale=1.0)
    add_zone_rows(ph, model, lambda x: [(x.vec[0] - o[0], x.vec[1] - o[1]) for o in off])

    def terrain(t, x, u, p):
        return [
            model.terrain_clearance(x.vec[0] - o[0], x.vec[1] - o[1], x.vec[2] - o[2]) for o in off
        ]

    ground_lo, ground_hi = terrain_row_bounds(model, on_ground=span.on_ground)
    ph.add_path_constraint(
        "terrain_clearance",
        terrain,
        lower=ground_lo,
        upper=ground_hi,
        scale=max(lim.ceiling_m, 1.0),
    )
    a_max = model.max_lateral_accel

    def bank(t, x, u, p):
        xdot = rhs_in(p)(clock(t, p), x.vec, u.vec)
        return model.lateral_accel(x.vec[3:6], xdot[3:6])

    ph.add_path_constraint("bank_limit", bank, lower=-a_max, upper=a_max)

    add_rotor_constraint(ph, model, [slice(0, 4)])
    n_veh = len(off)
    rho = scn.solver.rate_regularization

    def energy(t, x, u, p):
        reg = rho * n_veh * ca.sumsqr(x.vec[9:12]) if rho > 0 else 0.0
        wind, tt = _wind_in(model, p, replan), clock(t, p)
        if model.uniform_wind:
            return speed(p) * (n_veh * vehicle_cost(model, wind, tt, x.vec, u.vec) + reg)
        total = vehicle_cost(model, wind, tt, x.vec, u.vec)
        for o in off[1:]:
            ui = follower_controls(rhs_in(p), tt, x.vec, u.vec, ca.DM(o))
            total += vehicle_cost(model, wind, tt, ca.vertcat(x.vec[0:3] - o, x.vec[3:12]), ui)
        return speed(p) * (total + reg)

    ph.set_lagrange(energy)
    ph.enforce_at_segment_ends(path=("rotor_thrust",))  # bounds + the linear rotor rows
    ph.set_mesh(mesh)
    return ph


def _vertical_extremes(model: FormationModel) -> list[int]:
    """Followers (0-based) whose v_z needs a row: v_iz = v_Lz + s' r_iz is affine in r_iz,
    so with a scale and some r_z != 0 the followers with the smallest and largest r_z bound
    it; a rigid formation's followers have the leader's v_z (bounded already)."""
    r_z = model.slots[1:, 2]
    if not model.scaling or not np.any(r_z != 0.0):
        return []
    return sorted({int(np.argmin(r_z)), int(np.argmax(r_z))})


def _wind_in(model: FormationModel, p, replan: bool):
    return ForecastWind(model.wind, p["t_shift"], p["wind_bias"]) if replan else model.wind


def add_rotating_follower_constraints(
    ph: ocp.Phase,
    model: FormationModel,
    rhs_in,
    clock,
    speed,
    *,
    replan: bool = False,
    screened: tuple[str, ...] = (),
    on_ground: bool = False,
) -> None:
    """The ``heading`` frame: every follower constraint written in the leader's variables.

    Follower i flies slot r_i turned with the leader's yaw chi = psi_L
    (:func:`gpmform.formation.model.follower_motion` gives its state, controls and
    acceleration from the leader's state, controls and dynamics). Rows per node: the
    obstacle soft-minimum over every vehicle's slot; terrain clearance at every slot; the
    leader's and every follower's bank limit |a_lat,i| <= g tan(phi_max); every follower's
    horizontal velocity per axis (Table 2; at the slots on the formation's convex hull,
    where this affine function of the slot has its extremes) and, with a scale, vertical
    velocity v_Lz + s' r_iz at the slots of smallest and largest r_z (rigid: v_z is the
    leader's, bounded already),
    thrust U1_i <= U1_max, pitch bound (roll too when Table 2's roll bound is below
    90 deg) and rotor thrusts k_T w_j^2 >= floor; the leader's track alignment
    (``FormationModel.sideslip_ratio``). The follower moment bounds are implied by the
    rotor rows and U1 <= U1_max (docs/model.md).
    The cost is the seed's index summed over every vehicle's own controls. A reconfiguring
    formation (``model.scaling``) has every slot scaled by the state s (x[12]); the
    followers' motion then contains s' (x[13]) and s'' (x[14]) (velocity still affine in
    the slot). The families named in ``screened`` are left out.
    """
    unknown = {k for k in screened if k.split(":")[0] not in SCREENABLE_ALL}
    if unknown:
        raise ValueError(f"cannot screen {sorted(unknown)}; screenable: {list(SCREENABLE_ALL)}")
    scn = model.scenario
    lim = scn.limits
    slots = model.slots
    layout = model.layout
    followers = [ca.DM(r) for r in slots[1:]]
    memo: dict[int, tuple] = {}

    t_flight = model.flight_span()[0]

    def mission_time(t, p):  # the formation flight's clock: a re-plan's starts at t_shift
        return p["t_shift"] + clock(t, p) if replan else clock(t, p) - t_flight

    def leader(x, u):  # the leader's 12 states and U1..U4
        return layout.state(x.vec), layout.controls(x.vec, u.vec)

    def motion(t, x, u, p):
        """(leader xdot, [(x_i, u_i, a_i) per follower]) once per symbolic node."""
        key = id(x.vec)
        if key not in memo:
            tt = clock(t, p)
            xl, ul = leader(x, u)
            xdot = rhs_in(p)(tt, xl, ul)
            wind = _wind_in(model, p, replan)
            fol = [
                follower_motion(
                    wind,
                    model.params,
                    t,
                    x.vec,
                    u.vec,
                    r,
                    layout=layout,
                    uniform=model.uniform_wind,
                    mission_t=tt,
                    speed=speed(p),
                    exact_moments=False,
                )
                for r in followers
            ]
            memo[key] = (x.vec, xdot, fol)  # holding x.vec keeps the id unique
        return memo[key][1], memo[key][2]

    def positions(x):
        chi = x.vec[8]
        k = x.vec[layout.scale_index] if model.scaling else 1.0
        return [[x.vec[j] + k * w for j, w in enumerate(model.slot_world(chi, r))] for r in slots]

    if model.keepouts:
        ph.add_path_constraint(
            "obstacle_clearance",
            lambda t, x, u, p: model.obstacle_softmin(
                [(q[0], q[1]) for q in positions(x)], clearance_margin(model, "obstacles")
            ),
            lower=1.0,
            upper=np.inf,
            scale=1.0,
        )
    add_zone_rows(ph, model, lambda x: [(q[0], q[1]) for q in positions(x)])
    ground_lo, ground_hi = terrain_row_bounds(model, on_ground=on_ground)
    # the families that grow with the formation: the leader's rows and the kept followers'
    grown = {f: [0] + [i + 1 for i in held_followers(model, screened, f)]
             for f in SCREENABLE_AT_SCALE}  # fmt: skip
    ph.add_path_constraint(
        "terrain_clearance",
        lambda t, x, u, p: [
            model.terrain_clearance(*q)
            for i, q in enumerate(positions(x))
            if i in grown["follower_terrain"]
        ],
        lower=ground_lo,
        upper=ground_hi,
        scale=max(lim.ceiling_m, 1.0),
    )
    a_max = model.max_lateral_accel

    def bank(t, x, u, p):
        xdot, fol = motion(t, x, u, p)
        out = [model.lateral_accel(x.vec[3:6], xdot[3:6])]
        kept = grown["follower_bank"]
        out.extend(model.lateral_accel(xi[3:6], ai) for k, (xi, _, ai) in enumerate(fol)
                   if k + 1 in kept)  # fmt: skip
        return out

    ph.add_path_constraint("bank_limit", bank, lower=-a_max, upper=a_max)
    sb = nlp_state_bounds(model, boundaries=True)
    if followers:
        # v_i is affine in the slot: its extremes are at the hull's vertices
        rows = [(i - 1, k) for i in extreme_slots(slots) if i > 0 for k in (3, 4)]
        rows += [(i, 5) for i in _vertical_extremes(model)]
        ph.add_path_constraint(
            "follower_velocity",
            lambda t, x, u, p: [motion(t, x, u, p)[1][i][0][k] for i, k in rows],
            lower=np.array([sb[k, 0] for _, k in rows]),
            upper=np.array([sb[k, 1] for _, k in rows]),
            scale=lim.velocity_mps,
        )
        # the screenable families: only the followers not held out (screen_key)
        kept = {f: held_followers(model, screened, f) for f in SCREENABLE}
        if kept["follower_thrust"]:
            u1_max, _ = _follower_thrust_bound(model)
            ph.add_path_constraint(
                "follower_thrust",
                lambda t, x, u, p: [
                    motion(t, x, u, p)[1][i][1][0] for i in kept["follower_thrust"]
                ],
                lower=-np.inf,
                upper=u1_max,
                scale=u1_max,
            )
        if kept["follower_attitude"]:
            att, lo, hi = _follower_attitude_bounds(model)
            ph.add_path_constraint(
                "follower_attitude",
                lambda t, x, u, p: [
                    motion(t, x, u, p)[1][i][0][k] for i in kept["follower_attitude"] for k in att
                ],
                lower=np.tile(lo, len(kept["follower_attitude"])),
                upper=np.tile(hi, len(kept["follower_attitude"])),
            )
        rlo, rhi = _follower_rate_bounds(model)
        for i in kept["follower_rates"]:
            # exact rates (d/dt of the derived attitude): the largest rows, each follower's
            # in its own node function (ocp.Phase.add_path_constraint, group)
            ph.add_path_constraint(
                "follower_rates",
                lambda t, x, u, p, i=i: [motion(t, x, u, p)[1][i][0][k] for k in (9, 10)],
                lower=rlo,
                upper=rhi,
                scale=lim.rate_radps,
                group=f"follower_rates:{model.names[i + 1]}",
            )
        rotor = grown["follower_rotor"]
        if len(rotor) > 1:
            add_rotor_constraint(
                ph,
                model,
                [],
                name="follower_rotor_thrust",
                controls=lambda t, x, u, p: [
                    ui for k, (_, ui, _) in enumerate(motion(t, x, u, p)[1]) if k + 1 in rotor
                ],
            )
    ph.add_path_constraint(
        "track_alignment",
        lambda t, x, u, p: model.sideslip_ratio(mission_time(t, p), x.vec[0:12]),
        lower=-1.0,
        upper=1.0,
    )
    yaw_acc = scn.formation.max_yaw_accel_radps2
    ph.add_path_constraint(
        "formation_yaw_accel",
        lambda t, x, u, p: motion(t, x, u, p)[0][11],
        lower=-yaw_acc,
        upper=yaw_acc,
        scale=yaw_acc,
    )
    add_rotor_constraint(ph, model, [], controls=lambda t, x, u, p: [layout.controls(x.vec, u.vec)])
    rho = scn.solver.rate_regularization
    n_veh = len(slots)

    w_yaw = yaw_accel_weight(model)

    def energy(t, x, u, p):
        xdot, fol = motion(t, x, u, p)
        wind, tt = _wind_in(model, p, replan), clock(t, p)
        total = vehicle_cost(model, wind, tt, *leader(x, u))
        for xi, ui, _ in fol:
            total += vehicle_cost(model, wind, tt, xi, ui)
        reg = rho * n_veh * ca.sumsqr(x.vec[9:12]) if rho > 0 else 0.0
        if w_yaw > 0:  # a smooth formation yaw acceleration
            reg = reg + w_yaw * xdot[11] ** 2
        _, _, dd1, dd4 = layout.chain_rates(x.vec, u.vec)
        reg = reg + w_chain * n_veh * (dd1**2 + (u4_to_u1 * dd4) ** 2)
        return speed(p) * (total + reg)

    w_chain = CHAIN_WEIGHT
    u4_to_u1 = model.params.hover_thrust_N / float(np.max(np.abs(model.control_bounds[3])))
    ph.set_lagrange(energy)
