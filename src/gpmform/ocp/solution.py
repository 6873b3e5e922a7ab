"""Solutions: node values, interpolation, costate estimates, Hamiltonian, export.

Costates come from the NLP multipliers by the Gauss pseudospectral covector mapping
(Benson et al. 2006, Theorem 1, in CasADi's sign convention ``L = f + lam_g' g``): with
``Lambda_k`` the multiplier of the collocation row at node k of a segment, ``w_k`` its Gauss
weight and ``Lambda_F`` the multiplier of that segment's quadrature (terminal) row,

* ``lambda(t_k) = -(Lambda_k / w_k + Lambda_F)`` at the nodes,
* ``lambda(t_f) = -Lambda_F`` of the last segment,
* ``lambda(t_0) = -(Lambda_F - sum_k D[k, 0] Lambda_k)`` of the first segment.
"""

from __future__ import annotations

import copy
import csv
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from .layout import fixed
from .nodes import (
    differentiation_matrix,
    lagrange_matrix,
    lg_nodes,
    point_differentiation_matrix,
    support_points,
)

if TYPE_CHECKING:
    from .layout import PhaseLayout, Transcribed
    from .mesh import Mesh

__all__ = ["Solution", "PhaseSolution", "Simulation", "join_phases"]


@dataclass
class Simulation:
    """One phase integrated under the solution's interpolated controls.

    Attributes
    ----------
    t : ndarray, shape (m,)
    x : ndarray, shape (m, nx)
        The integrated states (from the collocated state at the phase start).
    x_collocated : ndarray, shape (m, nx)
        The solution's state polynomials at the same times.
    deviation : ndarray, shape (nx,)
        ``max_t |x - x_collocated|`` per state.
    success : bool
        SciPy's ``solve_ivp`` reached the phase end.
    message : str
    """

    phase: str
    state_names: tuple[str, ...]
    t: np.ndarray
    x: np.ndarray
    x_collocated: np.ndarray
    deviation: np.ndarray
    success: bool
    message: str

    @property
    def max_deviation(self) -> float:
        return float(np.max(self.deviation, initial=0.0))


@dataclass
class PhaseSolution:
    """One phase of a solution. Arrays are (samples, variables); times in the problem's unit.

    Attributes
    ----------
    t_points : ndarray, shape (P,)   times of the state support points (segment starts, nodes, end)
    x_points : ndarray, shape (P, nx)
    t_nodes : ndarray, shape (N,)    times of the LG collocation nodes
    x_nodes : ndarray, shape (N, nx)
    u_nodes : ndarray, shape (N, nu)
    costate_nodes : ndarray, shape (N, nx)
    costate_t0, costate_tf : ndarray, shape (nx,)
    hamiltonian_nodes : ndarray, shape (N,)
    quadrature_weights : ndarray, shape (N,)
        Gauss weights in time: ``sum(w * g(t_nodes))`` is the quadrature of g over the phase.
    """

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    mesh: Mesh
    t0: float
    tf: float
    t_points: np.ndarray
    x_points: np.ndarray
    t_nodes: np.ndarray
    x_nodes: np.ndarray
    u_nodes: np.ndarray
    costate_nodes: np.ndarray
    costate_t0: np.ndarray
    costate_tf: np.ndarray
    hamiltonian_nodes: np.ndarray
    quadrature_weights: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _seg_cache: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ access
    def state(self, name: str) -> np.ndarray:
        """State ``name`` at the support points, shape (P,)."""
        return self.x_points[:, self._idx(self.state_names, name)]

    def control(self, name: str) -> np.ndarray:
        """Control ``name`` at the nodes, shape (N,)."""
        return self.u_nodes[:, self._idx(self.control_names, name)]

    @staticmethod
    def _idx(names: tuple[str, ...], name: str) -> int:
        try:
            return names.index(name)
        except ValueError:
            raise KeyError(f"no variable {name!r}; known: {list(names)}") from None

    @property
    def final_state(self) -> np.ndarray:
        last: np.ndarray = self.x_points[-1]
        return last

    # ------------------------------------------------------------------ interpolation
    @overload
    def interpolate(
        self, t: np.ndarray, *, derivative: Literal[False] = False
    ) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def interpolate(
        self, t: np.ndarray, *, derivative: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def interpolate(
        self, t: np.ndarray, *, derivative: bool = False
    ) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
        """States and controls at arbitrary times by Lagrange interpolation within segments.

        The state of segment s is the degree-K polynomial through its start and its K nodes;
        the control is the degree-(K-1) polynomial through the K nodes.

        Parameters
        ----------
        t : ndarray, shape (m,)
            Times in [t0, tf].
        derivative : bool
            Also return dx/dt of the state polynomial.

        Returns
        -------
        x : ndarray, shape (m, nx)
        u : ndarray, shape (m, nu)
        xdot : ndarray, shape (m, nx), only with ``derivative=True``
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = self.tf - self.t0
        frac = (t - self.t0) / span
        seg = self.mesh.segment_of(frac)
        nx, nu = self.x_points.shape[1], self.u_nodes.shape[1]
        x = np.empty((t.size, nx))
        u = np.empty((t.size, nu))
        xd = np.empty((t.size, nx)) if derivative else None
        offs, noffs = self.mesh.point_offsets(), self.mesh.node_offsets()
        for s in np.unique(seg):
            sel = seg == s
            k = self.mesh.orders[s]
            a, b = self.mesh.fractions[s], self.mesh.fractions[s + 1]
            tau = 2.0 * (frac[sel] - a) / (b - a) - 1.0
            xs = self.x_points[offs[s] : offs[s] + k + 1]
            lx = lagrange_matrix(support_points(k), tau)
            x[sel] = lx @ xs
            if nu:
                u[sel] = (
                    lagrange_matrix(lg_nodes(k)[0], tau) @ self.u_nodes[noffs[s] : noffs[s] + k]
                )
            if xd is not None:
                dfull = point_differentiation_matrix(support_points(k))
                xd[sel] = (lx @ (dfull @ xs)) * (2.0 / ((b - a) * span))
        if xd is not None:
            return x, u, xd
        return x, u

    def control_rate(self, t: np.ndarray) -> np.ndarray:
        """du/dt of the control polynomial of the segment each time falls in, (m, nu).

        Within a segment the control is the degree-(K-1) polynomial through its K nodes;
        at a segment boundary the next segment's polynomial is used (controls may jump
        there, so no derivative across it is meant).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = self.tf - self.t0
        frac = (t - self.t0) / span
        seg = self.mesh.segment_of(frac)
        nu = self.u_nodes.shape[1]
        ud = np.zeros((t.size, nu))
        noffs = self.mesh.node_offsets()
        for s in np.unique(seg):
            sel = seg == s
            k = self.mesh.orders[s]
            a, b = self.mesh.fractions[s], self.mesh.fractions[s + 1]
            tau = 2.0 * (frac[sel] - a) / (b - a) - 1.0
            nodes = lg_nodes(k)[0]
            d = point_differentiation_matrix(nodes)  # derivative at the nodes
            us = self.u_nodes[noffs[s] : noffs[s] + k]
            ud[sel] = (lagrange_matrix(nodes, tau) @ (d @ us)) * (2.0 / ((b - a) * span))
        return ud

    # ------------------------------------------------------------------ export
    def to_arrays(self) -> dict[str, np.ndarray]:
        """All node data as plain arrays (a dict of name -> ndarray)."""
        return {
            "t_points": self.t_points.copy(),
            "x_points": self.x_points.copy(),
            "t_nodes": self.t_nodes.copy(),
            "x_nodes": self.x_nodes.copy(),
            "u_nodes": self.u_nodes.copy(),
            "costate_nodes": self.costate_nodes.copy(),
            "costate_t0": self.costate_t0.copy(),
            "costate_tf": self.costate_tf.copy(),
            "hamiltonian_nodes": self.hamiltonian_nodes.copy(),
        }

    def table(self) -> dict[str, np.ndarray]:
        """A tidy table (one row per LG node): columns t, states, controls, costates, H."""
        cols: dict[str, np.ndarray] = {"t": self.t_nodes.copy()}
        for j, n in enumerate(self.state_names):
            cols[n] = self.x_nodes[:, j].copy()
        for j, n in enumerate(self.control_names):
            cols[n] = self.u_nodes[:, j].copy()
        for j, n in enumerate(self.state_names):
            cols[f"lambda_{n}"] = self.costate_nodes[:, j].copy()
        cols["hamiltonian"] = self.hamiltonian_nodes.copy()
        return cols


def join_phases(parts: list[PhaseSolution], name: str | None = None) -> PhaseSolution:
    """Consecutive phases with the same states and controls as one phase over their joined
    span: their segments in time order, the junction kept as a segment boundary.

    Each phase's end point is dropped for the next phase's start (the support point a
    state-continuity linkage makes equal to it, to the solver's tolerance), so the joined
    states are the phases' polynomials and the controls jump only at segment boundaries,
    as within a phase. Costates and the Hamiltonian are the phases' own, concatenated.
    """
    if not parts:
        raise ValueError("join_phases: no phases")
    first, last = parts[0], parts[-1]
    if len(parts) == 1:
        return first
    for a, b in zip(parts[:-1], parts[1:], strict=True):
        if (a.state_names, a.control_names) != (b.state_names, b.control_names):
            raise ValueError(f"join_phases: {a.name!r} and {b.name!r} differ in their variables")
        if not math.isclose(a.tf, b.t0, rel_tol=0.0, abs_tol=1e-9 * max(1.0, abs(a.tf))):
            raise ValueError(f"join_phases: {a.name!r} ends at {a.tf}, {b.name!r} starts at {b.t0}")
    from .mesh import Mesh

    t0, tf = first.t0, last.tf
    fr: list[float] = [0.0]
    orders: list[int] = []
    for ps in parts:
        f = np.asarray(ps.mesh.fractions, dtype=float)
        fr.extend((ps.t0 + f[1:] * (ps.tf - ps.t0) - t0) / (tf - t0))
        orders.extend(ps.mesh.orders)
    fr[-1] = 1.0

    def cat(attr: str) -> np.ndarray:
        return np.concatenate([getattr(ps, attr) for ps in parts])

    return PhaseSolution(
        name=name or "+".join(ps.name for ps in parts),
        state_names=first.state_names,
        control_names=first.control_names,
        mesh=Mesh(tuple(fr), tuple(orders)),
        t0=t0,
        tf=tf,
        t_points=np.concatenate([*(ps.t_points[:-1] for ps in parts), last.t_points[-1:]]),
        x_points=np.concatenate([*(ps.x_points[:-1] for ps in parts), last.x_points[-1:]]),
        t_nodes=cat("t_nodes"),
        x_nodes=cat("x_nodes"),
        u_nodes=cat("u_nodes"),
        costate_nodes=cat("costate_nodes"),
        costate_t0=first.costate_t0,
        costate_tf=last.costate_tf,
        hamiltonian_nodes=cat("hamiltonian_nodes"),
        quadrature_weights=cat("quadrature_weights"),
    )


class Solution:
    """The result of :meth:`Transcription.solve`: phases, objective, status and statistics.

    ``stats`` holds ``status``, ``success``, ``iterations``, ``objective``,
    ``constraint_violation`` (largest violation, in constraint units), ``build_time_s``,
    ``compiled`` (the node functions ran as compiled C, :mod:`gpmform.ocp.compiled`),
    ``solve_time_s``, ``n_variables``, ``n_constraints``, ``nodes`` and, after mesh
    refinement, ``refinement`` (one entry per mesh iteration).

    A failed solve (``success`` False) holds the solver's last iterate, labelled as such:
    ``stats["last_iterate"]`` is True, ``objective`` (and ``stats["objective"]``) is NaN,
    and the objective at that point is only in ``stats["last_objective"]``. The phases
    still hold the last iterate's values, for diagnosis; they are not a solution.
    """

    def __init__(
        self,
        tr: Transcribed,
        z: np.ndarray,
        lam_x: np.ndarray,
        lam_g: np.ndarray,
        constants: np.ndarray,
        stats: dict[str, Any],
    ):
        #: None once retimed (:meth:`retimed`): the copy cannot warm-start or simulate
        self._transcription: Transcribed | None = tr
        # the rows this point belongs to, and the objective scale of the solve that found
        # it (a later solve of the same transcription may rescale the objective)
        self._rows = tr
        self._objective_scale = float(getattr(tr, "objective_scale", 1.0))
        self._z_scaled = z
        self._lam_x = lam_x
        self._lam_g = lam_g
        self._constants = constants
        self.stats = stats
        self.status: str = stats["status"]
        self.success: bool = bool(stats["success"])
        if not self.success and not stats.get("last_iterate"):
            # a failed solve's objective is a last iterate's, never a result
            stats["last_objective"] = stats["objective"]
            stats["objective"] = float("nan")
        stats["last_iterate"] = not self.success
        self.objective: float = stats["objective"]
        self.parameters = {
            v.name: float(z[tr.p_slice.start + i] * tr.p_ref[i])
            for i, v in enumerate(tr.problem.parameters)
        }
        p_all = np.concatenate((np.array(list(self.parameters.values())), constants))
        self._p_all = p_all
        self.phases: dict[str, PhaseSolution] = {}
        for lay in tr.layouts:
            self.phases[lay.phase.name] = _phase_solution(tr, lay, z, lam_g, p_all)

    def retimed(self, offset: float, factor: float) -> Solution:
        """This solution on another clock, ``t' = offset + factor * t`` (factor > 0).

        For a problem written on a scaled clock (``dx/dtau = factor * f``, cost
        ``factor * L``; :func:`gpmform.formation.build_transformed` with ``replan``), the
        copy is the solution in physical time: interpolated derivatives, quadrature
        weights and the Hamiltonian follow the new clock; states, controls and costates
        are unchanged. It cannot warm-start its transcription (its times differ).
        """
        if not factor > 0:
            raise ValueError(f"factor must be > 0 (got {factor})")
        out = copy.copy(self)
        out._transcription = None
        out.phases = {
            n: replace(
                ps,
                t0=offset + factor * ps.t0,
                tf=offset + factor * ps.tf,
                t_points=offset + factor * ps.t_points,
                t_nodes=offset + factor * ps.t_nodes,
                hamiltonian_nodes=ps.hamiltonian_nodes / factor,
                quadrature_weights=factor * ps.quadrature_weights,
                _seg_cache={},
            )
            for n, ps in self.phases.items()
        }
        return out

    def violations(self) -> list[dict[str, Any]]:
        """The largest violation of each named group of rows at this solution's point
        (:meth:`Transcription.row_violations`), largest first, with ``time``: the time of
        the node where it is largest (None for rows not at one node)."""
        out = self._rows.row_violations(self._z_scaled, self._constants)
        for v in out:
            ph = self.phases.get(v["phase"]) if v["phase"] is not None else None
            v["time"] = None if ph is None or v["node"] is None else float(ph.t_nodes[v["node"]])
        return out

    def path_constraint(self, name: str, phase: str | None = None) -> dict[str, np.ndarray]:
        """Path constraint ``name`` at the nodes of this solution: ``value`` (N, m), its
        ``lower`` and ``upper`` bounds (m,) and the NLP's ``multiplier`` (N, m), > 0 where
        the upper bound is active (:meth:`Transcription.path_rows`). Row m of a vector
        constraint is its m-th component."""
        ph = self.phase(phase).name
        return self._rows.path_rows(
            self._z_scaled, self._constants, self._lam_g, ph, name, self._objective_scale
        )

    def phase(self, name: str | None = None) -> PhaseSolution:
        """A phase by name (the only phase when ``name`` is None)."""
        if name is None:
            if len(self.phases) != 1:
                raise KeyError(f"several phases; name one of {list(self.phases)}")
            return next(iter(self.phases.values()))
        try:
            return self.phases[name]
        except KeyError:
            raise KeyError(f"no phase {name!r}; known: {list(self.phases)}") from None

    @property
    def final_time(self) -> float:
        return list(self.phases.values())[-1].tf

    def simulate(
        self,
        *,
        method: str = "DOP853",
        rtol: float = 1e-10,
        atol: float = 1e-10,
        samples: int = 201,
    ) -> dict[str, Simulation]:
        """Integrate every phase's dynamics under its interpolated controls (SciPy).

        Each phase starts from its collocated initial state; the controls are the
        solution's control polynomials (:meth:`PhaseSolution.interpolate`), evaluated
        in the segment the integrator is in. The deviation from the collocated states
        measures how far the discrete solution is from a trajectory the system can fly
        with those controls.

        Parameters
        ----------
        method : str
            A ``scipy.integrate.solve_ivp`` method ("DOP853", "RK45", "Radau", "LSODA", ...).
        rtol, atol : float
            The integrator's tolerances.
        samples : int
            Output times per phase (equispaced, both ends included).

        Returns
        -------
        dict
            Phase name -> :class:`Simulation`.
        """
        from scipy.integrate import solve_ivp

        tr = self._transcription
        if tr is None:
            raise ValueError("this solution was retimed; simulate the original solution")
        out: dict[str, Simulation] = {}
        for lay in tr.layouts:
            ps = self.phases[lay.phase.name]
            rhs = _controlled_rhs(ps, lay.f_fun, self._p_all)

            t_eval = np.linspace(ps.t0, ps.tf, samples)
            res = solve_ivp(
                rhs,
                (ps.t0, ps.tf),
                ps.x_points[0],
                method=method,
                t_eval=t_eval,
                rtol=rtol,
                atol=atol,
            )
            x_sim = res.y.T
            x_col, _ = ps.interpolate(res.t)
            dev = (
                np.max(np.abs(x_sim - x_col), axis=0)
                if res.t.size
                else np.full(ps.x_points.shape[1], np.inf)
            )
            out[ps.name] = Simulation(
                ps.name,
                ps.state_names,
                res.t,
                x_sim,
                x_col,
                dev,
                bool(res.success),
                str(res.message),
            )
        return out

    def to_arrays(self) -> dict[str, dict[str, np.ndarray]]:
        return {n: p.to_arrays() for n, p in self.phases.items()}

    def table(self) -> dict[str, np.ndarray]:
        """All phases' node tables stacked, with a ``phase`` column."""
        tabs = [(n, p.table()) for n, p in self.phases.items()]
        keys: list[str] = ["phase"]
        for _, tab in tabs:
            keys.extend(k for k in tab if k not in keys)
        out: dict[str, list[Any]] = {k: [] for k in keys}
        for n, tab in tabs:
            m = len(tab["t"])
            out["phase"].extend([n] * m)
            for k in keys[1:]:
                out[k].extend(tab[k] if k in tab else [np.nan] * m)
        return {k: np.asarray(v) for k, v in out.items()}

    def to_csv(self, path: str) -> None:
        tab = self.table()
        keys = list(tab)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            for i in range(len(tab["t"])):
                w.writerow([tab[k][i] for k in keys])

    def __repr__(self) -> str:
        s = self.stats
        return (
            f"Solution(status={self.status!r}, objective={self.objective:.10g}, "
            f"iterations={s.get('iterations')}, nodes={s.get('nodes')}, "
            f"solve_time_s={s.get('solve_time_s', float('nan')):.3f})"
        )


def _controlled_rhs(ps: PhaseSolution, f_fun: Any, p_all: np.ndarray) -> Any:
    """``dx/dt = f(t, x, u(t), p)`` with the phase's interpolated controls ``u(t)``."""

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        _, u = ps.interpolate(np.array([min(max(t, ps.t0), ps.tf)]))
        return np.asarray(f_fun(t, x, u[0], p_all)).ravel()

    return rhs


def _phase_solution(
    tr: Transcribed, lay: PhaseLayout, z: np.ndarray, lam_g: np.ndarray, p_all: np.ndarray
) -> PhaseSolution:
    ph = lay.phase
    nx, nu, n, npts = lay.nx, lay.nu, lay.n_nodes, lay.n_points
    xp = z[lay.x_slice].reshape(npts, nx) * lay.x_ref
    un = z[lay.u_slice].reshape(n, nu) * lay.u_ref if nu else np.zeros((n, 0))
    t0 = z[lay.t0_index] * lay.t0_ref if lay.t0_index is not None else fixed(ph.t0)
    tf = z[lay.tf_index] * lay.tf_ref if lay.tf_index is not None else fixed(ph.tf)
    tp, tn = lay.times(t0, tf)
    xn = xp[lay.node_points]

    c = tr.objective_scale
    lam_def = (lam_g[lay.defect_rows] / (tr.g_scale[lay.defect_rows] * c)).reshape(n, nx)
    lam_quad = (lam_g[lay.quad_rows] / (tr.g_scale[lay.quad_rows] * c)).reshape(-1, nx)
    mesh = lay.mesh
    noffs = mesh.node_offsets()
    lam_nodes = np.empty((n, nx))
    lam_t0 = np.zeros(nx)
    for s, k in enumerate(mesh.orders):
        w = lg_nodes(k)[1]
        blk = lam_def[noffs[s] : noffs[s] + k]
        lam_nodes[noffs[s] : noffs[s] + k] = -(blk / w[:, None] + lam_quad[s])
        if s == 0:
            d0 = differentiation_matrix(k)[:, 0]
            lam_t0 = -(lam_quad[0] - d0 @ blk)
    lam_tf = -lam_quad[-1]

    fvals = np.asarray(lay.f_fun.map(n)(tn[None, :], xn.T, un.T, p_all)).T
    ham = np.einsum("ij,ij->i", lam_nodes, fvals)
    if lay.l_fun is not None:
        ham = ham + np.asarray(lay.l_fun.map(n)(tn[None, :], xn.T, un.T, p_all)).ravel()
    return PhaseSolution(
        name=ph.name,
        state_names=ph.state_names,
        control_names=ph.control_names,
        mesh=mesh,
        t0=float(t0),
        tf=float(tf),
        t_points=tp,
        x_points=xp,
        t_nodes=tn,
        x_nodes=xn,
        u_nodes=un,
        costate_nodes=lam_nodes,
        costate_t0=lam_t0,
        costate_tf=lam_tf,
        hamiltonian_nodes=ham,
        quadrature_weights=(tf - t0) * lay.quad_weights,
    )
