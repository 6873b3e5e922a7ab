"""Accuracy estimate per segment and the hp-adaptive mesh refinement loop.

Error estimate (after Patterson, Hager & Rao 2015, "A ph mesh refinement method for optimal
control", OCAM 36(4), and GPOPS-II): in each segment of K nodes, the interpolated state
and control are sampled on K + 1 Legendre-Gauss points; the dynamics evaluated there are
integrated from the segment start with the exact integration matrix of that finer grid,
and compared with the interpolated state::

    e_s = max_i max_j |X_int,ij - X_interp,ij| / (1 + max_j |X_interp,ij|)

Constraints are imposed at the nodes only, and a polynomial may cross a bound between
them. So the estimate also takes the largest bound or path-constraint violation of the
interpolated solution on ``2K + 3`` equispaced points of the segment, both ends
included (state and control violations relative to ``1 + max |value|``, path constraints
relative to their scale):
refinement then also adds nodes where a constraint is broken between nodes (the
Bryson-Denham arc, say).

Refinement (the same paper): a segment with ``e_s > tol`` needs
``P = ceil(log(e_s / tol) / log(K))`` more nodes. If ``K + P <= max_order`` its order is
raised (the solution is smooth there: p refinement); otherwise it is split into
``max(2, ceil((K + P) / min_order))`` equal segments of ``min_order`` nodes (h refinement).
A segment whose estimate comes from a constraint broken between nodes rather than from the
dynamics is always split: such an overshoot sits where a constraint becomes active (a kink
in the control), which no polynomial order fits (seed: raising the order of the roll-rate
segment at 0.1 s made its estimate grow).
Each mesh iteration starts from the previous solution, with ``RefineOptions.restart_options``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .mesh import Mesh
from .nodes import integration_matrix, lg_nodes
from .problem import Problem
from .registry import merge
from .solution import Solution
from .solvers import REGISTRY, RESTART_OPTIONS, WALL_TIME_STATUS, capped_wall_time
from .transcription import Transcription

__all__ = [
    "MESH_NOT_CONVERGED",
    "MeshToleranceWarning",
    "RESTART_OPTIONS",
    "RefineOptions",
    "estimate_errors",
    "refine_mesh",
    "solve",
]

#: suffix of the status of a solve whose NLP converged but whose mesh error estimate
#: exceeds the requested tolerance
MESH_NOT_CONVERGED = "Mesh_Tolerance_Not_Met"


class MeshToleranceWarning(UserWarning):
    """A solve succeeded on a mesh whose error estimate exceeds the requested tolerance."""


@dataclass(frozen=True)
class RefineOptions:
    """Settings of the hp mesh refinement loop.

    Parameters
    ----------
    tol : float
        Target of the relative error estimate in every segment.
    max_iterations : int
        Mesh iterations after the first solve.
    min_order, max_order : int
        Node counts of a new segment after a split, and the largest order before a split.
    max_nodes : int
        Stop refining (status says so) before a mesh would exceed this many nodes.
    phase_tol : dict, optional
        Tolerance of named phases (phase name -> tol) where it differs from ``tol``.
    restart_options : dict, optional
        Options of the solves on refined meshes, over the ``options`` of :func:`solve`,
        for a solver with a restart set (``SolverSpec.restart``; IPOPT's; the SQPs take
        none). Such a solve starts from the previous mesh's optimum, so by default
        it begins near the end of the barrier path (:data:`RESTART_OPTIONS`: ``mu_init``
        1e-5, ``bound_push`` and ``bound_frac`` 1e-6) whatever the first solve used;
        ``{}`` leaves ``options`` alone. (The planner drops the keys a scenario's
        ``solver.options`` sets, so that the user's values win.)
    """

    tol: float = 1e-6
    max_iterations: int = 8
    min_order: int = 4
    max_order: int = 14
    max_nodes: int = 3000
    restart_options: dict[str, Any] | None = field(default=None, hash=False)
    phase_tol: dict[str, float] | None = field(default=None, hash=False)

    def __post_init__(self) -> None:
        if not self.tol > 0:
            raise ValueError(f"refine.tol must be > 0 (got {self.tol})")
        for name, tol in (self.phase_tol or {}).items():
            if not tol > 0:
                raise ValueError(f"refine.phase_tol[{name!r}] must be > 0 (got {tol})")
        if self.min_order < 1 or self.max_order < self.min_order:
            raise ValueError("refine: need 1 <= min_order <= max_order")

    def tol_of(self, phase: str) -> float:
        """The tolerance of phase ``phase``."""
        return float((self.phase_tol or {}).get(phase, self.tol))


def estimate_errors(sol: Solution) -> dict[str, np.ndarray]:
    """Relative error estimate of every segment of every phase (see module docstring)."""
    return _combined(_error_parts(sol))


def _combined(parts: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    return {name: np.maximum(dyn, viol) for name, (dyn, viol) in parts.items()}


def _error_parts(sol: Solution) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per phase: the dynamics part and the between-node violation part of the estimate."""
    tr = sol._transcription
    if tr is None:
        raise ValueError("this solution was retimed; estimate the original solution's errors")
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for lay in tr.layouts:
        ps = sol.phase(lay.phase.name)
        mesh = ps.mesh
        span = ps.tf - ps.t0
        dyn = np.zeros(mesh.n_segments)
        viol = np.zeros(mesh.n_segments)
        for s, k in enumerate(mesh.orders):
            a, b = mesh.fractions[s], mesh.fractions[s + 1]
            tau, _ = lg_nodes(k + 1)
            t_fine = ps.t0 + span * (a + (b - a) * (np.concatenate((tau, [1.0])) + 1.0) / 2.0)
            t_start = ps.t0 + span * a
            x_fine, u_fine = ps.interpolate(t_fine)
            x_start, _ = ps.interpolate(np.array([t_start]))
            f = np.asarray(
                lay.f_fun.map(k + 1)(t_fine[None, :-1], x_fine[:-1].T, u_fine[:-1].T, sol._p_all)
            ).T
            h = span * (b - a)
            x_int = x_start + 0.5 * h * (integration_matrix(k + 1) @ f)
            # the segment end: the next segment's start point (the quadrature end state)
            offs = mesh.point_offsets()
            x_fine[-1] = ps.x_points[offs[s + 1]]
            scale = 1.0 + np.max(np.abs(x_fine), axis=0)
            dyn[s] = float(np.max(np.abs(x_int - x_fine) / scale))
            # both ends included: there the (extrapolated) control polynomial is least sure
            t_chk = ps.t0 + span * (a + (b - a) * np.linspace(0.0, 1.0, 2 * k + 3))
            t_chk[-1] = np.nextafter(t_chk[-1], t_chk[0])  # this segment's own end
            viol[s] = _violation(lay, ps, t_chk, sol._p_all)
        out[lay.phase.name] = (dyn, viol)
    return out


def _violation(lay: Any, ps: Any, t: np.ndarray, p_all: np.ndarray) -> float:
    """Largest relative bound / path violation of the interpolated solution at times t."""
    x, u = ps.interpolate(t)
    ph = lay.phase
    worst = 0.0
    for vals, vars_ in ((x, ph.states), (u, ph.controls)):
        if not vars_:
            continue
        lo = np.array([v.lower for v in vars_])
        hi = np.array([v.upper for v in vars_])
        viol = np.maximum(lo - vals, 0.0) + np.maximum(vals - hi, 0.0)
        rel = viol / (1.0 + np.max(np.abs(vals), axis=0))
        worst = max(worst, float(np.max(rel)))
    if lay.c_fun is not None:
        c = np.asarray(lay.c_fun.map(t.size)(t[None, :], x.T, u.T, p_all))
        lo, hi = lay.path_bounds
        viol = np.maximum(lo[:, None] - c, 0.0) + np.maximum(c - hi[:, None], 0.0)
        worst = max(worst, float(np.max(np.where(np.isfinite(viol), viol, 0.0))))
    return worst


def refine_mesh(
    mesh: Mesh, errors: np.ndarray, opts: RefineOptions, split: np.ndarray | None = None
) -> Mesh:
    """The next mesh of the ph rule (see module docstring); ``mesh`` itself when all pass.

    ``split`` (one flag per segment) asks for h refinement of a failing segment whatever
    its order: :func:`solve` sets it where the estimate is a constraint broken between
    nodes, which a higher order does not mend.
    """
    fr: list[float] = [mesh.fractions[0]]
    orders: list[int] = []
    for s, k in enumerate(mesh.orders):
        a, b = mesh.fractions[s], mesh.fractions[s + 1]
        e = errors[s]
        if e <= opts.tol:
            fr.append(b)
            orders.append(k)
            continue
        p = max(1, math.ceil(math.log(e / opts.tol) / math.log(max(k, 2))))
        if k + p <= opts.max_order and not (split is not None and split[s]):
            fr.append(b)
            orders.append(k + p)
        else:
            n_split = max(2, math.ceil((k + p) / opts.min_order))
            fr.extend(np.linspace(a, b, n_split + 1)[1:])
            orders.extend([opts.min_order] * n_split)
    return Mesh(tuple(fr), tuple(orders))


def _within(errors: dict[str, np.ndarray], refine: RefineOptions, factor: float) -> bool:
    """Whether every phase's error estimate is at most ``factor`` times its tolerance."""
    return all(
        float(np.max(e, initial=0.0)) <= factor * refine.tol_of(n) for n, e in errors.items()
    )


def solve(
    problem: Problem,
    solver: str = "ipopt",
    options: dict[str, Any] | None = None,
    *,
    refine: RefineOptions | None = None,
    guess: Solution | None = None,
    expand: bool = True,
    callback: Callable[[int, Solution, dict[str, np.ndarray]], None] | None = None,
    until: Callable[[Solution], bool] | None = None,
    deadline: float | None = None,
) -> Solution:
    """Transcribe and solve ``problem``; with ``refine``, iterate the hp mesh refinement.

    Parameters
    ----------
    problem : Problem
    solver : {"ipopt", "sqp"}
    options : dict, optional
        Solver plugin options, passed through.
    refine : RefineOptions, optional
        Refine each phase's mesh until every segment's error estimate is below ``tol``.
    guess : Solution, optional
        Start point (interpolated); otherwise each phase's own guess.
    callback : callable, optional
        ``callback(iteration, solution, errors)`` after each mesh iteration (progress).
    until : callable, optional
        ``until(solution) -> bool``: stop refining as soon as it is true for a successful
        solve (an acceptance test such as a dense-grid verification);
        ``stats["accepted"]`` records it. A mesh within the tolerance that ``until``
        rejects is refined on against a power of ten below the tolerance that some
        segment's estimate exceeds, while mesh iterations and nodes last.
    deadline : float, optional
        A :func:`time.perf_counter` instant (a caller's budget over several solves): each
        solve's wall-clock option is capped to the time left
        (:func:`~gpmform.ocp.solvers.capped_wall_time`; a shorter one in ``options``
        stays), and no mesh starts after it. The first mesh is always solved (at once
        stopped if no time is left), so that there is a point to return. A refined mesh's
        solve that the deadline cuts short is not returned: the previous mesh's solution
        is (the phases keep its mesh).

    Returns
    -------
    Solution
        ``stats["refinement"]`` lists each mesh iteration (a solve cut by ``deadline``
        too); ``stats["mesh_converged"]`` says whether the tolerance was met;
        ``stats["refinement_stop"]`` why refinement ended ("tolerance", "accepted",
        "solver failure", "deadline", or "limit") and ``stats["refinement_limit"]``
        which limit ("max_iterations", "max_nodes", or "unchanged": no segment left to
        refine; else None); ``stats["deadline_reached"]`` whether ``deadline`` ended a
        solve or the refinement (also without ``refine``); ``stats["max_error"]`` is the
        estimate of the returned solution. A successful NLP solve on a mesh whose
        estimate exceeds the tolerance (refinement stopped by a limit or the deadline;
        ``max_iterations=0`` only checks) keeps ``success`` but its status is
        ``"<solver status>/Mesh_Tolerance_Not_Met"``, and a :class:`MeshToleranceWarning`
        names the phases (not when ``until`` accepted it).
    """
    history: list[dict[str, Any]] = []
    total_build = total_solve = 0.0
    meshes = {ph.name: ph.mesh for ph in problem.phases}
    kept = dict(meshes)  # the meshes of ``sol``, the solution returned
    sol: Solution | None = None
    n_iter = 0 if refine is None else refine.max_iterations
    converged = accepted = reached = False
    tighten = 1.0  # the tolerance's factor, below 1 once ``until`` rejected a mesh within it
    stop = "limit"  # why refinement ended: tolerance, accepted, solver failure, deadline, limit
    limit: str | None = None  # which limit: max_iterations, max_nodes, unchanged
    errors: dict[str, np.ndarray] = {}
    t_wall = time.perf_counter()
    spec = REGISTRY.resolve(solver, options)
    try:
        for it in range(n_iter + 1):
            left = None if deadline is None else deadline - time.perf_counter()
            if sol is not None and left is not None and left <= 0.0:
                stop, reached = "deadline", True  # no new mesh after the deadline
                break
            for ph in problem.phases:
                ph.mesh = meshes[ph.name]
            opts = dict(options or {})
            if sol is not None and refine is not None and spec.restart is not None:
                restart = refine.restart_options
                opts = merge(opts, spec.restart if restart is None else restart)
            capped = False
            if left is not None:
                opts, capped = capped_wall_time(solver, opts, left)
            tr = Transcription(problem, solver, opts, expand=expand)
            new = tr.solve(guess=guess if sol is None else sol)
            total_build += new.stats["build_time_s"]
            total_solve += new.stats["solve_time_s"]
            parts = _error_parts(new)
            errs = _combined(parts)
            max_err = max((float(np.max(e)) for e in errs.values()), default=0.0)
            history.append(
                {
                    "iteration": it,
                    "nodes": new.stats["nodes"],
                    "segments": sum(m.n_segments for m in meshes.values()),
                    "max_error": max_err,
                    "status": new.status,
                    "iterations": new.stats["iterations"],
                    "objective": new.objective,
                    "solve_time_s": new.stats["solve_time_s"],
                }
            )
            if callback is not None:
                callback(it, new, errs)
            if capped and new.status == WALL_TIME_STATUS:  # the deadline cut this solve
                stop, reached = "deadline", True
                if sol is None:  # the first mesh: its last iterate is all there is
                    sol, errors, kept = new, errs, dict(meshes)
                break
            sol, errors, kept = new, errs, dict(meshes)
            if refine is None:
                break
            converged = _within(errors, refine, 1.0)
            if not sol.success:  # refining a failed solve only hides the failure
                stop = "solver failure"
                break
            if converged and until is None:
                stop = "tolerance"
                break
            if until is not None and until(sol):
                accepted, stop = True, "accepted"
                break
            if it == n_iter:  # out of mesh iterations: keep the mesh just solved on
                limit = "max_iterations"
                break
            while tighten > 1e-6 and _within(errors, refine, tighten):
                # the acceptance test rejects a mesh within the tolerance (a dense-grid
                # residual just over its limit): refine on against a tolerance some
                # segment's estimate exceeds, a power of ten below the user's
                tighten *= 0.1
            # a constraint broken between nodes (a kink where it becomes active) is split;
            # raising the order only moves the overshoot (seed: roll-rate bound at 0.1 s)
            finer = {
                n: refine_mesh(
                    meshes[n],
                    errors[n],
                    replace(refine, tol=tighten * refine.tol_of(n)),
                    split=parts[n][1] > parts[n][0],
                )
                for n in meshes
            }
            if sum(m.n_nodes for m in finer.values()) > refine.max_nodes:
                limit = "max_nodes"
                break
            if all(finer[n] == meshes[n] for n in meshes):  # nothing left to refine
                limit = "unchanged"
                break
            meshes = finer
    finally:
        # leave each phase's mesh as the one of the solution returned
        for ph in problem.phases:
            ph.mesh = kept[ph.name]
    assert sol is not None
    if refine is not None and sol.success and not converged and not accepted:
        _flag_mesh_error(sol, errors, refine)
    stopped = stop if refine is not None else None
    sol.stats.update(
        refinement=history,
        mesh_converged=converged if refine is not None else None,
        accepted=accepted,
        refinement_stop=stopped,
        refinement_limit=limit if stopped == "limit" else None,
        deadline_reached=reached,
        max_error=max((float(np.max(e)) for e in errors.values()), default=0.0),
        total_build_time_s=total_build,
        total_solve_time_s=total_solve,
        wall_time_s=time.perf_counter() - t_wall,
    )
    return sol


def _flag_mesh_error(sol: Solution, errors: dict[str, np.ndarray], refine: RefineOptions) -> None:
    """Mark a successful solve whose error estimate exceeds the tolerance, and warn."""
    over = {
        n: float(np.max(e, initial=0.0))
        for n, e in errors.items()
        if float(np.max(e, initial=0.0)) > refine.tol_of(n)
    }
    sol.status = f"{sol.status}/{MESH_NOT_CONVERGED}"
    sol.stats["status"] = sol.status
    sol.stats["mesh_error_over_tol"] = over
    what = ", ".join(f"{n} {e:.1e} > {refine.tol_of(n):.1e}" for n, e in over.items())
    warnings.warn(
        f"the NLP converged, but the mesh error estimate exceeds the tolerance ({what}); "
        "refine further (RefineOptions.max_iterations, max_nodes, a later deadline) or "
        "loosen the tolerance",
        MeshToleranceWarning,
        stacklevel=3,
    )
