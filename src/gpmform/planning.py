"""Scenario -> formation problem -> GPM solve (with mesh refinement) -> verified :class:`Plan`.

``plan(scenario)`` is the Python face of ``gpmform plan``.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.distance import pdist

from gpmform import ocp
from gpmform._files import atomic_path
from gpmform._json import finite_or_null
from gpmform.formation import (
    Disk,
    FormationModel,
    build_joint,
    build_model,
    build_transformed,
    guess_function,
    joint_guess_from_transformed,
    shortest_path,
    timed_guess,
)
from gpmform.ocp.solvers import merged_options
from gpmform.scenario import Scenario, load_scenario
from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES, shaft_power
from gpmform.verify import Check, verify_samples

__all__ = ["Plan", "PlanningError", "plan", "precheck", "initial_guess", "planning_mesh"]

Progress = Callable[[str], None]


class PlanningError(ValueError):
    """The scenario cannot be planned as given (found before solving); says why and the fix."""


# ---------------------------------------------------------------------- the plan
@dataclass
class Plan:
    """A solved, verified (or not) formation plan, sampled on the verification grid."""

    scenario: Scenario
    model: FormationModel
    formulation: str
    solver: str
    solution: ocp.Solution
    t: np.ndarray  # (M,)
    states: np.ndarray  # (V, M, 12)
    controls: np.ndarray  # (V, M, 4)
    rotor_speeds: np.ndarray  # (V, M, 4)
    checks: list[Check]
    details: dict[str, Any]
    summary: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def vehicle_names(self) -> list[str]:
        return self.model.names

    @property
    def formation_error(self) -> np.ndarray:
        return self.details["formation_error"]

    @property
    def offsets(self) -> np.ndarray:
        return self.model.offsets

    @property
    def control_bounds(self) -> np.ndarray:
        return self.model.control_bounds

    @property
    def state_bounds(self) -> np.ndarray:
        return self.model.state_bounds

    @property
    def formation_tolerance_m(self) -> float:
        return self.scenario.formation.tolerance_m

    @property
    def terrain(self):
        return self.model.terrain

    @property
    def keepouts(self):
        return self.model.keepouts

    @property
    def ceiling_m(self) -> float:
        return self.scenario.limits.ceiling_m

    @property
    def safety_distance_m(self) -> float:
        return self.scenario.limits.safety_distance_m

    @property
    def start_m(self) -> np.ndarray:
        return np.asarray(self.scenario.mission.start_m)

    @property
    def goal_m(self) -> np.ndarray:
        return np.asarray(self.scenario.mission.goal_m)

    @property
    def wind_world(self) -> np.ndarray:
        """Wind at the leader on the grid, shape (M, 3) [m/s]."""
        from gpmform.wind import wind_function

        f = wind_function(self.scenario.wind).map(self.t.size)
        return np.asarray(f(self.t[None, :], self.states[0, :, 0:3].T)).T

    # ------------------------------------------------------------------ output
    def write(self, out_dir: str | Path, *, figures: bool = True) -> list[Path]:
        """Write ``summary.json``, ``trajectory.csv`` and the figures into ``out_dir``.

        Each file is written to a temporary name and moved into place, so an interrupted
        write never leaves a half-written file.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = [
            _atomic_write(
                out / "summary.json",
                lambda fh: json.dump(finite_or_null(self.summary), fh, indent=2, allow_nan=False),
            )
        ]
        written.append(_atomic_write(out / "trajectory.csv", self._write_csv, newline=""))
        if self.scenario.source_text:  # the scenario as given, for `gpmform report DIR`
            text = self.scenario.source_text
            written.append(_atomic_write(out / "scenario.toml", lambda fh: fh.write(text)))
        # what `gpmform simulate DIR` needs to rebuild the plan (gpmform.sim.load_plan)
        written.append(
            _atomic_write(
                out / "scenario.json", lambda fh: json.dump(self.scenario.source, fh, indent=2)
            )
        )
        written.append(_atomic_write_npz(out / "plan.npz", self._npz_arrays()))
        if figures:
            from gpmform.report.figures import write_figures

            written.extend(write_figures(self, out))
        return written

    def _npz_arrays(self) -> dict[str, np.ndarray]:
        ps = self.solution.phase()
        arrays = {f"phase_{k}": v for k, v in ps.to_arrays().items()}
        arrays.update(
            t=self.t,
            states=self.states,
            controls=self.controls,
            rotor_speeds=self.rotor_speeds,
            offsets=self.model.offsets,
            formulation=np.array(self.formulation),
            phase_name=np.array(ps.name),
            phase_state_names=np.array(ps.state_names),
            phase_control_names=np.array(ps.control_names),
            phase_t0_tf=np.array([ps.t0, ps.tf]),
            mesh_fractions=np.array(ps.mesh.fractions),
            mesh_orders=np.array(ps.mesh.orders),
        )
        return arrays

    def _write_csv(self, fh: Any) -> None:
        w = csv.writer(fh)
        w.writerow(
            ["vehicle", "t", *STATE_NAMES, *CONTROL_NAMES, "omega1", "omega2", "omega3", "omega4"]
        )
        for i, name in enumerate(self.vehicle_names):
            block = np.column_stack(
                (self.t, self.states[i], self.controls[i], self.rotor_speeds[i])
            )
            for row in block:
                w.writerow([name, *(f"{v:.10g}" for v in row)])


def _refinement_stop(sol: ocp.Solution) -> str:
    """Why the mesh refinement ended: the verification passed, the error estimate met
    ``refine_tol``, the solver failed, or a limit (mesh iterations or nodes) was reached."""
    if sol.stats.get("accepted"):
        return "verified"
    if sol.stats.get("mesh_converged"):
        return "tolerance"
    if not sol.success:
        return "solver failure"
    return "limit"


def _without(options: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    """``options`` less the keys the user set (the user's solver options win)."""
    return {k: v for k, v in options.items() if k not in user}


def _atomic_write(path: Path, writer: Callable[[Any], None], newline: str | None = None) -> Path:
    with atomic_path(path) as tmp, open(tmp, "w", newline=newline, encoding="utf-8") as fh:
        writer(fh)
    return path


def _atomic_write_npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


# ---------------------------------------------------------------------- before solving
def _guess_disks(model: FormationModel, z_cruise: float) -> list[Disk]:
    """One enclosing disk per obstacle for the leader's guess path (see formation.guess)."""
    scn = model.scenario
    lim = scn.limits
    off = model.offsets[:, :2]
    centre_off = off.mean(axis=0)
    spread = float(np.max(np.hypot(*(off - centre_off).T)))
    floor = z_cruise - lim.ground_clearance_m - scn.terrain.base.bound_m
    disks = []
    for idx, pk in enumerate(scn.terrain.peaks):
        r_terrain = 0.0
        if pk.height_m > floor > 0:
            r_terrain = max(pk.sigma_x_m, pk.sigma_y_m) * math.sqrt(math.log(pk.height_m / floor))
        r_keep = max((k.radius_m for k in model.keepouts if k.peak_index == idx), default=0.0)
        r = max(r_terrain, r_keep)
        if r > 0:
            disks.append(
                Disk(
                    pk.x_m + centre_off[0],
                    pk.y_m + centre_off[1],
                    r + spread + lim.safety_distance_m + 5.0,
                )
            )
    return disks


def precheck(model: FormationModel) -> None:
    """Reject what cannot be planned, before solving, with a clear message.

    Raises
    ------
    PlanningError
        A start or goal of any vehicle inside a keep-out cylinder (plus R_s), below the
        terrain clearance or above the ceiling; formation slots closer together than the
        minimum separation; or a goal out of reach in the flight time.
    """
    scn = model.scenario
    if model.n_vehicles > 1:
        closest = float(pdist(model.offsets).min())
        if closest < scn.formation.min_separation_m:
            key = "offsets_m" if scn.formation.shape == "offsets" else "spacing_m"
            raise PlanningError(
                f"formation.{key}: the closest two slots of formation.shape = "
                f"{scn.formation.shape!r} are {closest:.2f} m apart, below "
                f"formation.min_separation_m = {scn.formation.min_separation_m} m; widen the "
                "spacing or lower min_separation_m"
            )
    psi0 = math.radians(scn.mission.start_attitude_deg[2])
    for what, p in (("start", scn.mission.start_m), ("goal", scn.mission.goal_m)):
        if what == "goal" and model.rotating:  # the final yaw is free: one clear heading
            lo, hi = model.state_bounds[8]
            headings = np.linspace(lo, hi, max(2, int(math.degrees(hi - lo)) + 1))
        else:
            headings = np.array([psi0])
        problems = [_slot_problem(model, what, p, chi) for chi in headings]
        if all(problems):
            raise PlanningError(problems[0])
    _check_route(model)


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
                return (
                    f"mission.{what}_m: {name}{slot} at ({q[0]:.1f}, {q[1]:.1f}) m is {where}; "
                    f"it must stay limits.safety_distance_m = {lim.safety_distance_m} m "
                    f"outside it; move the {what} away from the peak"
                    + ("" if name == "leader" else " or change the formation's shape or spacing")
                )
        ground = q[2] - float(scn.terrain.height_exact(q[0], q[1]))
        if ground < lim.ground_clearance_m:
            return (
                f"mission.{what}_m: {name} at ({q[0]:.1f}, {q[1]:.1f}, {q[2]:.1f}) m is "
                f"{ground:.2f} m above the terrain, below limits.ground_clearance_m = "
                f"{lim.ground_clearance_m} m; raise the {what} altitude"
            )
        if q[2] > lim.ceiling_m:
            return (
                f"mission.{what}_m: {name} is at {q[2]:.1f} m, above limits.ceiling_m = "
                f"{lim.ceiling_m} m; lower the {what} or raise the ceiling"
            )
    return None


def _check_route(model: FormationModel) -> None:
    scn = model.scenario
    lim = scn.limits
    path = _guess_path(model)
    v_max = lim.velocity_mps * math.sqrt(2.0)  # per-axis bounds: the horizontal diagonal
    need = path.length_m / scn.mission.duration_s
    if need > v_max:
        raise PlanningError(
            f"mission.duration_s: the shortest path around the obstacles is "
            f"{path.length_m:.0f} m, which needs {need:.2f} m/s on average but the speed "
            f"limit allows at most {v_max:.2f} m/s; lengthen the flight time to at least "
            f"{path.length_m / v_max:.0f} s or raise limits.velocity_mps"
        )


def _z_cruise(model: FormationModel) -> float:
    lim = model.scenario.limits
    return max(lim.ceiling_m - 1.5, min(model.scenario.mission.start_m[2], lim.ceiling_m))


def _guess_path(model: FormationModel):
    scn = model.scenario
    disks = _guess_disks(model, _z_cruise(model))
    try:
        return shortest_path(np.asarray(scn.mission.start_m), np.asarray(scn.mission.goal_m), disks)
    except ValueError as exc:
        raise PlanningError(
            f"mission: no obstacle-free route for the initial guess ({exc}); move the start or "
            "goal, or lower the peaks"
        ) from None


def initial_guess(model: FormationModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The obstacle-aware guess of the leader: (t (m,), x (m, 12), u (m, 4))."""
    scn = model.scenario
    path = _guess_path(model)
    return timed_guess(
        path,
        scn.mission.duration_s,
        scn.mission.start_m[2],
        scn.mission.goal_m[2],
        _z_cruise(model),
        model.params.mass_kg,
        model.params.gravity,
        track_yaw=math.radians(scn.mission.start_attitude_deg[2]) if model.rotating else None,
    )


def planning_mesh(scn: Scenario) -> ocp.Mesh:
    """Segments of the scenario's order, boundaries at the wind's corners, graded at the ends.

    The start state (the seed's 60 deg roll) relaxes within about a second at the rate and
    moment limits, and the arrival in hover is a short manoeuvre too; so segments grow
    geometrically (x1.5) from 0.05 s at the start and 0.25 s at the end up to the
    near-uniform length of the rest.
    """
    T = scn.mission.duration_s
    grade = graded_breaks(T, min(T / scn.solver.segments, T / 4))
    return ocp.Mesh.with_breaks(
        0.0, T, [*scn.wind.breakpoints(), *grade], scn.solver.order, scn.solver.segments
    )


def first_problem(model: FormationModel, guess: tuple | None = None) -> ocp.Problem:
    """The problem a plan solves first: the transformed formulation on
    :func:`planning_mesh`, started from the obstacle-aware ``guess`` (``(t, x, u)`` of
    :func:`initial_guess`, computed if not given)."""
    tg, xg, ug = initial_guess(model) if guess is None else guess
    prob = build_transformed(model, planning_mesh(model.scenario))
    prob.phases[0].set_guess(function=guess_function(tg, xg, ug))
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
def _ipopt_planner_options() -> dict[str, Any]:
    # monotone barrier: on the seed scenario (35 segments then) 147 IPOPT iterations over
    # four meshes, against 317 with the adaptive rule (2026-12-13). Third session, with
    # IPOPT's constant bound-multiplier start: mu_init 1e-3, because the obstacle-aware
    # guess is close enough that IPOPT's 0.1 only costs barrier stages (seed's first mesh:
    # 39 iterations, against 54 with 0.1 and 49 with 1e-4; same J).
    # mumps_pivot_order 0 (AMD): the seed's linear algebra 1.3-1.4 s against 2.0-2.1 s with
    # IPOPT's automatic choice (benchmarks/seed_repeat.py --timing --ipopt ...).
    # mumps_permuting_scaling 0 (no MC64 permutation before each factorisation) and the
    # curvature test (neg_curv_test_tol 1e-12, in IPOPT's recommended range; most
    # regularised iterations accepted): over the eight seed variants of
    # benchmarks/seed_family.py 355 iterations in 12.4 s, against 378 in 14.9 s without
    # both and 376 in 13.9 s with the scaling alone; 42-47 iterations each, against 42-59
    # (2026-12-13, fourth session). mu_superlinear_decrease_power 1.8 (IPOPT's 1.5): mu
    # went 1e-3 -> 4e-6 -> 1e-8, three barrier stages instead of four; the eight
    # variants 321 iterations (39-42 each); 1.7 and 1.9 took 321 and 319.
    # bound_mult_init_method "mu-based" with mu_init 3e-6 (fifth session): the bound
    # multipliers start at mu / slack, on the barrier path of the small mu, instead of 1.
    # With IPOPT's constant 1, a small mu_init only helped some variants (2e-4 and power
    # 1.9: 29-32 or 43-50 iterations); with mu-based ones the eight variants took 182
    # iterations (22-24 each) against 321, J the same on five variants, 0.056 and 0.003
    # lower on two and 0.0027 higher on one (with it mu goes 3e-6 -> 1e-8); mu_init
    # 1e-5 189 (22-27; one J 1e-5 higher), 1e-6 198, 1e-4 227 (three J 1.5e-5 higher),
    # mu-based with mu_init 1e-3 304.
    return {
        "tol": 1e-7,
        "acceptable_tol": 1e-5,
        "acceptable_iter": 5,
        "mu_strategy": "monotone",
        "mu_init": 3e-6,
        "bound_mult_init_method": "mu-based",
        "mumps_pivot_order": 0,
        "mumps_permuting_scaling": 0,
        "neg_curv_test_tol": 1e-12,
        "mu_superlinear_decrease_power": 1.8,
    }


def _sqp_planner_options() -> dict[str, Any]:
    # sqpmethod with the exact, unconvexified Hessian and IPOPT solving each QP (nonconvex
    # QPs included: IPOPT's inertia correction). The engine's default (eigenvalue clipping,
    # qpOASES/PIQP) did not solve a formation: qpOASES took 142 s per QP of the seed,
    # PIQP 9 s, and with clipping the steps converged linearly (tiny scenario: 0.86 per
    # iteration, no convergence in 200 iterations). Without clipping, tiny: 20 SQP
    # iterations, 7.3 s; seed: 23 iterations (2026-12-13). QP tolerance 1e-7: 1e-9 took
    # 41 iterations on tiny for the same optimum. Fourth session, without the state rows
    # at segment ends: tiny 36 iterations (27 from least-squares multipliers, not used
    # for cold starts: with the old rows they took 30 against 20), seed 22.
    qp_ipopt = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-7,
        "ipopt.mumps_pivot_order": 0,
        "print_time": False,
    }
    return {
        "qpsol": "nlpsol",
        "qpsol_options": {"nlpsol": "ipopt", "nlpsol_options": qp_ipopt, "error_on_fail": False},
        "convexify_strategy": None,
        "convexify_margin": None,
        "max_iter_eig": None,
        "max_wall_time_s": SQP_PLANNER_WALL_TIME_S,
    }


#: Wall-clock budget of one SQP solve in the planner, seconds (the engine's is 120 s; the
#: seed's transformed plan takes about 46 s)
SQP_PLANNER_WALL_TIME_S = 600.0


#: IPOPT's constant start of the bound multipliers, for every planner solve that starts from
#: a solution (the joint stage, refined meshes, the re-planner), over the first solve's
#: "mu-based" start (see :func:`_ipopt_planner_options` and the constants below)
FROM_SOLUTION = {"bound_mult_init_method": "constant"}


#: The joint stage's IPOPT start: the transformed optimum is feasible for the joint
#: problem and near its optimum, so IPOPT starts at the end of the barrier path (monotone,
#: mu 1e-8) and Newton polishes it (seed, 2026-12-13: 16 iterations against 23 with the
#: adaptive rule; mu_init 1e-6 stopped "acceptable" and unverified after 57), with IPOPT's
#: constant start of the bound multipliers (the first solve's "mu-based" one took 20, 32
#: and 23 iterations on the seed and two variants, against 13, 12 and 13)
JOINT_START = {
    "mu_init": 1e-8,
    "bound_push": 1e-6,
    "bound_frac": 1e-6,
    **FROM_SOLUTION,
}


#: IPOPT options of the planner's solves on refined meshes: the engine's restart near the
#: end of the barrier path, with IPOPT's constant start of the bound multipliers. The
#: first solve's "mu-based" start (mu / slack) made these restarts crawl: on order-3 to
#: order-5 seed meshes 142-457 iterations per refined mesh, against 35-43 (fifth session)
RESTART = {**ocp.RESTART_OPTIONS, **FROM_SOLUTION}


#: The joint stage's SQP (over the planner's SQP options): eigenvalue clipping of the exact
#: Hessian with margin 1e-3, and tol_pr 1e-8. From the transformed optimum the energy is
#: nearly flat in each vehicle's yaw near the start; the unconvexified QP step moved every
#: yaw by up to 14 deg, the linearisation failed there, and the l1-merit line search took
#: 30 backtracks per iteration: no convergence in 600-900 s on the seed. Clipped at 1e-3,
#: full steps are accepted from the first iteration, but the flat direction converges
#: linearly (the step is the gradient / 1e-3): the primal infeasibility fell below 1e-8
#: after about 36 iterations and 1e-9 only after far more (4.4e-9 at 60). So the stage
#: stops at 1e-8 (scaled rows; the planner's IPOPT stages stop at 1e-7 on the scaled
#: error): seed 36 SQP iterations, 280 s, verified, J 51318.70 against IPOPT's 51318.83.
#: Margin 1e-4: 1.2e-7 after 23 iterations, slower (fifth session)
JOINT_SQP = {
    "convexify_strategy": "eigen-clip",
    "convexify_margin": 1e-3,
    "max_iter_eig": 5000,
    "tol_pr": 1e-8,
}


def _joint_stage_options(scn: Scenario) -> dict[str, Any]:
    """Solver options the joint stage adds to the planner's (none that the scenario sets).

    IPOPT: the start at the end of the barrier path (:data:`JOINT_START`). The planner's
    ``neg_curv_test_tol`` matters most here: near its start the joint Hessian has
    directions of slightly negative curvature, and IPOPT's inertia test regularised most
    iterations (27 iterations, 22.5 s on the seed, against 20 with the curvature test).

    SQP: ``start_multipliers`` "least-squares": the transformed optimum is a solution-
    quality start, and from zero multipliers the first Hessians miss the constraints'
    curvature (tiny scenario: 10 SQP iterations against 22). And the clipped Hessian and
    primal tolerance of :data:`JOINT_SQP`.
    """
    user = scn.solver.options
    if scn.solver.name == "sqp":
        return _without({"start_multipliers": "least-squares", **JOINT_SQP}, user)
    # the constant start of the bound multipliers even when the scenario sets its own mu:
    # the first solve's mu-based start does not suit a start from a solution
    out: dict[str, Any] = dict(FROM_SOLUTION)
    if not {"mu_strategy", "mu_init"} & set(user):
        out.update(mu_strategy="monotone", **JOINT_START)
    return _without(out, user)  # e.g. a scenario's bound_push wins


def planner_options(scn: Scenario) -> dict[str, Any]:
    """The solver options of a plan's first mesh: the planner's, then the scenario's."""
    if scn.solver.name == "ipopt":
        base = _ipopt_planner_options()
    elif "qpsol" in scn.solver.options:  # the user's QP solver: the engine's SQP around it
        base = {"max_wall_time_s": SQP_PLANNER_WALL_TIME_S}
    else:
        base = _sqp_planner_options()
    return merged_options(base, scn.solver.options)


def plan(
    scenario: Scenario | str | Path = "seed",
    *,
    formulation: str | None = None,
    solver: str | None = None,
    progress: Progress | None = None,
) -> Plan:
    """Plan a formation flight and verify it on a dense grid.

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

    Raises
    ------
    ScenarioError, PlanningError
        Bad input, found before solving.
    """
    say = progress or (lambda msg: None)
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if formulation is not None or solver is not None:
        scn = scn.with_solver(
            **{k: v for k, v in (("formulation", formulation), ("name", solver)) if v is not None}
        )
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    model = build_model(scn)
    precheck(model)
    t0 = time.perf_counter()
    tg, xg, ug = initial_guess(model)
    timings["guess_s"] = time.perf_counter() - t0
    say(f"guess: obstacle-aware path, {model.n_vehicles} vehicles")
    prob = first_problem(model, (tg, xg, ug))
    mesh = prob.phases[0].mesh
    options = planner_options(scn)
    refine = ocp.RefineOptions(
        tol=scn.solver.refine_tol,
        max_iterations=scn.solver.max_mesh_iterations,
        min_order=scn.solver.order,
        max_order=max(10, scn.solver.order),
        restart_options=_without(RESTART, scn.solver.options),
    )

    def on_mesh(it: int, sol: ocp.Solution, errors: dict[str, np.ndarray]) -> None:
        e = max(float(np.max(v)) for v in errors.values())
        say(
            f"mesh {it}: {sol.stats['nodes']} nodes, {sol.stats['iterations']} iterations, "
            f"{sol.stats['solve_time_s']:.2f} s, status {sol.status}, error estimate {e:.1e}"
        )

    # refine_until = "verified": a mesh whose plan passes the dense-grid checks is the
    # answer, even where the error estimate is still above refine_tol (seed: the estimate
    # stays high at the kinks where the roll rate meets and leaves its bound; three more
    # meshes met it and changed J by 1.1e-5 relative, at 8.6 s more solve)
    by_checks = scn.solver.refine_until == "verified"
    last_check: dict[str, Any] = {}  # the latest acceptance test, reused by _make_plan

    def verified_as(as_scn: Scenario) -> Callable[[ocp.Solution], bool]:
        def verified(s: ocp.Solution) -> bool:
            samples = _sample(model, as_scn, s)
            checks, details = verify_samples(model, *samples)
            last_check.update(sol=s, result=(samples, checks, details))
            return all(c.passed for c in checks)

        return verified

    def solve_stage(
        problem: ocp.Problem, opts: dict[str, Any], how: ocp.RefineOptions, as_scn: Scenario
    ) -> ocp.Solution:
        s = ocp.solve(
            problem,
            scn.solver.name,
            opts,
            refine=how,
            callback=on_mesh,
            until=verified_as(as_scn) if by_checks else None,
        )
        say(f"{problem.name}: refinement stopped by {_refinement_stop(s)}")
        return s

    if scn.solver.name == "sqp" and scn.solver.formulation == "joint":
        say(
            "note: the joint stage with SQP is slow (the seed: about 5 min, against 7 s "
            "with IPOPT; README 'Known limits')"
        )
    say(f"solving transformed problem with {scn.solver.name} ({mesh.n_nodes} nodes)")
    sol = solve_stage(prob, options, refine, scn.with_solver(formulation="transformed"))
    timings["transformed_build_s"] = sol.stats["total_build_time_s"]
    timings["transformed_solve_s"] = sol.stats["total_solve_time_s"]
    if scn.solver.formulation == "joint":
        jprob = build_joint(model, prob.phases[0].mesh)
        jprob.phases[0].set_guess(function=joint_guess_from_transformed(model, sol.phase()))
        say(f"solving joint problem ({len(model.names)} vehicles), warm-started")
        extra = _joint_stage_options(scn)
        jopts = {**options, **extra}
        if "mu_init" in extra:  # a refined joint mesh starts from the previous joint optimum
            jrefine = replace(refine, restart_options=_without(JOINT_START, scn.solver.options))
        else:
            jrefine = refine

        # on the transformed plan's mesh the joint optimum (which uses the formation
        # tolerance) need not pass the dense-grid checks: the joint's own mesh is refined
        # (seed, 2026-12-13: verified on the transformed plan's 360-node mesh, 13 its)
        sol = solve_stage(jprob, jopts, jrefine, scn)
    timings["total_s"] = time.perf_counter() - t_all
    checked = last_check["result"] if last_check.get("sol") is sol else None
    return _make_plan(model, scn, sol, timings, say, checked)


def _sample(
    model: FormationModel, scn: Scenario, sol: ocp.Solution
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    T = scn.mission.duration_s
    m = int(math.ceil(T * scn.verification.samples_per_second)) + 1
    t = np.linspace(0.0, T, m)
    ps = sol.phase()
    x, u, xd = ps.interpolate(t, derivative=True)
    n_v = model.n_vehicles
    if scn.solver.formulation == "joint":
        states = np.stack([x[:, 12 * i : 12 * (i + 1)] for i in range(n_v)])
        controls = np.stack([u[:, 4 * i : 4 * (i + 1)] for i in range(n_v)])
        rates = np.stack([xd[:, 12 * i : 12 * (i + 1)] for i in range(n_v)])
    else:
        ud = ps.control_rate(t) if model.rotating else None
        states, controls, rates = formation_samples(model, t, x, u, xd, ud)
    return t, states, controls, rates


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
    dynamics with them.
    """
    n_v = model.n_vehicles
    if model.rotating:
        if ud is None:
            raise ValueError("formation_samples: the heading frame needs the leader's du/dt")
        states = np.empty((n_v, t.size, 12))
        controls = np.empty((n_v, t.size, 4))
        rates = np.empty((n_v, t.size, 12))
        states[0], controls[0], rates[0] = x, u, xd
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
    ps = sol.phase()
    w = ps.quadrature_weights
    u = ps.u_nodes
    if scn.solver.formulation == "joint":
        return float(w @ np.sum(u**2, axis=1))
    if model.rotating:
        total = w @ np.sum(u**2, axis=1)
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


def _make_plan(
    model: FormationModel,
    scn: Scenario,
    sol: ocp.Solution,
    timings: dict[str, float],
    say: Progress,
    checked: tuple[Any, list[Check], dict[str, Any]] | None = None,
) -> Plan:
    """The verified (or not) :class:`Plan` of ``sol``; ``checked``: its samples and
    verification when the refinement's acceptance test already ran them."""
    if checked is None:
        samples = _sample(model, scn, sol)
        checked = (samples, *verify_samples(model, *samples))
    (t, states, controls, rates), checks, details = checked
    omega = np.sqrt(np.maximum(details["rotor_speeds_squared"], 0.0))
    power = np.stack(
        [np.asarray(shaft_power(omega[i].T, model.params)).ravel() for i in range(model.n_vehicles)]
    )
    energy_by_vehicle = np.trapezoid(power, t, axis=1)
    energy = float(np.sum(energy_by_vehicle))
    # the seed's energy index J = sum_i integral |U_i|^2 dt, on the dense grid
    j_by_vehicle = np.trapezoid(np.sum(controls**2, axis=2), t, axis=1)
    j_dense = float(np.sum(j_by_vehicle))
    j_seed = _seed_objective(model, scn, sol)
    solved = bool(sol.success)
    verified = solved and all(c.passed for c in checks)
    status = "verified" if verified else ("unverified" if solved else "failed")
    hist = sol.stats.get("refinement", [])
    summary = {
        "status": status,
        "scenario": scn.name,
        "formulation": scn.solver.formulation,
        "solver": scn.solver.name,
        "solver_status": sol.status,
        "objective": j_seed,
        "nlp_objective": float(sol.objective),
        "objective_dense_grid": j_dense,
        "shaft_energy_J": energy,
        "solve_time_s": float(sol.stats.get("total_solve_time_s", sol.stats["solve_time_s"])),
        "build_time_s": float(sol.stats.get("total_build_time_s", sol.stats["build_time_s"])),
        "compiled": bool(sol.stats.get("compiled", False)),
        "iterations": int(sum(h["iterations"] for h in hist) if hist else sol.stats["iterations"]),
        "nodes": int(sol.stats["nodes"]),
        "segments": int(sol.phase().mesh.n_segments),
        "nlp_variables": int(sol.stats["n_variables"]),
        "nlp_constraints": int(sol.stats["n_constraints"]),
        "mesh_iterations": len(hist),
        "mesh_error_estimate": float(sol.stats.get("max_error", float("nan"))),
        "refinement_stopped_by": _refinement_stop(sol),
        "vehicles": model.names,
        "formation_frame": model.frame,
        "formation_shape": scn.formation.shape,
        "energy_by_vehicle": [
            {"vehicle": n, "shaft_energy_J": float(e), "objective_dense_grid": float(j)}
            for n, e, j in zip(model.names, energy_by_vehicle, j_by_vehicle, strict=True)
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
    for c in checks:
        say(
            f"check {c.name}: {c.value:.4g} {c.sense} {c.limit:g} {c.unit} "
            f"[{'pass' if c.passed else 'FAIL'}]"
        )
    return Plan(
        scn,
        model,
        scn.solver.formulation,
        scn.solver.name,
        sol,
        t,
        states,
        controls,
        omega,
        checks,
        details,
        summary,
        timings,
    )
