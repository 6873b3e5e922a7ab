"""Pre-solve feasibility checks of a formation scenario, in the keys and units the user wrote.

Each check rejects only what cannot be planned (the optimiser would run and fail):
a start state outside the Table-2 limits, a thrust limit below the weight, a flight
corridor between terrain and ceiling that is closed, a wall of keep-outs whose gaps the
formation cannot pass (at its smallest scale), a route outside a gridded wind field, and
solver options the solver refuses.
:func:`check_feasible` runs them all; ``gpmform scenario check`` and ``plan`` call it
through :func:`gpmform.planning.precheck`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from gpmform.ocp.solvers import OptionError, SolverError, check_options
from gpmform.wind import HybridWind

from .model import FormationModel

__all__ = ["FeasibilityError", "check_feasible", "check_start_state", "check_hover",
           "check_corridor", "check_gaps", "check_wind_grid", "gap_blocked", "reachable_scale_min",
           "check_solver_options"]  # fmt: skip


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
    check_gaps(model)
    check_wind_grid(model)
    check_solver_options(model, solver_base)


def _deg(v: object) -> str:
    """A start angle as the scenario gave it: a number as %g, "track" quoted."""
    return f"{v:g}" if isinstance(v, int | float) else f"{v!r}"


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
    # the yaw as the model reads it (wrapped, "track" resolved; formation.model.yaw_band)
    attitude = (*m.start_attitude_deg[:2], math.degrees(model.start_yaw))
    for i, ((what, key), deg) in enumerate(zip(_ANGLES, attitude, strict=True)):
        lo, hi = np.degrees(model.state_bounds[6 + i])
        if not lo - 1e-9 <= deg <= hi + 1e-9:
            raise FeasibilityError(
                f"mission.start_attitude_deg[{i}] ({what}) = {_deg(m.start_attitude_deg[i])} "
                f"deg is outside limits.{key} = {getattr(lim, key):g} deg; lower the start "
                f"{what} or raise limits.{key}"
                + (' (or set the start yaw to "track")' if i == 2 else "")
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
    # a HybridWind's components by name (a re-plan's ForecastWind has names, not components)
    if not isinstance(wind, HybridWind) or "steady" not in wind.names:
        return np.zeros(3)
    k = wind.names.index("steady")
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


#: the fix a pre-solve message offers when a follower's slot (the formation's size) is the cause
SHRINK_FORMATION = ", or shrink the formation (formation.spacing_m, formation.rows)"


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
                "the clearance or the margin" + (SHRINK_FORMATION if i > 0 else "")
            )


#: heading samples of the gap check [rad]; between samples the slots move by at most
#: |r| * step / 2, which the check subtracts (so it holds for every heading, not only these)
_GAP_HEADING_STEP = math.radians(1.0)


class Gate(NamedTuple):
    """Two keep-outs (indices into ``model.keepouts``) and the free gap between them [m]."""

    a: int
    b: int
    gap_m: float


def _longest_flight_s(scn) -> float:
    """The longest flight time the mission allows [s]."""
    rng = scn.mission.duration_range_s
    return float(rng[1] if rng else scn.mission.duration_s)


def reachable_scale_min(model: FormationModel) -> tuple[float, str]:
    """The smallest scale the formation can reach and the key that limits it.

    s starts and ends at 1 at rest, so in the flight time T it moves out and back: at most
    Delta = rate T/2 under ``max_scale_rate_per_s`` and accel T^2/16 (bang-bang) under
    ``max_scale_accel_per_s2``. The jerk bound is left out, so the value is never above the
    true one (the check stays necessary). Returns (max(scale_min, 1 - Delta), key); a rigid
    formation gives (1, "formation.scale_min").
    """
    fm = model.scenario.formation
    if not model.scaling:
        return 1.0, "formation.scale_min"
    t = _longest_flight_s(model.scenario)
    by_rate, by_accel = fm.max_scale_rate_per_s * t / 2.0, fm.max_scale_accel_per_s2 * t**2 / 16
    delta = min(by_rate, by_accel)
    if fm.scale_min >= 1.0 - delta:
        return fm.scale_min, "formation.scale_min"
    key = "max_scale_rate_per_s" if by_rate <= by_accel else "max_scale_accel_per_s2"
    return 1.0 - delta, f"formation.{key}"


def _round_up(x: float) -> float:
    """x rounded up to two significant digits."""
    step = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / step - 1e-9) * step


def _reach(model: FormationModel) -> tuple[np.ndarray, np.ndarray, float]:
    """Foci (start, goal; horizontal) and the distance sum L of the reachable ellipse:
    per-axis velocity bounds allow at most sqrt(2) v_max horizontally, so every point the
    leader reaches on its way satisfies |p - start| + |p - goal| <= sqrt(2) v_max T."""
    scn = model.scenario
    t_max = _longest_flight_s(scn)
    start = np.asarray(scn.mission.start_m[:2], dtype=float)
    goal = np.asarray(scn.mission.goal_m[:2], dtype=float)
    return start, goal, math.sqrt(2.0) * scn.limits.velocity_mps * t_max


def gap_blocked(model: FormationModel, s_min: float) -> list[Gate] | None:
    """The chain of keep-outs that no formation of scale in [s_min, 1] can pass, or None.

    Leader positions at heading chi and scale s where vehicle i would be inside keep-out
    j's disk D_j (centre c_j, radius rho_j = R_j + R_s) form the disk D_j - s R(chi) r_i.
    A gate (j, k) is closed if one fixed pair of slots (a, b) makes D_j - s R r_a and
    D_k - s R r_b overlap for every heading chi of the yaw bounds and every s in
    [s_min, 1] (the distance is convex in s: both ends are checked), and the copies of a
    keep-out overlap (s |r_i| < 2 rho). A path of closed gates between two keep-outs that
    reach outside the reachable ellipse, whose centre polyline (extended out of the
    ellipse) crosses the segment start -> goal an odd number of times, is then a wall
    that moves continuously with (chi, s) and never opens: the leader cannot get from
    start to goal (docs/model.md, "Reconfiguration"). Start and goal must lie farther than
    max_i |r_i| from every gate (so the detours of the wall through the copies do not
    change the count); otherwise nothing is claimed.
    """
    kos = model.keepouts
    if len(kos) < 2 or model.n_vehicles < 1:
        return None
    start, goal, reach = _reach(model)
    if reach <= np.linalg.norm(goal - start):
        return None  # the route check speaks for this
    lim = model.scenario.limits
    c = np.array([[k.x_m, k.y_m] for k in kos], dtype=float)
    rho = np.array([k.radius_m for k in kos]) + lim.safety_distance_m
    slots = np.asarray(model.slots, dtype=float)[:, :2]
    r_max = float(np.max(np.linalg.norm(slots, axis=1)))
    if model.rotating:
        lo, hi = (float(v) for v in model.state_bounds[8])
        chis = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / _GAP_HEADING_STEP)) + 1))
        step = (hi - lo) / max(chis.size - 1, 1)
    else:
        chis, step = np.array([model.heading_ref]), 0.0
    rot = np.stack([[np.cos(chis), -np.sin(chis)], [np.sin(chis), np.cos(chis)]])  # 2,2,H
    diffs = slots[None, :, :] - slots[:, None, :]  # (a, b): r_b - r_a
    d_flat = diffs.reshape(-1, 2)
    turned = np.einsum("ijh,pj->phi", rot, d_flat)  # (P, H, 2)
    d_len = np.linalg.norm(d_flat, axis=1)
    n = len(kos)
    closed: dict[tuple[int, int], float] = {}
    for j in range(n):
        for k in range(j + 1, n):
            if 2.0 * rho[j] <= r_max or 2.0 * rho[k] <= r_max:
                continue  # the copies of a keep-out need not touch: no wall through it
            dc = c[j] - c[k]
            worst = np.full(d_flat.shape[0], -np.inf)
            for scale in (s_min, 1.0):
                dist = np.linalg.norm(dc[None, None, :] + scale * turned, axis=2)
                worst = np.maximum(worst, dist.max(axis=1) + scale * d_len * step / 2.0)
            if np.min(worst) < rho[j] + rho[k]:
                closed[(j, k)] = float(np.linalg.norm(dc) - rho[j] - rho[k])
    if not closed:
        return None
    far = _reaches_out(c, rho, start, goal, reach)
    adj: dict[int, list[int]] = {i: [] for i in range(n)}
    for j, k in closed:
        adj[j].append(k)
        adj[k].append(j)
    ends = [i for i in range(n) if far[i] is not None]
    for x, u in enumerate(ends):
        for v in ends[x + 1 :]:
            path = _bfs(adj, u, v)
            if path is None:
                continue
            gates = [(min(p, q), max(p, q)) for p, q in zip(path[:-1], path[1:], strict=True)]
            if any(_seg_dist(p, c[a], c[b]) <= r_max for a, b in gates for p in (start, goal)):
                continue
            poly = [far[u], *c[path], far[v]]
            crossings = sum(
                _crosses(start, goal, poly[i], poly[i + 1]) for i in range(len(poly) - 1)
            )
            if crossings % 2 == 1:
                return [Gate(a, b, closed[(a, b)]) for a, b in gates]
    return None


def _reaches_out(c, rho, start, goal, reach) -> list[np.ndarray | None]:
    """Per keep-out, a point of its disk outside the reachable ellipse (or None): the
    distance sum is convex, so f(c + rho' g) >= f(c) + rho' |g| with g its gradient at c."""
    out: list[np.ndarray | None] = []
    for ci, ri in zip(c, rho, strict=True):
        ea, eb = ci - start, ci - goal
        na, nb = np.linalg.norm(ea), np.linalg.norm(eb)
        grad = ea / max(na, 1e-12) + eb / max(nb, 1e-12)
        g = float(np.linalg.norm(grad))
        inner = 0.999 * ri
        if g > 0 and na + nb + inner * g > reach:
            out.append(ci + inner * grad / g)
        else:
            out.append(None)
    return out


def _bfs(adj: dict[int, list[int]], u: int, v: int) -> list[int] | None:
    prev = {u: u}
    queue = [u]
    for node in queue:
        if node == v:
            path = [v]
            while path[-1] != u:
                path.append(prev[path[-1]])
            return path[::-1]
        for w in adj[node]:
            if w not in prev:
                prev[w] = node
                queue.append(w)
    return None


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _crosses(p1, p2, q1, q2) -> bool:
    """Whether segments p1p2 and q1q2 cross (proper intersection)."""

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


def check_gaps(model: FormationModel) -> None:
    """No wall of keep-outs that the formation cannot pass at any scale it can reach
    (:func:`gap_blocked` at :func:`reachable_scale_min`) lies across every reachable path.

    The message names the key that limits the scale (``formation.scale_min``, or the scale
    rate or acceleration bound when the flight is too short to contract that far), the
    narrowest gap of the wall, the formation's width, and the values that would let the
    formation contract through.
    """
    fm = model.scenario.formation
    s_min, key = reachable_scale_min(model)
    wall = gap_blocked(model, s_min)
    if wall is None:
        return
    scn = model.scenario
    gate = min(wall, key=lambda g: g.gap_m)
    names = " and ".join(model.keepouts[i].source for i in (gate.a, gate.b))
    slots = np.asarray(model.slots, dtype=float)[:, :2]
    width = float(np.max(np.linalg.norm(slots[:, None] - slots[None], axis=2)))
    time_key = "mission.duration_s"
    lo, hi = 0.0, s_min  # the largest scale that opens the wall, by bisection
    if gap_blocked(model, 1e-3) is not None:
        raise FeasibilityError(
            f"{time_key}: the keep-outs of {names} (gap {gate.gap_m:.1f} m after "
            f"limits.safety_distance_m) close every path reachable in the flight time at "
            f"limits.velocity_mps, even for one vehicle; lengthen the flight or move the peaks"
        )
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap_blocked(model, mid) is None else (lo, mid)
    raise FeasibilityError(
        f"{key} = {getattr(fm, key.split('.')[1]):g}: the gap between the keep-outs of {names} "
        f"({gate.gap_m:.1f} m after limits.safety_distance_m = {scn.limits.safety_distance_m:g} "
        f"m) is too narrow for formation.shape = {fm.shape!r} ({width * s_min:.1f} m across "
        f"at the smallest reachable scale {s_min:.3g}), and no path around it is reachable in "
        f"{time_key} at limits.velocity_mps; {_gap_fix(model, lo)} so the formation can "
        "contract through it, or widen the gap"
    )


def _gap_fix(model: FormationModel, s_open: float) -> str:
    """What lets the formation reach a scale below ``s_open`` (the largest that opens the
    wall): each key whose bound alone keeps the scale above it."""
    fm = model.scenario.formation
    t = _longest_flight_s(model.scenario)
    need = 1.0 - s_open  # the excursion the scale must make
    fixes = []
    if fm.scale_min > s_open:
        fixes.append(f"set formation.scale_min below {math.floor(s_open * 100) / 100:.2f}")
    if fm.max_scale_rate_per_s * t / 2.0 < need:
        fixes.append(f"formation.max_scale_rate_per_s above {_round_up(2.0 * need / t):g}")
    if fm.max_scale_accel_per_s2 * t**2 / 16.0 < need:
        fixes.append(f"formation.max_scale_accel_per_s2 above {_round_up(16 * need / t**2):g}")
    if not model.scaling:
        fixes[0] += ' (with formation.frame = "heading")'
    text = ", ".join(fixes[:-1]) + (" and " if len(fixes) > 1 else "") + fixes[-1]
    return text if text.startswith("set") else f"set {text}"


def check_wind_grid(model: FormationModel) -> None:
    """Every vehicle's start and goal inside a gridded wind field's x/y grid, and the flight
    inside its time axis (outside the grid the field holds its edge values, which the
    planner would fly through without notice). The grid is a box, so the straight route
    between them lies inside too."""
    from gpmform.wind import GriddedWind

    wind = model.wind
    scn = model.scenario
    fields = [
        (n, c)
        for n, c in zip(getattr(wind, "names", ()), getattr(wind, "components", ()), strict=True)
        if isinstance(c, GriddedWind)
    ]
    if not fields:
        return
    ends = {
        "start": np.asarray(scn.mission.start_m, dtype=float),
        "goal": np.asarray(scn.mission.goal_m, dtype=float),
    }
    for _, field in fields:
        b = field.bounds
        src = f" of {field.source!r}" if field.source else ""
        for where, p_lead in ends.items():
            for name, off in zip(model.names, model.offsets, strict=True):
                p = p_lead - off
                for axis, v in (("x", p[0]), ("y", p[1])):
                    lo, hi = b[axis]
                    if not lo - 1e-9 <= v <= hi + 1e-9:
                        raise FeasibilityError(
                            f"wind.field: the {name}'s {where} ({p[0]:.6g}, {p[1]:.6g}) m lies "
                            f"outside the grid{src} ({axis} in [{lo:g}, {hi:g}] m); give a "
                            "field that covers the route or move mission.start_m / goal_m"
                        )
        if "t" in b:
            lo, hi = b["t"]
            t_max = _longest_flight_s(scn)
            if lo > 1e-9 or hi < t_max - 1e-9:
                raise FeasibilityError(
                    f"wind.field: the field{src} covers t in [{lo:g}, {hi:g}] s, not the "
                    f"flight's [0, {t_max:g}] s; give a field over the whole flight (or set "
                    "wind.field.time_origin to the mission's start)"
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
    "zone_clearance": "no-fly zone clearance (no_fly, limits.safety_distance_m)",
    "terrain_clearance": "terrain clearance (limits.ground_clearance_m, terrain)",
    "rotor_thrust": "rotor thrust >= 0 (limits.u1_N, limits.u2_Nm..u4_Nm, vehicle)",
    "follower_rotor_thrust": (
        "a follower's rotor thrust >= 0 (limits.u1_N, limits.u2_Nm..u4_Nm, formation.spacing_m)"
    ),
    "follower_thrust": "a follower's thrust (limits.u1_N, formation.spacing_m)",
    "follower_attitude": (
        "a follower's attitude (limits.roll_deg, limits.pitch_deg, formation.spacing_m)"
    ),
    "follower_velocity": "a follower's velocity (limits.velocity_mps, formation.spacing_m)",
    "bank_limit": "follower bank limit (formation.max_bank_deg)",
    "formation_error": "formation keeping (formation.tolerance_m)",
    "separation_sq": "vehicle separation (formation.min_separation_m)",
    "track_alignment": (
        "the leader's sideslip (formation.max_sideslip_mps, formation.align_after_s)"
    ),
    "formation_yaw_accel": "the formation's yaw acceleration (formation.max_yaw_accel_radps2)",
    "segment ends": "the control and rotor limits at segment ends (limits.u1_N, u2_Nm..u4_Nm)",
    "start_state": "start state (mission.start_*)",
    "final_slots": "each follower's slot at the goal (verification.max_terminal_error_m)",
}

#: what a state's dynamics row needs, in scenario keys: the controls, attitude and rates
#: that move it, within the flight time
_DYNAMICS = (
    "the vehicles cannot follow the path within limits.u1_N, u2_Nm..u4_Nm, roll_deg, "
    "pitch_deg, rate_radps and velocity_mps in mission.duration_s"
)


def explain_violation(violations: list[dict]) -> str:
    """One line naming the most violated constraint family of a failed solve's last
    iterate, where in time, and the scenario keys behind it ("" if nothing is violated).

    ``violations``: :meth:`gpmform.ocp.Solution.violations` (largest first).
    """
    worst = next((v for v in violations if v["scaled"] > 0), None)
    if worst is None:
        return ""
    if worst["kind"] == "dynamics":
        what = f"the dynamics of state {worst['name']!r} ({_DYNAMICS})"
    elif worst["kind"] in ("path", "event"):
        what = _FAMILIES.get(worst["name"], f"constraint {worst['name']!r}")
    else:
        what = f"{worst['kind']} {worst['name']!r}"
    when = f" at t = {worst['time']:.2f} s" if worst.get("time") is not None else ""
    return f"most violated at the last iterate: {what}{when}, by {worst['violation']:.3g}"
