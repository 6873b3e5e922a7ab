"""Scenario -> formation problem -> GPM solve (with mesh refinement) -> verified :class:`Plan`.

``plan(scenario)`` is the Python face of ``gpmform plan``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.distance import pdist

from gpmform import ocp
from gpmform.energy import battery_check, battery_shortfall, energy_summary, power_samples
from gpmform.formation import (
    Disk,
    FormationModel,
    GuessPath,
    TerrainFollow,
    build_joint,
    build_model,
    build_transformed,
    guess_function,
    joint_guess_from_transformed,
    shortest_path,
    straight_guess,
    timed_guess,
)
from gpmform.formation.feasibility import (
    SHRINK_FORMATION,
    FeasibilityError,
    check_feasible,
    explain_violation,
)
from gpmform.formation.geometry import extreme_slots
from gpmform.formation.model import GROUND_CONTACT_M, ground_gaps, with_scenario
from gpmform.formation.transformed import (
    SCREEN_MARGIN,
    SCREENABLE,
    SCREENABLE_AT_SCALE,
    clearance_margin,
    compact_keys,
    release,
    screen_key,
    screened_margins,
    terrain_row_bounds,
)
from gpmform.options import preset, stage_options
from gpmform.planfolder import Plan, PlanSummary
from gpmform.scenario import Scenario, load_scenario
from gpmform.scenario.heading import wrap_angle
from gpmform.vehicle import shaft_power
from gpmform.verify import Check, verify_samples
from gpmform.wind import wind_at
from gpmform.world.clearance import obstacle_clearance

__all__ = ["Plan", "PlanningError", "plan", "precheck", "initial_guess", "planning_mesh"]

Progress = Callable[[str], None]


class PlanningError(ValueError):
    """The scenario cannot be planned as given (found before solving); says why and the fix."""


#: the planner's words for the engine's ``refinement_stop`` (summary.json
#: ``refinement_stopped_by``) and, for "limit", its ``refinement_limit``
_STOPS = {
    "accepted": "verified",
    "tolerance": "tolerance",
    "solver failure": "solver failure",
    "deadline": "wall-clock budget",
}
_LIMITS = {
    "max_iterations": "mesh iterations",
    "max_nodes": "node limit",
    "unchanged": "nothing to refine",
}

#: the engine's node limit of a refined mesh, which the planner keeps
_MAX_NODES = ocp.RefineOptions.max_nodes


def _refinement_stop(sol: ocp.Solution) -> str:
    """Why the mesh refinement ended, in the planner's words: the verification passed,
    the error estimate met ``refine_tol``, the solver failed, ``solver.max_wall_s`` ran
    out, or a limit (mesh iterations, nodes, nothing left to refine) was reached; "not
    refined" for a solve without refinement (re-plans)."""
    stop = sol.stats.get("refinement_stop")
    if stop is None:
        return "not refined" if sol.success else "solver failure"
    if stop == "limit":
        return _LIMITS[sol.stats["refinement_limit"]]
    return _STOPS[stop]


def _stop_note(
    scn: Scenario,
    sol: ocp.Solution,
    verified: bool,
    out_of_time: bool,
    incomplete: tuple[str, ...] = (),
) -> str:
    """One line: what stopped the plan short of verified (or the budget, its refinement)
    and the scenario key that changes it ("" where no key does: an infeasible NLP's cause
    is its most violated constraint, summary ``failure``). Why: the engine reports its
    limits by their Python names (``RefineOptions.max_iterations``), which a scenario's
    author cannot set."""
    sv = scn.solver
    if out_of_time:
        where = f" before the {' and '.join(incomplete)} stage finished" if incomplete else ""
        return (
            f"the plan's wall-clock budget solver.max_wall_s = {sv.max_wall_s:g} s ran out"
            f"{where}; raise solver.max_wall_s or leave it out"
        )
    if verified:
        return ""
    status = sol.status.split("/")[0]
    if not sol.success:
        # the solver's option whose limit stopped it (``SolverSpec.limits``), and its unit
        first = stage_options("first", sv.name, sv.options)
        spec = ocp.REGISTRY.resolve(sv.name, first)
        key, unit = spec.limits.get(status, ("", ""))
        if not key:
            return ""
        value = spec.plugin_options(first).get(key)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        shown = f" = {value:g}{unit}" if number else ""
        return f"the solver stopped at its limit solver.options.{key}{shown}; raise it"
    stop, limit = sol.stats.get("refinement_stop"), sol.stats.get("refinement_limit")
    error = float(sol.stats.get("max_error", 0.0))
    over = error > sv.refine_tol
    estimate = f"the error estimate {error:.1e} is above solver.refine_tol = {sv.refine_tol:g}"
    if stop == "limit" and limit == "max_iterations":
        why = estimate if over else "the plan fails its checks"
        return (
            f"refinement stopped at solver.max_mesh_iterations = {sv.max_mesh_iterations} "
            f"with {why}; raise solver.max_mesh_iterations"
            + (" or solver.refine_tol" if over else "")
        )
    if stop == "limit" and limit == "max_nodes":
        return (
            f"refinement stopped: the next mesh would exceed {_MAX_NODES} nodes, with "
            f"{estimate if over else 'the plan failing its checks'}; raise solver.refine_tol, "
            f"or start from fewer nodes (solver.segments x solver.order = "
            f"{sv.segments * sv.order})"
        )
    if stop == "tolerance":
        return (
            f"the mesh meets solver.refine_tol = {sv.refine_tol:g} but the plan fails its "
            'checks; lower solver.refine_tol or set solver.refine_until = "verified"'
        )
    return ""


# ---------------------------------------------------------------------- before solving
def _guess_widening(model: FormationModel, leader_only: bool) -> tuple[np.ndarray, float, float]:
    """(centre offset, radius, pad) [m] the guess widens each obstacle by: the formation's
    radius about its centre and 5 m, or for the leader alone nothing."""
    off = model.offsets[:, :2]
    centre_off = off.mean(axis=0)
    spread = float(np.max(np.hypot(*(off - centre_off).T)))
    pad = 5.0
    if model.scaling:  # a contracting formation may pass gaps its full size cannot
        spread *= model.scenario.formation.scale_min
        pad = 0.0
    if leader_only:
        centre_off, spread, pad = np.zeros(2), 0.0, 0.0
    return centre_off, spread, pad


def _guess_disks(
    model: FormationModel, z_cruise: float, *, leader_only: bool = False
) -> list[Disk]:
    """One enclosing disk per obstacle for the leader's guess path (see formation.guess):
    widened by the formation's radius about its centre, or (``leader_only``) for the
    leader alone."""
    scn = model.scenario
    lim = scn.limits
    centre_off, spread, pad = _guess_widening(model, leader_only)
    rises = scn.terrain.rise_disks(z_cruise - lim.ground_clearance_m)
    # keep-outs that no terrain disk stands for (an elevation model's areas above the ceiling)
    rises += [(k.x_m, k.y_m, 0.0, None) for k in model.keepouts if k.peak_index is None]
    disks = []
    for x, y, r_terrain, idx in rises:
        same = [k for k in model.keepouts if k.peak_index == idx and idx is not None]
        if idx is None:
            same = [k for k in model.keepouts if (k.x_m, k.y_m) == (x, y)]
        r = max(r_terrain, max((k.radius_m for k in same), default=0.0))
        if r > 0:
            disks.append(
                Disk(x + centre_off[0], y + centre_off[1], r + spread + lim.safety_distance_m + pad)
            )
    return disks


def _guess_polygons(model: FormationModel, *, leader_only: bool = False) -> list[Any]:
    """The no-fly zones for the leader's guess path: each polygon grown by the formation's
    radius (about its centre), the safety distance and a pad, as :func:`_guess_disks`."""
    if not model.zones:
        return []
    lim = model.scenario.limits
    centre_off, spread, pad = _guess_widening(model, leader_only)
    import shapely

    grow = spread + lim.safety_distance_m + pad
    return [
        shapely.affinity.translate(z.polygon.buffer(grow, quad_segs=2), *centre_off)
        for z in model.zones
    ]


def precheck(model: FormationModel) -> None:
    """Reject what cannot be planned, before solving, with a clear message.

    Raises
    ------
    PlanningError
        A start or goal of any vehicle inside a keep-out cylinder (plus R_s), below the
        terrain clearance or above the ceiling; formation slots closer together than the
        minimum separation; the checks of :func:`gpmform.formation.check_feasible` (start
        state within the limits, thrust above the weight, room under the ceiling, solver
        options); or a goal out of reach in the flight time.
    """
    scn = model.scenario
    if model.n_vehicles > 1:
        closest = float(pdist(model.offsets).min())
        s_min = scn.formation.scale_min if model.scaling else 1.0
        if s_min * closest < scn.formation.min_separation_m:
            key = "offsets_m" if scn.formation.shape == "offsets" else "spacing_m"
            if s_min < 1.0:
                raise PlanningError(
                    f"formation.scale_min = {s_min:g}: contracted, the closest two slots of "
                    f"formation.shape = {scn.formation.shape!r} are {s_min * closest:.2f} m "
                    f"apart, below formation.min_separation_m = "
                    f"{scn.formation.min_separation_m} m; raise scale_min to at least "
                    f"{scn.formation.min_separation_m / closest:.3g} or widen formation.{key}"
                )
            raise PlanningError(
                f"formation.{key}: the closest two slots of formation.shape = "
                f"{scn.formation.shape!r} are {closest:.2f} m apart, below "
                f"formation.min_separation_m = {scn.formation.min_separation_m} m; widen the "
                "spacing or lower min_separation_m"
            )
    psi0 = model.start_yaw
    for what, p in (("start", scn.mission.start_m), ("goal", scn.mission.goal_m)):
        if what == "goal" and model.rotating:  # the final yaw is free: one clear heading
            lo, hi = model.state_bounds[8]
            headings = np.linspace(lo, hi, max(2, int(math.degrees(hi - lo)) + 1))
        else:
            headings = np.array([psi0])
        problems = [_slot_problem(model, what, p, chi) for chi in headings]
        if all(problems):
            raise PlanningError(problems[0])
    _check_ground_phases(model)
    try:
        check_feasible(model, stage_options("first", scn.solver.name, scn.solver.options))
    except FeasibilityError as exc:
        raise PlanningError(str(exc)) from None
    _check_route(model)


def _check_ground_phases(model: FormationModel) -> None:
    """A take-off's and a landing's formation at rest on the ground: planned in the
    transformed formulation, every vehicle on data, below the ceiling, outside every
    keep-out and no-fly zone by R_s, and within :data:`GROUND_CONTACT_M` of its ground."""
    scn = model.scenario
    for span in model.phases:
        if not span.on_ground:
            continue
        key = f"mission.{span.name}"
        if scn.solver.formulation == "joint":
            raise PlanningError(
                f"{key}: take-off and landing phases are planned in the transformed "
                "formulation; plan without --formulation joint (solver.formulation)"
            )
        where = f"at the {span.name}'s ground point ({key}.ground_m)"
        p, gap = ground_gaps(model, span)
        bad = ~np.isfinite(gap)
        if bad.any():
            raise PlanningError(
                f"{key}: {model.names[int(np.argmax(bad))]} would stand where the terrain has "
                f"no data {where}; move {key}.ground_m"
            )
        clear = obstacle_clearance(model.keepouts, p[:, 0], p[:, 1], model.zones)
        rs = scn.limits.safety_distance_m
        if np.any(clear < rs):
            i = int(np.argmin(clear))
            raise PlanningError(
                f"{key}: {model.names[i]} would stand {clear[i]:.2f} m from a keep-out or "
                f"no-fly zone {where}, less than limits.safety_distance_m = {rs:g} m; move "
                f"{key}.ground_m"
            )
        if np.max(p[:, 2]) > scn.limits.ceiling_m:
            raise PlanningError(
                f"{key}: the ground {where} lies above limits.ceiling_m = "
                f"{scn.limits.ceiling_m:g} m; move {key}.ground_m or raise the ceiling"
            )
        if np.max(gap) > GROUND_CONTACT_M:
            i = int(np.argmax(gap))
            raise PlanningError(
                f"{key}: the formation stands on its lowest vehicle, and {model.names[i]} would "
                f"rest {gap[i]:.2f} m above its own ground {where} (more than "
                f"{GROUND_CONTACT_M:g} m: slots at different heights, formation.offsets_m, or "
                f"uneven ground); give the slots one height or move {key}.ground_m"
            )


def _slot_problem(model: FormationModel, what: str, p: Any, chi: float) -> str | None:
    """Why the formation cannot stand at ``p`` with heading ``chi`` (None: it can)."""
    scn = model.scenario
    lim = scn.limits
    shape = f"formation.shape = {scn.formation.shape!r}"
    for name, q in zip(model.names, model.slot_positions(np.asarray(p), chi), strict=True):
        for k in model.keepouts:
            d = math.hypot(q[0] - k.x_m, q[1] - k.y_m) - k.radius_m
            if d < lim.safety_distance_m:
                where = (
                    f"inside the keep-out cylinder at ({k.x_m:.0f}, {k.y_m:.0f}) m "
                    f"({-d:.1f} m within its radius {k.radius_m:.1f} m)"
                    if d < 0
                    else f"only {d:.1f} m outside the keep-out cylinder at ({k.x_m:.0f}, "
                    f"{k.y_m:.0f}) m (radius {k.radius_m:.1f} m)"
                )
                slot = "" if name == "leader" else f" (its slot of {shape})"
                peak = k.source
                return (
                    f"mission.{what}_m: {name}{slot} at ({q[0]:.1f}, {q[1]:.1f}) m is {where} "
                    f"of {peak}; it must stay limits.safety_distance_m = "
                    f"{lim.safety_distance_m} m outside it; move the {what} away from the peak"
                    + ("" if name == "leader" else " or change the formation's shape or spacing")
                )
        for zone in model.zones:
            d = float(zone.clearance(q[0], q[1]))
            if d < lim.safety_distance_m:
                where = "inside" if d < 0 else f"only {d:.1f} m outside"
                slot = "" if name == "leader" else f" (its slot of {shape})"
                return (
                    f"mission.{what}: {name}{slot} at ({q[0]:.1f}, {q[1]:.1f}) m is {where} the "
                    f"no-fly zone {zone.name}; it must stay limits.safety_distance_m = "
                    f"{lim.safety_distance_m} m outside it; move the {what}" + _slot_hint(name)
                )
        ground = q[2] - float(scn.terrain.height_exact(q[0], q[1]))
        if ground < lim.ground_clearance_m:
            return (
                f"mission.{what}_m: {name} at ({q[0]:.1f}, {q[1]:.1f}, {q[2]:.1f}) m is "
                f"{ground:.2f} m above the terrain, below limits.ground_clearance_m = "
                f"{lim.ground_clearance_m} m; raise the {what} altitude{_slot_hint(name)}"
            )
        if (ter := scn.terrain).above_m > 0 or lim.max_agl_m is not None:
            lo, hi = terrain_row_bounds(model)  # the NLP's rows over the smooth surface
            over = q[2] - float(ter.height(q[0], q[1]))
            if not lo <= over <= hi:
                far = "low" if over < lo else "high"
                return (
                    f"mission.{what}: {name} at ({q[0]:.1f}, {q[1]:.1f}, {q[2]:.1f}) m is "
                    f"{ground:.2f} m above the terrain, too {far} for the plan's rows, which "
                    f"keep {lo - over if over < lo else over - hi:.2f} m more: "
                    f"solver.constraint_margin_m and the terrain model's deviation from its "
                    f"data ({ter.above_m:.2f} m above, {ter.below_m:.2f} m below); "
                    f"{'raise' if over < lo else 'lower'} the {what}, or (elevation model) "
                    "lower terrain.cell_m" + _slot_hint(name)
                )
        if q[2] > lim.ceiling_m:
            return (
                f"mission.{what}_m: {name} is at {q[2]:.1f} m, above limits.ceiling_m = "
                f"{lim.ceiling_m} m; lower the {what} or raise the ceiling{_slot_hint(name)}"
            )
    return None


def _check_route(model: FormationModel) -> None:
    """The goal within reach in the longest flight time at the speed limit: along each
    axis (|vx|, |vy|, |vz| <= limits.velocity_mps each: the diagonal's sqrt(2) does not
    help a flight along one axis), and along the shortest path around the obstacles at
    the horizontal diagonal's speed; and the battery's reserve."""
    scn = model.scenario
    lim = scn.limits
    t_lo, t_hi = scn.mission.duration_range_s or (scn.mission.duration_s,) * 2
    delta = np.abs(np.subtract(scn.mission.goal_m, scn.mission.start_m))
    axis = int(np.argmax(delta))
    if delta[axis] > lim.velocity_mps * t_hi:
        raise PlanningError(
            f"mission.duration_s: the goal is {delta[axis]:.0f} m from the start along "
            f"{'xyz'[axis]}, which needs at least {delta[axis] / lim.velocity_mps:.1f} s at "
            f"limits.velocity_mps = {lim.velocity_mps:g} m/s (a limit per axis); lengthen the "
            "flight time or raise limits.velocity_mps"
        )
    path, _ = _guess_path(model, leader_only=True)  # the shortest: refuse only what it cannot
    v_max = lim.velocity_mps * math.sqrt(2.0)  # per-axis bounds: the horizontal diagonal
    need = path.length_m / t_hi
    if need > v_max:
        raise PlanningError(
            f"mission.duration_s: the shortest path around the obstacles is "
            f"{path.length_m:.0f} m, which needs {need:.2f} m/s on average but the speed "
            f"limit allows at most {v_max:.2f} m/s; lengthen the flight time to at least "
            f"{path.length_m / v_max:.0f} s or raise limits.velocity_mps"
        )
    if shortfall := battery_shortfall(model, t_lo):
        raise PlanningError(shortfall)


def _slot_hint(name: str) -> str:
    """For a follower: its slot comes from the formation's size."""
    return "" if name == "leader" else SHRINK_FORMATION


def _z_cruise(model: FormationModel) -> float:
    lim = model.scenario.limits
    return max(lim.ceiling_m - 1.5, min(model.scenario.mission.start_m[2], lim.ceiling_m))


#: a formation's guess route longer than the leader's own by more than this fraction is
#: said to route around a gap (the plan follows its guess's side of every obstacle); a
#: widened disk alone lengthens a route by a few per cent
DETOUR_NOTE = 0.10


def _guess_path(model: FormationModel, *, leader_only: bool = False) -> tuple[GuessPath, str]:
    """The leader's guess route and a note for the user ("" if none).

    Around the keep-outs widened by the formation's radius (``_guess_disks``); where those
    leave no route (their widening is conservative: a disk about the formation's centre),
    around the leader's own keep-outs (the guess never refuses a mission the formation
    can fly; none can where the leader alone cannot pass). ``leader_only``: the leader's
    route (the precheck's shortest path)."""
    scn = model.scenario
    start, goal = np.asarray(scn.mission.start_m), np.asarray(scn.mission.goal_m)
    z = _z_cruise(model)
    try:
        own = shortest_path(
            start,
            goal,
            _guess_disks(model, z, leader_only=True),
            polygons=_guess_polygons(model, leader_only=True),
        )
    except ValueError as exc:  # the leader alone cannot pass: nor can the formation
        raise PlanningError(
            f"mission: no obstacle-free route for the leader ({exc}); move mission.start_m or "
            "goal_m, or lower the peaks"
        ) from None
    if leader_only or model.n_vehicles == 1:
        return own, ""
    try:
        path = shortest_path(start, goal, _guess_disks(model, z), polygons=_guess_polygons(model))
    except ValueError as exc:
        return own, (
            f"guess: the keep-outs widened by the formation's radius leave no route ({exc}); "
            "the guess follows the leader's own route"
        )
    rigid_turning = model.rotating and not model.scaling  # a formation that could contract
    if rigid_turning and path.length_m > (1.0 + DETOUR_NOTE) * own.length_m:
        return path, (
            f"guess: routed around the keep-outs at the formation's full size, "
            f"{path.length_m:.0f} m against {own.length_m:.0f} m for the leader alone: "
            "it avoids gaps narrower than the formation, and the plan keeps its side of "
            "every obstacle; set formation.scale_min < 1 (heading frame) to let the "
            "formation contract through them"
        )
    return path, ""


def _terrain_follow(model: FormationModel) -> TerrainFollow | None:
    """Over an elevation model or under ``limits.max_agl_m`` the guess follows the ground:
    30 % up the band the terrain rows allow (10 m above their floor without max_agl)."""
    scn = model.scenario
    if scn.limits.max_agl_m is None and not hasattr(scn.terrain, "extent_m"):
        return None
    lo, hi = terrain_row_bounds(model)
    above = lo + (0.3 * (hi - lo) if np.isfinite(hi) else 10.0)
    off = model.offsets
    return TerrainFollow(
        scn.terrain.height_exact,
        radius_m=float(np.max(np.hypot(off[:, 0], off[:, 1]))),
        above_m=above,
        top_m=scn.limits.ceiling_m - clearance_margin(model, "ceiling") - 1.0,
        lift_m=float(max(np.max(off[:, 2]), 0.0)),
    )


def initial_guess(
    model: FormationModel, path: GuessPath | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The obstacle-aware guess of the transformed phases: (t (m,), x (m, nx), u (m, nu))
    on the mission clock, the leader's states and controls laid out as ``model.layout``
    has them (the heading frame's chained U1, U4 and their rates, a reconfiguring
    formation's scale at 1), along ``path`` (default the guess route, ``_guess_path``); a
    take-off climbs straight from the ground to ``mission.start_m`` before it, a landing
    descends straight from ``mission.goal_m`` after it."""
    scn = model.scenario
    if path is None:
        path, _ = _guess_path(model)
    tg, xg, ug = timed_guess(
        path,
        scn.mission.duration_s,
        scn.mission.start_m[2],
        scn.mission.goal_m[2],
        _z_cruise(model),
        model.params.mass_kg,
        model.params.gravity,
        track_yaw=model.start_yaw if model.rotating else None,
        follow=_terrain_follow(model),
    )
    t_flight, _ = model.flight_span()
    parts: list[tuple[np.ndarray, ...]] = [(tg + t_flight, xg, ug)]
    mg = (model.params.mass_kg, model.params.gravity)
    for span in model.phases:
        if span.name == "takeoff":
            yaw = xg[0, 8]
            g = straight_guess(span.t0, span.tf, span.ground, xg[0, 0:3], (yaw, yaw), *mg)
            parts.insert(0, tuple(a[:-1] for a in g))  # the flight's first sample ends it
        elif span.name == "landing":
            yaw = xg[-1, 8]
            end = yaw + wrap_angle(span.yaw - yaw) if model.rotating else yaw
            g = straight_guess(span.t0, span.tf, xg[-1, 0:3], span.ground, (yaw, end), *mg)
            parts.append(tuple(a[1:] for a in g))
    tg, xg, ug = (np.concatenate(a) for a in zip(*parts, strict=True))
    xg, ug = model.layout.from_leader(xg, ug, tg)
    return tg, xg, ug


def planning_mesh(scn: Scenario, t0: float = 0.0) -> ocp.Mesh:
    """Segments of the scenario's order, boundaries at the wind's corners, graded at the ends
    (the formation flight, starting at ``t0`` on the mission clock).

    The start state (the seed's 60 deg roll) relaxes within about a second at the rate and
    moment limits, and the arrival in hover is a short manoeuvre too; so segments grow
    geometrically (x1.5) from 0.05 s at the start and 0.25 s at the end up to the
    near-uniform length of the rest.
    """
    T = scn.mission.duration_s
    grade = graded_breaks(T, min(T / scn.solver.segments, T / 4))
    events = [e - t0 for e in scn.wind.breakpoints()]
    t_align = scn.formation.align_after_s
    if scn.formation.frame == "heading" and 0.0 < t_align < T:
        events.append(t_align)
    return ocp.Mesh.with_breaks(0.0, T, [*events, *grade], scn.solver.order, scn.solver.segments)


def planning_meshes(model: FormationModel) -> dict[str, ocp.Mesh]:
    """The first mesh of every phase (``model.phases``): the formation flight's
    :func:`planning_mesh`; a take-off's or landing's as many segments per second as the
    flight's (at least 4), graded at both ends (each starts or ends at rest) and broken at
    the wind's corners."""
    scn = model.scenario
    out = {}
    for span in model.phases:
        if span.name == "leader":
            out[span.name] = planning_mesh(scn, span.t0)
            continue
        T = span.tf - span.t0
        n = max(4, math.ceil(scn.solver.segments * T / scn.mission.duration_s))
        breaks = [*(e - span.t0 for e in scn.wind.breakpoints()), *graded_breaks(T, T / 4)]
        out[span.name] = ocp.Mesh.with_breaks(0.0, T, breaks, scn.solver.order, n)
    return out


def meshes_of(prob: ocp.Problem) -> dict[str, ocp.Mesh]:
    """Every phase's current mesh, by name."""
    return {ph.name: ph.mesh for ph in prob.phases}


def guess_from(prob: ocp.Problem, sol: ocp.Solution) -> None:
    """Start every phase of ``prob`` from the phase of ``sol`` of the same name."""
    for ph in prob.phases:
        ph.set_guess(solution=sol.phases[ph.name])


def trajectory(sol: ocp.Solution) -> ocp.PhaseSolution:
    """The solution's phases joined in time order (``ocp.join_phases``): the formation's
    whole mission as one piecewise polynomial."""
    return ocp.join_phases(list(sol.phases.values()))


#: the largest formation whose first NLP holds :data:`SCREENABLE` out (``"auto"``): a
#: restored family costs a second solve, which above it costs more than the rows save (12
#: vehicles: 52 IPOPT iterations screened against 22 with every row, 16.7 s against 8.0 s;
#: 24: 72 against 28; benchmarks/README.md, scaling)
SCREEN_UP_TO_VEHICLES = 8


def planner_screened(model: FormationModel) -> tuple[str, ...]:
    """The follower rows a plan holds out of its first NLP (checked on the solution,
    restored where it comes near them), by ``solver.screen_rows``: in the ``heading`` frame
    :data:`SCREENABLE` (``"auto"`` up to :data:`SCREEN_UP_TO_VEHICLES` vehicles), with
    ``"on"`` also the :data:`SCREENABLE_AT_SCALE` rows of every follower whose slot is no
    vertex of the formation's hull; none in the ``world`` frame, with ``"off"``, or
    (``"auto"``) in a larger formation."""
    mode = model.scenario.solver.screen_rows
    if not model.rotating or mode == "off":
        return ()
    if mode == "auto":
        return SCREENABLE if model.n_vehicles <= SCREEN_UP_TO_VEHICLES else ()
    hull = set(extreme_slots(model.slots))
    inner = [n for i, n in enumerate(model.names) if i > 0 and i not in hull]
    return SCREENABLE + tuple(screen_key(f, n) for f in SCREENABLE_AT_SCALE for n in inner)


def first_problem(
    model: FormationModel, guess: tuple | None = None, screened: tuple[str, ...] | None = None
) -> ocp.Problem:
    """The problem a plan solves first: the transformed formulation on
    :func:`planning_mesh`, started from the obstacle-aware ``guess`` (``(t, x, u)`` of
    :func:`initial_guess`, computed if not given), without the ``screened`` follower rows
    (default: the planner's, :func:`planner_screened`)."""
    if screened is None:
        screened = planner_screened(model)
    tg, xg, ug = initial_guess(model) if guess is None else guess
    prob = build_transformed(model, planning_meshes(model), screened=screened)
    for ph in prob.phases:
        ph.set_guess(function=guess_function(tg, xg, ug))
    return prob


def graded_breaks(T: float, reach_s: float, max_per_end: int | None = None) -> list[float]:
    """Segment boundaries growing x1.5 from 0.05 s after the start and 0.25 s before the
    end, up to ``reach_s`` from each end (at most ``max_per_end`` per end)."""
    grade: list[float] = []
    for h0, at_end in ((0.05, False), (0.25, True)):
        s, step, count = 0.0, h0, 0
        while s + step < reach_s and (max_per_end is None or count < max_per_end):
            s += step
            grade.append(T - s if at_end else s)
            step *= 1.5
            count += 1
    return grade


# ---------------------------------------------------------------------- planning
@dataclass
class _Planner:
    """What every stage of a plan shares: the scenario and model, progress, the plan's
    deadline and timings, the refinement, and the latest acceptance test (reused by
    :func:`make_plan`)."""

    scn: Scenario
    model: FormationModel
    say: Progress
    t_all: float
    deadline: float | None
    refine: ocp.RefineOptions
    timings: dict[str, float] = field(default_factory=dict)
    last_check: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def start(
        cls, scenario: Scenario | str | Path, formulation: str | None, solver: str | None,
        progress: Progress | None,
    ) -> _Planner:  # fmt: skip
        scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if formulation is not None or solver is not None:
            given = (("formulation", formulation), ("name", solver))
            scn = scn.with_solver(**{k: v for k, v in given if v is not None})
        t_all = time.perf_counter()
        budget = scn.solver.max_wall_s  # the whole plan's, from here: every stage and mesh
        model = build_model(scn)
        precheck(model)
        sv = scn.solver
        refine = ocp.RefineOptions(
            tol=sv.refine_tol,
            max_iterations=sv.max_mesh_iterations,
            min_order=sv.order,
            max_order=max(10, sv.order),
            # refined meshes restart from a solution (for a solver with a restart set)
            restart_options=stage_options("refined", sv.name, sv.options),
        )
        deadline = None if budget is None else t_all + budget
        return cls(scn, model, progress or (lambda msg: None), t_all, deadline, refine)

    def options(self, stage: str) -> dict[str, Any]:
        """The solver options of ``stage`` (``gpmform.options``)."""
        return stage_options(stage, self.scn.solver.name, self.scn.solver.options)

    def on_mesh(self, it: int, sol: ocp.Solution, errors: dict[str, np.ndarray]) -> None:
        e = max(float(np.max(v)) for v in errors.values())
        self.say(
            f"mesh {it}: {sol.stats['nodes']} nodes, {sol.stats['iterations']} iterations, "
            f"{sol.stats['solve_time_s']:.2f} s, status {sol.status}, error estimate {e:.1e}"
        )

    def checks_of(self, s: ocp.Solution, as_scn: Scenario) -> tuple:
        """(samples, checks) of ``s``: the acceptance test's, or sampled and checked now."""
        if self.last_check.get("sol") is s:
            return self.last_check["result"][:2]
        samples = _sample(self.model, as_scn, s)
        return samples, verify_samples(self.model, *samples)[0]

    def verified_as(
        self, as_scn: Scenario, held: tuple[str, ...]
    ) -> Callable[[ocp.Solution], bool]:
        def verified(s: ocp.Solution) -> bool:
            samples = _sample(self.model, as_scn, s)
            checks, details = verify_samples(self.model, *samples)
            broken = _near_bounds(self.model, samples, held, 0.0)
            self.last_check.update(sol=s, result=(samples, checks, details), broken=broken)
            # a held-out family past its bound: refining without its rows cannot help
            return all(c.passed for c in checks) or bool(broken)

        return verified

    def solve(
        self,
        problem: ocp.Problem,
        opts: dict[str, Any],
        how: ocp.RefineOptions,
        as_scn: Scenario,
        held: tuple[str, ...] = (),
    ) -> ocp.Solution:
        """One stage's refined solve; with ``solver.refine_until = "verified"`` a mesh whose
        plan passes the dense-grid checks is the answer, even where the error estimate is
        still above refine_tol (meeting it barely moves J at several times the solve;
        docs/formulations.md, "Mesh refinement")."""
        by_checks = self.scn.solver.refine_until == "verified"
        with warnings.catch_warnings():
            # the engine's words (RefineOptions); the plan's stop_note names scenario keys
            warnings.simplefilter("ignore", ocp.MeshToleranceWarning)
            s = ocp.solve(
                problem,
                self.scn.solver.name,
                opts,
                refine=how,
                callback=self.on_mesh,
                until=self.verified_as(as_scn, held) if by_checks else None,
                deadline=self.deadline,
            )
        if self.last_check.get("sol") is s and self.last_check["broken"]:
            self.say(f"{problem.name}: refinement stopped: held-out rows past their bounds")
        else:
            self.say(f"{problem.name}: refinement stopped by {_refinement_stop(s)}")
        return s


@dataclass
class _Start:
    """The guess stage: the first problem (guess set), the rows it holds out."""

    problem: ocp.Problem
    screened: tuple[str, ...]
    guess_note: str
    warmed: bool


@dataclass
class _Solved:
    """A solving stage's outcome: its solution and model, the solves before it (a free
    time's start, solves before held-out rows came back), what it held out and restored."""

    sol: ocp.Solution
    model: FormationModel
    problem: ocp.Problem
    start: dict[str, Any] = field(default_factory=dict)
    earlier: dict[str, float] = field(default_factory=lambda: _spent(None))
    held: tuple[str, ...] = ()
    restored: list[str] = field(default_factory=list)
    scenario: Scenario | None = None  # the plan's scenario (the stage's, when it differs)
    incomplete: tuple[str, ...] = ()
    out_of_time: bool = False


def _guess_stage(pl: _Planner, warm: Plan | None) -> _Start:
    """The obstacle-aware guess (or a warm plan's trajectory) on the first problem."""
    model, t0 = pl.model, time.perf_counter()
    route, guess_note = _guess_path(model)
    tg, xg, ug = initial_guess(model, route)
    pl.timings["guess_s"] = time.perf_counter() - t0
    pl.say(f"guess: obstacle-aware path, {model.n_vehicles} vehicles")
    if guess_note:
        pl.say(guess_note)
    screened = planner_screened(model)  # checked on the solution, not solved with
    prob = first_problem(model, (tg, xg, ug), screened)
    warmed = _warm_start(prob, model, warm)
    if warmed:
        pl.say("guess: the given plan's trajectory (a warm start)")
    return _Start(prob, screened, guess_note, warmed)


def _transformed_stage(pl: _Planner, st: _Start) -> _Solved:
    """The transformed formulation: a free time's start where asked, the refined solve,
    and the held-out follower rows back in the NLP where the solution comes near them."""
    scn, name = pl.scn, pl.scn.solver.name
    if scn.solver.formulation == "joint" and preset("joint", name).note:
        pl.say(f"note: {preset('joint', name).note}")
    n_nodes = sum(ph.mesh.n_nodes for ph in st.problem.phases)
    pl.say(f"solving transformed problem with {name} ({n_nodes} nodes)")
    tr_scn = scn.with_solver(formulation="transformed")
    prob, model, first = st.problem, pl.model, pl.options("first")
    start: dict[str, Any] = {}
    sol: ocp.Solution | None = None
    if scn.mission.duration_range_s is not None:
        prob, model, start, first, s0 = _free_time_start(
            model, prob, name, scn.solver.options, pl.say, st.screened, pl.deadline
        )
        pl.model = model
        pl.timings["free_time_start_s"] = start["build_time_s"] + start["solve_time_s"]
        if not s0.success:  # the same solve again from the guess would fail the same way
            pl.say("free final time: its start failed; the plan stops there")
            sol, start = s0, {}  # its counts are the plan's own
    if sol is None:
        sol = pl.solve(prob, first, pl.refine, tr_scn, st.screened)
    out = _Solved(sol, model, prob, start, held=st.screened)
    _restore_rows(pl, out, tr_scn)
    pl.timings["transformed_build_s"] = (
        out.sol.stats["total_build_time_s"] + out.earlier["build_time_s"]
    )
    pl.timings["transformed_solve_s"] = (
        out.sol.stats["total_solve_time_s"] + out.earlier["solve_time_s"]
    )
    return out


def _restore_rows(pl: _Planner, out: _Solved, tr_scn: Scenario) -> None:
    """While the solution comes within SCREEN_MARGIN of a held-out family's bound, solve
    again with those followers' rows, warm from it (``out`` updated in place)."""
    model = out.model
    while out.held and out.sol.success:
        samples, checks = pl.checks_of(out.sol, tr_scn)
        near = _near_bounds(model, samples, out.held)
        if not near:
            return
        pl.say(f"{', '.join(near)} within {SCREEN_MARGIN:.0%} of the bounds: solving with them")
        meshes_used = len(out.sol.stats["refinement"])
        out.earlier = _add(out.earlier, _spent(out.sol))
        before, held_before = out.sol, out.held
        out.held = release(model, out.held, near)
        out.problem = build_transformed(model, meshes_of(out.problem), screened=out.held)
        guess_from(out.problem, out.sol)
        left = replace(pl.refine, max_iterations=max(0, pl.refine.max_iterations - meshes_used + 1))
        out.sol = pl.solve(out.problem, pl.options("refined"), left, tr_scn, out.held)
        if not out.sol.success and _keeps(model, samples, checks, held_before):
            # the plan without those rows is verified and inside every bound: by the
            # screening argument already a KKT point of the NLP with them
            pl.say(f"the solve with {', '.join(near)} failed: kept the verified plan without them")
            # the kept plan's own solves count as its own; the failed solve counts too
            out.earlier = _add(_add(out.earlier, _spent(out.sol)), _spent(before), -1)
            out.sol, out.held = before, held_before
            return
        out.restored += near


def _joint_stage(pl: _Planner, tr: _Solved) -> _Solved:
    """The joint formulation warm-started from the transformed plan (where asked): its
    outcome, or the transformed plan labelled incomplete when the joint cannot start or
    the budget ends it."""
    scn = pl.scn
    if scn.solver.formulation != "joint":
        return tr
    tr_scn = scn.with_solver(formulation="transformed")
    # a failed transformed stage is no start for the joint one (its last iterate is not
    # a plan); an unverified one is: a solved NLP, feasible at its nodes
    if not tr.sol.success:
        pl.say(f"transformed stage failed ({tr.sol.status}): the joint stage does not start")
        return replace(tr, scenario=tr_scn, incomplete=("joint",))
    if pl.deadline is not None and time.perf_counter() >= pl.deadline:
        pl.say("the wall-clock budget is spent: the joint stage does not start")
        return replace(tr, scenario=tr_scn, incomplete=("joint",), out_of_time=True)
    jmodel = tr.model
    if scn.mission.duration_range_s is not None:  # the joint keeps the chosen time
        fixed = replace(scn.mission, duration_s=float(tr.sol.phase().tf), duration_range_s=None)
        jmodel = with_scenario(jmodel, replace(scn, mission=fixed))  # no rebuild
    jprob = build_joint(jmodel, tr.problem.phases[0].mesh)
    jprob.phases[0].set_guess(function=joint_guess_from_transformed(jmodel, tr.sol.phase()))
    pl.say(f"solving joint problem ({len(jmodel.names)} vehicles), warm-started")
    jrefine = replace(pl.refine, restart_options=pl.options("joint"))
    # on the transformed plan's mesh the joint optimum (which uses the formation tolerance)
    # need not pass the dense-grid checks: the joint's own mesh is refined
    # (benchmarks/seed_scenario.py --formulations joint)
    jsol = pl.solve(jprob, pl.options("joint"), jrefine, scn)
    if not jsol.success and jsol.stats["deadline_reached"]:
        # the budget ended the joint's first mesh: the transformed plan is the last solved
        # mesh, and the budget never discards one
        pl.say("the wall-clock budget ended the joint stage: the transformed plan stays")
        pl.timings["joint_solve_s"] = jsol.stats["total_solve_time_s"]
        return replace(tr, scenario=tr_scn, incomplete=("joint",), out_of_time=True)
    return replace(tr, sol=jsol, model=jmodel, problem=jprob)


def _finish(pl: _Planner, st: _Start, out: _Solved) -> Plan:
    """The :class:`Plan` of the last stage, with what the earlier stages spent."""
    pl.timings["total_s"] = time.perf_counter() - pl.t_all
    checked = pl.last_check["result"] if pl.last_check.get("sol") is out.sol else None
    result = make_plan(
        out.model, out.scenario or pl.scn, out.sol, pl.timings, pl.say, checked,
        incomplete=out.incomplete, out_of_time=out.out_of_time,
    )  # fmt: skip
    summary = result.summary
    if out.start:  # the free final time's first solve counts too
        for key in ("iterations", "solve_time_s", "build_time_s"):
            summary[key] += out.start[key]
        summary["free_time_start"] = out.start
    if st.guess_note:
        summary["guess_note"] = st.guess_note
    if st.warmed:
        summary["warm_start"] = True
    if st.screened and result.formulation == "transformed":  # solves before rows came back
        for key, value in out.earlier.items():
            summary[key] += value
        summary["screened_rows"] = {
            "held_out": compact_keys(out.model, out.held),
            "restored": compact_keys(out.model, out.restored),
        }
    return result


def plan(
    scenario: Scenario | str | Path = "seed",
    *,
    formulation: str | None = None,
    solver: str | None = None,
    progress: Progress | None = None,
    warm: Plan | None = None,
) -> Plan:
    """Plan a formation flight and verify it on a dense grid: the guess, the transformed
    formulation (with its held-out rows restored where they bind), the joint formulation
    where asked, and the verified (or not) :class:`Plan`.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a TOML path, or ``"seed"``.
    formulation : {"transformed", "joint"}, optional
        Overrides ``solver.formulation``.
    solver : {"ipopt", "sqp"}, optional
        Overrides ``solver.name``.
    progress : callable, optional
        Receives one-line progress messages.
    warm : Plan, optional
        A plan of the same formation (the same frame and formulation, e.g. before a
        back-off): its trajectory, interpolated on the first mesh, starts the first solve
        instead of the obstacle-aware guess.

    Raises
    ------
    ScenarioError, PlanningError
        Bad input, found before solving.
    """
    pl = _Planner.start(scenario, formulation, solver, progress)
    start = _guess_stage(pl, warm)
    solved = _joint_stage(pl, _transformed_stage(pl, start))
    return _finish(pl, start, solved)


def _near_bounds(
    model: FormationModel, samples: tuple, held: tuple[str, ...], margin: float = SCREEN_MARGIN
) -> list[str]:
    """The held-out follower rows (``family:follower`` keys, ``screen_key``) within
    ``margin`` (a fraction of the bound's span) of their bounds, or past them, on
    ``samples`` of :func:`_sample`: only the followers that need them go back."""
    if not held:
        return []
    t, states, controls, rates, _ = samples
    grown = any(k.split(":")[0] in SCREENABLE_AT_SCALE for k in held)
    margins = screened_margins(
        model, states, controls, per_follower=True, rates=rates if grown else None, t=t
    )
    return [k for k, v in margins.items() if v < margin and (k in held or k.split(":")[0] in held)]


def _warm_start(prob: ocp.Problem, model: FormationModel, warm: Plan | None) -> bool:
    """Start ``prob``'s first solve from ``warm``'s solution where the two phases are
    laid out alike (the transformed formulation, the same frame, vehicles and scale);
    whether it did."""
    sol = getattr(warm, "solution", None)
    if warm is None or sol is None or warm.formulation != "transformed":
        return False
    if model.scenario.solver.formulation != "transformed" or warm.model.layout != model.layout:
        return False
    if [p.name for p in prob.phases] != list(sol.phases):  # the same mission phases
        return False
    if any(sol.phases[p.name].x_nodes.shape[1] != len(p.states) for p in prob.phases):
        return False
    guess_from(prob, sol)
    return True


def _spent(sol: ocp.Solution | None) -> dict[str, float]:
    """IPOPT iterations, solve and build seconds and meshes of one refined solve (zeros
    for None)."""
    if sol is None:
        return {"iterations": 0, "solve_time_s": 0.0, "build_time_s": 0.0, "mesh_iterations": 0}
    hist = sol.stats["refinement"]
    return {
        "iterations": sum(r["iterations"] for r in hist),
        "solve_time_s": sol.stats["total_solve_time_s"],
        "build_time_s": sol.stats["total_build_time_s"],
        "mesh_iterations": len(hist),
    }


def _add(a: dict[str, float], b: dict[str, float], sign: int = 1) -> dict[str, float]:
    return {k: a[k] + sign * b[k] for k in a}


def _keeps(
    model: FormationModel, samples: tuple, checks: list[Check], held: tuple[str, ...]
) -> bool:
    """Whether a plan solved without ``held`` passes its ``checks`` with each held-out
    family inside its bound (margin >= 0) on ``samples``."""
    return all(c.passed for c in checks) and not _near_bounds(model, samples, held, 0.0)


def _free_time_start(
    model: FormationModel,
    prob: ocp.Problem,
    name: str,
    user: dict[str, Any],
    say: Progress,
    screened: tuple[str, ...] = (),
    deadline: float | None = None,
) -> tuple[ocp.Problem, FormationModel, dict[str, Any], dict[str, Any], ocp.Solution]:
    """A free final time's start: one solve on the first mesh from the guess (the
    ``free-time`` preset, within the plan's ``deadline``), then the problem on
    :func:`planning_mesh` of the duration it chose, started from that solution (the wind's
    corners and the end grading are mesh boundaries at their times again;
    benchmarks/free_time.py).

    Returns
    -------
    problem, model, start, options, solution
        The problem to solve next and its model, the start's duration, iterations, build
        and solve times, the options of the solve that follows, and the start's solution
        (a failed one ends the plan: the same solve again would fail the same way).
    """
    s0 = ocp.solve(prob, name, stage_options("free-time", name, user), deadline=deadline)
    t_f = float(s0.phase().tf)
    start = {
        "duration_s": t_f,
        "iterations": int(s0.stats["iterations"]),
        "build_time_s": float(s0.stats["build_time_s"]),
        "solve_time_s": float(s0.stats["solve_time_s"]),
    }
    say(f"free final time: {t_f:.1f} s after {start['iterations']} iterations ({s0.status})")
    if not s0.success:
        return prob, model, start, stage_options("free-time", name, user), s0
    scn = model.scenario
    chosen = replace(scn, mission=replace(scn.mission, duration_s=t_f))  # guess and scale
    model = with_scenario(model, chosen)  # no CasADi rebuilt
    again = build_transformed(model, planning_mesh(chosen), screened=screened)
    again.phases[0].set_guess(solution=s0.phase())
    after = stage_options("refined", name, user)
    return again, model, start, after, s0


def _sample(
    model: FormationModel, scn: Scenario, sol: ocp.Solution
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(t, states, controls, rates, scale) on the verification grid; ``scale`` is the
    formation scale s (M,) of a reconfiguring formation, else None."""
    ps = trajectory(sol)  # every phase: one uniform grid over the whole mission
    T = float(ps.tf - ps.t0)  # the scenario's duration, or the optimiser's within its range
    m = int(math.ceil(T * scn.verification.samples_per_second)) + 1
    t = np.linspace(float(ps.t0), float(ps.tf), m)
    x, u, xd = ps.interpolate(t, derivative=True)
    n_v = model.n_vehicles
    scale = None
    if scn.solver.formulation == "joint":
        states = np.stack([x[:, 12 * i : 12 * (i + 1)] for i in range(n_v)])
        controls = np.stack([u[:, 4 * i : 4 * (i + 1)] for i in range(n_v)])
        rates = np.stack([xd[:, 12 * i : 12 * (i + 1)] for i in range(n_v)])
        if model.scaling:
            scale = x[:, 12 * n_v]
    else:
        ud = ps.control_rate(t) if model.rotating else None
        states, controls, rates = formation_samples(model, t, x, u, xd, ud)
        if model.scaling:
            scale = x[:, model.layout.scale_index]
    return t, states, controls, rates, scale


def formation_samples(
    model: FormationModel,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    xd: np.ndarray,
    ud: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every vehicle of a transformed plan from the leader's samples x, u, dx/dt (m, .):
    states, controls (in each follower's own wind) and rates, shapes (V, m, .).

    In the ``heading`` frame each follower is :func:`gpmform.formation.model.follower_motion`
    of the leader's samples (the functions the optimiser used), and its rates are the exact
    time derivative of that derived trajectory along the leader's polynomials (``ud``, the
    leader's du/dt, is then needed): the verification flies every follower in its own
    dynamics with them. ``x``, ``u`` are the transformed phase's samples, laid out as
    ``model.layout`` has them (the heading frame's chained controls, the scale).
    """
    n_v = model.n_vehicles
    if model.rotating:
        if ud is None:
            raise ValueError("formation_samples: the heading frame needs the leader's du/dt")
        states = np.empty((n_v, t.size, 12))
        controls = np.empty((n_v, t.size, 4))
        rates = np.empty((n_v, t.size, 12))
        lay = model.layout
        states[0], controls[0], rates[0] = lay.state(x), lay.controls(x, u), xd[:, 0:12]
        assert model.follower_fun is not None and model.follower_rate_fun is not None
        ff = model.follower_fun.map(t.size)
        fr = model.follower_rate_fun.map(t.size)
        for i in range(1, n_v):
            xi, ui, _ = ff(t[None, :], x.T, u.T, model.slots[i])
            states[i], controls[i] = np.asarray(xi).T, np.asarray(ui).T
            rates[i] = np.asarray(fr(t[None, :], x.T, u.T, xd.T, ud.T, model.slots[i])).T
        return states, controls, rates
    states = np.repeat(x[None], n_v, axis=0)
    states[:, :, 0:3] -= model.offsets[:, None, :]
    rates = np.repeat(xd[None], n_v, axis=0)
    controls = np.repeat(u[None], n_v, axis=0)
    if not model.uniform_wind:
        fu = model.follower_u_fun.map(t.size)
        for i in range(1, n_v):
            controls[i] = np.asarray(fu(t[None, :], x.T, u.T, model.offsets[i])).T
    return states, controls, rates


def _seed_objective(model: FormationModel, scn: Scenario, sol: ocp.Solution) -> float:
    """The seed's J = sum_i integral |U_i|^2 dt by the solution's own Gauss quadrature
    (without the NLP's rate regularisation)."""
    ps = trajectory(sol)
    w = ps.quadrature_weights
    u = ps.u_nodes
    if scn.solver.formulation == "joint":  # every vehicle's U1..U4 (not the scale's s'')
        return float(w @ np.sum(u[:, 0 : 4 * model.n_vehicles] ** 2, axis=1))
    if model.rotating:
        total = w @ np.sum(model.layout.controls(ps.x_nodes, u) ** 2, axis=1)
        assert model.follower_fun is not None  # the heading frame builds it
        ff = model.follower_fun.map(ps.t_nodes.size)
        for r in model.slots[1:]:
            ui = np.asarray(ff(ps.t_nodes[None, :], ps.x_nodes.T, u.T, r)[1]).T
            total += w @ np.sum(ui**2, axis=1)
        return float(total)
    if model.uniform_wind:
        return float(model.n_vehicles * (w @ np.sum(u**2, axis=1)))
    fu = model.follower_u_fun.map(ps.t_nodes.size)
    total = w @ np.sum(u**2, axis=1)
    for o in model.offsets[1:]:
        ui = np.asarray(fu(ps.t_nodes[None, :], ps.x_nodes.T, u.T, o)).T
        total += w @ np.sum(ui**2, axis=1)
    return float(total)


def _without_values(energy: dict[str, Any]) -> dict[str, Any]:
    """The energy table of a failed solve: its watt-hours and shares as NaN (a last iterate
    is no result), the reading of the rotor data kept."""
    measures = ("shaft_Wh", "electrical_Wh", "battery_share", "max_battery_share")
    out = {k: (float("nan") if k in measures else v) for k, v in energy.items()}
    out["vehicles"] = {
        n: {k: (float("nan") if k in measures else v) for k, v in row.items()}
        for n, row in energy["vehicles"].items()
    }
    return out


def _phase_table(
    model: FormationModel,
    t: np.ndarray,
    controls: np.ndarray,
    power: dict[str, np.ndarray],
    solved: bool,
) -> list[dict[str, Any]]:
    """Each mission phase's span, the formation's shaft and electrical energy in it [Wh]
    and its share of the seed's index J (all vehicles, trapezoidal on the dense grid)."""
    rows = []
    u2 = np.sum(controls**2, axis=2)  # (V, M)
    for p in model.phases:
        # the samples inside, and the ends interpolated linearly: the trapezoids of the
        # phases then add up to the whole plan's
        inner = (t > p.t0) & (t < p.tf)
        ts = np.concatenate(([p.t0], t[inner], [p.tf]))

        def part(w: np.ndarray, ts=ts, inner=inner) -> float:
            a, b = (np.array([np.interp(e, t, wi) for wi in w]) for e in (ts[0], ts[-1]))
            ws = np.column_stack([a, w[:, inner], b])
            return float(np.sum(np.trapezoid(ws, ts, axis=1))) if solved else math.nan

        wh = {k: part(power[k]) / 3600.0 for k in ("shaft", "electrical")}
        j = part(u2)
        rows.append(
            {
                "phase": {"leader": "formation"}.get(p.name, p.name),
                "t0_s": float(p.t0),
                "tf_s": float(p.tf),
                "shaft_Wh": wh["shaft"],
                "electrical_Wh": wh["electrical"],
                "objective_dense_grid": j,
                **({"ground_m": list(p.ground)} if p.ground is not None else {}),
            }
        )
    return rows


def make_plan(
    model: FormationModel,
    scn: Scenario,
    sol: ocp.Solution,
    timings: dict[str, float],
    say: Progress,
    checked: tuple[Any, list[Check], dict[str, Any]] | None = None,
    *,
    incomplete: tuple[str, ...] = (),
    out_of_time: bool = False,
) -> Plan:
    """The verified (or not) :class:`Plan` of ``sol``; ``checked``: its samples and
    verification when the refinement's acceptance test already ran them.

    ``incomplete``: the stages asked for that did not run or finish (the joint stage after
    a failed transformed stage, or out of time); such a plan is at best unverified, since
    it is not the plan asked for. ``out_of_time``: ``solver.max_wall_s`` ended the plan
    (besides a solve the engine reports stopped by it).
    """
    if checked is None:
        samples = _sample(model, scn, sol)
        checked = (samples, *verify_samples(model, *samples))
    (t, states, controls, rates, scale), checks, details = checked
    ps = trajectory(sol)
    if scn.mission.duration_range_s is not None:  # the plan's scenario flies its chosen time
        scn = replace(scn, mission=replace(scn.mission, duration_s=float(t[-1])))
    details["power"] = power_samples(model, t, states, controls)  # kept for power.png
    energy_table = energy_summary(model, t, states, controls, details["power"])
    checks = [*checks, battery_check(model, energy_table)]
    omega = np.sqrt(np.maximum(details["rotor_speeds_squared"], 0.0))
    # k_d sum(w^3): the seed's rotor-coefficient figure, kept for comparison with the seed;
    # the vehicles' shaft and electrical energy is the power model's (energy_table)
    power = np.stack(
        [np.asarray(shaft_power(omega[i].T, model.params)).ravel() for i in range(model.n_vehicles)]
    )
    energy_by_vehicle = np.trapezoid(power, t, axis=1)
    energy = float(np.sum(energy_by_vehicle))
    met = wind_at(model.wind, t, states[:, :, 0:3])  # the wind each vehicle met (V, M, 3)
    # the seed's energy index J = sum_i integral |U_i|^2 dt, on the dense grid
    j_by_vehicle = np.trapezoid(np.sum(controls**2, axis=2), t, axis=1)
    j_dense = float(np.sum(j_by_vehicle))
    solved = bool(sol.success)
    j_seed = _seed_objective(model, scn, sol)
    if not solved:  # a failed solve's last iterate is no result: its measures are not shown
        j_seed = j_dense = energy = float("nan")
        energy_by_vehicle = j_by_vehicle = np.full(model.n_vehicles, np.nan)
        energy_table = _without_values(energy_table)
    verified = solved and all(c.passed for c in checks) and not incomplete
    status = "verified" if verified else ("unverified" if solved else "failed")
    hist = sol.stats.get("refinement", [])
    why = "" if solved else explain_violation(sol.violations())
    if why:
        say(f"{sol.status}: {why}")
    if incomplete and not solved:
        stages = " and ".join(incomplete)
        why = (
            f"the {scn.solver.formulation} stage failed ({sol.status}), so the {stages} stage "
            f"did not start{'; ' + why if why else ''}"
        )
    out_of_time = out_of_time or bool(sol.stats.get("deadline_reached"))
    note = _stop_note(scn, sol, verified, out_of_time, incomplete)
    summary = {
        "status": status,
        "scenario": scn.name,
        "formulation": scn.solver.formulation,
        "solver": scn.solver.name,
        "solver_status": sol.status,
        "objective": j_seed,
        "objective_weights": dict(scn.solver.objective),
        "duration_s": float(t[-1]),
        "nlp_objective": float(sol.objective),
        "objective_dense_grid": j_dense,
        "energy": energy_table,
        "rotor_coefficient_energy_J": energy,
        "solve_time_s": float(sol.stats.get("total_solve_time_s", sol.stats["solve_time_s"])),
        "build_time_s": float(sol.stats.get("total_build_time_s", sol.stats["build_time_s"])),
        "compiled": bool(sol.stats.get("compiled", False)),
        "iterations": int(sum(h["iterations"] for h in hist) if hist else sol.stats["iterations"]),
        "nodes": int(sol.stats["nodes"]),
        "segments": int(ps.mesh.n_segments),
        "nlp_variables": int(sol.stats["n_variables"]),
        "nlp_constraints": int(sol.stats["n_constraints"]),
        "mesh_iterations": len(hist),
        "mesh_error_estimate": float(sol.stats.get("max_error", float("nan"))),
        "refinement_stopped_by": "wall-clock budget" if out_of_time else _refinement_stop(sol),
        "vehicles": model.names,
        "formation_frame": model.frame,
        "formation_shape": scn.formation.shape,
        **({"min_scale": float(np.min(scale))} if scale is not None else {}),
        "energy_by_vehicle": [
            {
                "vehicle": n,
                "rotor_coefficient_energy_J": float(e),
                "objective_dense_grid": float(j),
                "mean_wind_mps": [float(c) for c in np.mean(w, axis=0)],
                "mean_wind_speed_mps": float(np.mean(np.linalg.norm(w, axis=1))),
            }
            for n, e, j, w in zip(model.names, energy_by_vehicle, j_by_vehicle, met, strict=True)
        ],
        "per_vehicle": details["per_vehicle"],
        "max_dynamics_residual": details["max_dynamics_residual"],
        "max_bound_violation": details["max_bound_violation"],
        "min_obstacle_clearance_m": details["min_obstacle_clearance_m"],
        "min_terrain_clearance_m": details["min_terrain_clearance_m"],
        "min_separation_m": details["min_separation_m"],
        "max_formation_error_m": details["max_formation_error_m"],
        "terminal_position_error_m": details["terminal_position_error_m"],
        "verification": {
            "samples": int(t.size),
            "samples_per_second": scn.verification.samples_per_second,
            "checks": [c.as_dict() for c in checks],
        },
        "timings_s": timings,
    }
    if model.has_ground_phases:
        summary["phases"] = _phase_table(model, t, controls, details["power"], solved)
    if why:
        summary["failure"] = why
    if note:
        summary["stop_note"] = note
    if incomplete:
        summary["incomplete_stages"] = list(incomplete)
    for c in checks:
        say(
            f"check {c.name}: {c.value:.4g} {c.sense} {c.limit:g} {c.unit} "
            f"[{'pass' if c.passed else 'FAIL'}]"
        )
    return Plan(
        scenario=scn,
        formulation=scn.solver.formulation,
        solver=scn.solver.name,
        t=t,
        vehicle_names=list(model.names),
        states=states,
        controls=controls,
        rotor_speeds=omega,
        offsets=model.offsets,
        formation_error=details["formation_error"],
        scale=scale,
        checks=checks,
        summary=PlanSummary.from_dict(summary),
        phase=ps,
        solution=sol,
        details=details,
        timings=timings,
        _model=model,
    )
