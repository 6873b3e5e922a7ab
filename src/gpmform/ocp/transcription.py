"""Legendre-Gauss (Gauss pseudospectral) transcription of a :class:`Problem` into a CasADi NLP.

For each phase and each mesh segment s with K LG nodes on ``[t_s, t_{s+1}]``
(``h_s = t_{s+1} - t_s``), the unknowns are the state at the segment start and at the K
nodes, and the control at the K nodes. The constraints are (Benson et al. 2006; Garg et
al. 2011 for the multi-interval form)

* collocation:  ``sum_i D[k, i] X_i - (h_s / 2) f(t_k, X_k, U_k, p) = 0``, k = 1..K;
* quadrature:   ``X_{s+1,0} - X_{s,0} - (h_s / 2) sum_k w_k f_k = 0`` — the terminal state
  of each segment, which is also the next segment's start (states are continuous);
* path:         ``c_lo <= c(t_k, X_k, U_k, p) <= c_hi`` at the nodes;
* events and linkages on ``(t0, x(t0), tf, x(tf))``.

The cost is ``sum_phases [ Phi + sum_s (h_s / 2) sum_k w_k g(t_k, X_k, U_k, p) ]``.

The dynamics, running cost and path constraints are each one ``casadi.Function`` of a single
node, evaluated over all nodes with ``Function.map``. Variables are scaled by their
reference (``Variable.ref``), collocation and quadrature rows by the state reference, path
rows by their bounds (or a given scale).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from .layout import PhaseLayout, Rows, fixed, layout_variables
from .nodes import differentiation_matrix, lagrange_matrix, lg_nodes
from .problem import Endpoint, Free, Phase, PhaseEnds, Problem, ProblemError, Vars
from .solution import Solution
from .solvers import REGISTRY, SolverError, make_solver, read_stats
from .structure import Block, structured_derivatives, to_dm

__all__ = ["COMPILE_MIN_VARIABLES", "Transcription", "PhaseLayout"]

#: ``compile="auto"`` compiles NLPs with at least this many unknowns: compiling costs about
#: a second, once per machine and problem structure (then the library is cached), which
#: NLPs of thousands of unknowns win back in their solves and the small examples do not.
COMPILE_MIN_VARIABLES = 2000


def _column(value: Any, n: int, what: str) -> Any:
    """A user's return value as an (n x 1) CasADi column."""
    if isinstance(value, dict):
        raise ProblemError(f"{what}: return a sequence here, not a dict")
    if isinstance(value, list | tuple):
        value = ca.vertcat(*value)
    col = ca.vec(value) if hasattr(value, "shape") else ca.vertcat(value)
    if col.shape[0] != n:
        raise ProblemError(f"{what} returned {col.shape[0]} values, expected {n}")
    return col


def _ref_of_bounds(lo: np.ndarray, hi: np.ndarray, given: np.ndarray | None) -> np.ndarray:
    if given is not None:
        out = np.broadcast_to(given, lo.shape).astype(float)
        if np.any(out <= 0):
            raise ProblemError("constraint scale must be > 0")
        return out
    mags = np.where(np.isfinite(lo), np.abs(lo), 0.0)
    mags = np.maximum(mags, np.where(np.isfinite(hi), np.abs(hi), 0.0))
    return np.where(mags > 0, mags, 1.0)


@dataclass
class _PhaseSymbols:
    """One phase's symbols while its rows are written: MX in the NLP's unknowns (physical
    units unless noted), and the SX arguments of its per-node functions."""

    xt: Any  # scaled states at the support points, (nx, P)
    X: Any  # states at the support points, (nx, P)
    U: Any  # controls at the nodes, (nu, N)
    t0: Any
    tf: Any
    X_nodes: Any  # states at the nodes, (nx, N)
    T_nodes: Any  # times of the nodes, (1, N)
    span_row: Any  # tf - t0 per node (lifted), else the scalar
    P_nodes: Any  # parameters and constants per node (lifted), else one column
    p_all: Any  # parameters and constants, one column
    t: Any  # SX arguments of a node function (t, x, u, p)
    x: Any
    u: Any
    p: Any
    xv: Vars  # the same by name, as the user's functions take them
    uv: Vars
    pv: Vars
    lift: list[tuple[Any, np.ndarray]]  # rows tying the lifted copies to their masters, scale
    #: free globals (t0, tf - t0, the parameters) per node, (2 + n_p, N), and their masters
    #: (2 + n_p, 1); None when the phase times are fixed and there are no parameters
    globals_nodes: Any = None
    globals_master: Any = None
    constants: Any = None  # the NLP's constants, one column

    @property
    def free(self) -> bool:
        """The node functions take the free globals as inputs (:func:`_with_globals`)."""
        return self.globals_nodes is not None

    def node_function(self, name: str, expr: Any) -> ca.Function:
        """``expr`` of one node as a function ``(t, x, u, p)``."""
        return ca.Function(name, [self.t, self.x, self.u, self.p], [expr])


def _with_globals(fun: ca.Function, n_p: int, scaled: bool) -> ca.Function:
    """``fun(t, x, u, p)`` of a phase with free times or parameters as a node function
    ``(sigma, [x; t0; h; p_opt], u, c)`` of the time fraction sigma (a constant), with
    t = t0 + h sigma, h = tf - t0, p = [p_opt; c]; ``scaled``: h times ``fun``.

    The unknown globals enter the node as inputs, like its states: every row stays linear
    in the node outputs, so the structured derivatives hold for a free final time
    (``benchmarks/free_time.py``).
    """
    n_x, n_u = fun.size1_in(1), fun.size1_in(2)
    n_c = fun.size1_in(3) - n_p
    sigma = ca.SX.sym("sigma")
    xg = ca.SX.sym("xg", n_x + 2 + n_p)
    u, c = ca.SX.sym("u", n_u), ca.SX.sym("c", n_c)
    x, t0, h = xg[:n_x], xg[n_x], xg[n_x + 1]
    out = fun(t0 + h * sigma, x, u, ca.vertcat(xg[n_x + 2 :], c))
    return ca.Function(f"{fun.name()}_free", [sigma, xg, u, c], [h * out if scaled else out])


def _collocation_matrices(lay: PhaseLayout) -> tuple[sp.lil_matrix, sp.lil_matrix, sp.lil_matrix]:
    """The phase's block-diagonal differentiation matrix (N x P), the segment start-to-end
    difference (S x P) and the Gauss weights per segment (S x N)."""
    mesh, n_nodes, n_pts = lay.mesh, lay.n_nodes, lay.n_points
    D_all = sp.lil_matrix((n_nodes, n_pts))
    E = sp.lil_matrix((mesh.n_segments, n_pts))
    Wq = sp.lil_matrix((mesh.n_segments, n_nodes))
    offs, noffs = mesh.point_offsets(), mesh.node_offsets()
    for s, k in enumerate(mesh.orders):
        D_all[noffs[s] : noffs[s] + k, offs[s] : offs[s] + k + 1] = differentiation_matrix(k)
        E[s, offs[s]] = -1.0
        E[s, offs[s + 1]] = 1.0
        Wq[s, noffs[s] : noffs[s] + k] = 2.0 * lay.quad_weights[noffs[s] : noffs[s] + k]
    return D_all, E, Wq


def _segment_end_interpolation(lay: PhaseLayout) -> tuple[sp.lil_matrix, np.ndarray, np.ndarray]:
    """Per segment end (two per segment, tau = -1 then 1): the row that extrapolates the
    segment's control polynomial from the nodes, the time fraction, and the support point."""
    mesh = lay.mesh
    n_s = mesh.n_segments
    offs, noffs = mesh.point_offsets(), mesh.node_offsets()
    eu = sp.lil_matrix((2 * n_s, lay.n_nodes))
    frac = np.empty(2 * n_s)
    ends = np.empty(2 * n_s, dtype=int)
    for s, k in enumerate(mesh.orders):
        for j, tau in enumerate((-1.0, 1.0)):
            r = 2 * s + j
            ends[r] = offs[s + j]
            eu[r, noffs[s] : noffs[s] + k] = lagrange_matrix(lg_nodes(k)[0], [tau])
            frac[r] = mesh.fractions[s + j]
    return eu, frac, ends


def _path_expressions(
    ph: Phase, s: _PhaseSymbols
) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray]:
    """Each path constraint of one node (SX), and the bounds and scales of all their rows."""
    exprs, los, his, scs = [], [], [], []
    for con in ph.path:
        raw = con.fun(s.t, s.xv, s.uv, s.pv)
        e = _column(raw, _n_rows(raw), f"path constraint {con.name!r}")
        if con.lower.size not in (1, e.shape[0]):
            raise ProblemError(
                f"path constraint {con.name!r}: {e.shape[0]} rows but {con.lower.size} bounds"
            )
        lo = np.broadcast_to(con.lower, (e.shape[0],))
        hi = np.broadcast_to(con.upper, (e.shape[0],))
        exprs.append(e)
        los.append(lo)
        his.append(hi)
        scs.append(_ref_of_bounds(lo, hi, con.scale))
    return exprs, np.concatenate(los), np.concatenate(his), np.concatenate(scs)


class Transcription:
    """A problem transcribed on given meshes into one NLP, with a solver built for it.

    Building is the expensive part; :meth:`solve` can be called repeatedly with another
    guess or other constant values (``Problem.add_constant``) without rebuilding.

    Parameters
    ----------
    problem : Problem
    solver : str
        A name of :data:`gpmform.ocp.solvers.REGISTRY` (``"ipopt"``, ``"sqp"``,
        ``"sqpmethod"``).
    options : dict, optional
        Options of the solver, over its defaults (IPOPT options for ``"ipopt"``,
        :data:`gpmform.ocp.sqp.SQP_DEFAULTS` keys for ``"sqp"``, CasADi ``sqpmethod``
        options for ``"sqpmethod"``).
    expand : bool
        Where CasADi's own derivatives are used: expand the MX graph to SX before building
        them (faster evaluation, slow to build on large meshes).
    derivatives : {"auto", "structured", "casadi"}
        ``"structured"``: the NLP Jacobian and Lagrangian Hessian are assembled from
        per-node derivatives (:mod:`gpmform.ocp.structure`; fast to build and to evaluate;
        free phase times and static parameters enter each node function as inputs), and
        raises where its conditions fail.
        ``"casadi"``: CasADi's automatic differentiation of the whole NLP. ``"auto"``
        (default): structured where possible (``derivatives_reason`` says why not).
    objective_scale : float or "auto"
        Factor multiplying the objective inside the NLP; ``"auto"`` uses
        ``1 / max(1, |J(guess)|)``.
    lift : bool, optional
        Give every collocation node its own copy of the global unknowns (free t0, free tf,
        static parameters), tied to the phase's master copy by equality rows. The NLP is
        equivalent, but its Lagrangian Hessian becomes block diagonal by node instead of
        an arrowhead that couples every node through tf. Default: the solver's
        (``SolverSpec.lift``): on for ``"sqpmethod"`` (the
        eigenvalue clipping then works on small blocks and the QP stays sparse; see
        :mod:`gpmform.ocp.solvers`), off for ``"ipopt"`` (whose sparse factorisation does
        not care) and ``"sqp"`` (it shifts a large block instead of clipping it; lifted,
        the three-phase Goddard rocket stopped with a failed line search).
    compile : bool or "auto"
        Compile the per-node functions and their derivatives to C (:mod:`.compiled`;
        needs structured derivatives and a C compiler, cached per machine). ``"auto"``
        (default): when the NLP has at least :data:`COMPILE_MIN_VARIABLES` unknowns, the
        environment variable ``GPMFORM_COMPILE`` is not ``0``, and the library is cached
        or pays back its build within a few solves (:func:`.compiled.estimate`);
        ``compiled_reason`` says why not. ``True`` compiles whatever the size.
    """

    def __init__(
        self,
        problem: Problem,
        solver: str = "ipopt",
        options: dict[str, Any] | None = None,
        *,
        expand: bool = True,
        objective_scale: float | str = "auto",
        lift: bool | None = None,
        derivatives: str = "auto",
        compile: bool | str = "auto",
    ):
        t_start = time.perf_counter()
        problem.validate()
        self.problem = problem
        self.solver_name = solver
        #: the registered solver that runs (``"sqp"`` with ``engine``: the engine's)
        self.solver_spec = REGISTRY.resolve(solver, options)
        self.lift = self.solver_spec.lift if lift is None else bool(lift)
        self.layouts: list[PhaseLayout] = []
        if derivatives not in ("auto", "structured", "casadi"):
            raise ProblemError(
                f"derivatives must be 'auto', 'structured' or 'casadi' (got {derivatives!r})"
            )
        self._derivative_mode = derivatives
        if compile not in (True, False, "auto"):
            raise ProblemError(f"compile must be True, False or 'auto' (got {compile!r})")
        self._compile_mode = compile
        self._blocks: list[Block] = []
        self._first_order_fun: Any = None  # multiplier_estimate's AD fallback, built once
        self._build(objective_scale)
        self._solver = make_solver(
            solver, self._nlp, options or {}, expand=expand, derivatives=self._derivatives
        )
        self.build_time_s = time.perf_counter() - t_start

    # ------------------------------------------------------------------ building
    def _build(self, objective_scale: float | str) -> None:
        """Write the NLP: lay out the unknowns, add each phase's rows and cost, then the
        linkages and lifted copies, and hook up the derivatives.

        The order of the steps is the order of the rows and of the mapped node functions
        (:attr:`_blocks`); changing it changes the NLP that the solver iterates on.
        """
        prob = self.problem
        self.layouts, self.p_slice, self.nz = layout_variables(prob, self.lift)
        self.p_ref = np.array([v.ref for v in prob.parameters])
        self.n_const = sum(v.size for v in prob.constants.values())
        z = ca.MX.sym("z", self.nz)
        c = ca.MX.sym("c", self.n_const)
        p_opt = z[self.p_slice] * ca.DM(self.p_ref) if prob.parameters else ca.MX(0, 1)
        p_all = ca.vertcat(p_opt, c)
        p_sym = ca.SX.sym("p", p_all.shape[0])
        p_vars = _ParamVars(p_sym, prob, [v.name for v in prob.parameters])

        rows = Rows()
        objective = ca.MX(0)
        self._endpoints: dict[str, tuple[Any, Any, Any, Any]] = {}
        lift_pending: list[tuple[Any, np.ndarray]] = []
        phase_ends: dict[str, PhaseEnds] = {}
        for lay in self.layouts:
            s = self._phase_symbols(lay, z, c, p_all, p_sym, p_vars)
            lift_pending.extend(s.lift)
            self._collocation_rows(lay, s, rows)
            self._path_rows(lay, s, rows)
            if lay.phase.segment_end_checks:
                self._segment_end_rows(lay, s, rows)
            self._duration_row(lay, s, rows)
            ends = self._event_rows(lay, s, rows)
            terms = self._cost_terms(lay, s, *ends)
            if prob.objective is None:
                for term in terms:
                    objective = objective + term
            else:
                integral = terms[0] if lay.phase.lagrange is not None else None
                phase_ends[lay.phase.name] = PhaseEnds(ends[0], ends[1], integral)
        if prob.objective is not None:
            objective = objective + self._problem_objective(phase_ends)
        if prob.maximize:
            objective = -objective
        self._link_rows(rows)
        # rows tying lifted copies to their masters come last: each phase keeps its rows together
        first = rows.n
        for expr, scale in lift_pending:
            rows.add(expr, 0.0, 0.0, scale, "lift")
        self.lift_rows = slice(first, rows.n)

        done = rows.finish()
        self.lbg, self.ubg = done.lower, done.upper
        #: per row: its scale (a row times it is in the constraint's units) and its kind
        self.g_scale, self.row_kinds = done.scale, done.kinds
        self._hook_derivatives(z, c, done.g, objective, objective_scale)
        self._bounds()

    def _phase_symbols(
        self, lay: PhaseLayout, z: Any, c: Any, p_all: Any, p_sym: Any, p_vars: _ParamVars
    ) -> _PhaseSymbols:
        """A phase's unknowns as physical values: at the support points, at the nodes, and the
        per-node values of its global unknowns (the lifted copies, else the masters)."""
        ph = lay.phase
        nx, nu, n_nodes, n_pts = lay.nx, lay.nu, lay.n_nodes, lay.n_points
        xt = ca.reshape(z[lay.x_slice], nx, n_pts)
        ut = ca.reshape(z[lay.u_slice], nu, n_nodes) if nu else ca.MX(0, n_nodes)
        X = ca.mtimes(ca.diag(ca.DM(lay.x_ref)), xt)
        U = ca.mtimes(ca.diag(ca.DM(lay.u_ref)), ut) if nu else ut
        t0 = z[lay.t0_index] * lay.t0_ref if lay.t0_index is not None else ca.MX(fixed(ph.t0))
        tf = z[lay.tf_index] * lay.tf_ref if lay.tf_index is not None else ca.MX(fixed(ph.tf))
        X_nodes = X[:, lay.node_points.tolist()]
        t0_row, tf_row, P_nodes, lift = self._lifted_globals(lay, z, c, t0, tf, p_all)
        span_row = tf_row - t0_row
        ts, xs, us = ca.SX.sym("t"), ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        g_nodes = g_master = None
        if lay.t0_index is not None or lay.tf_index is not None or self.problem.parameters:
            n_p = len(self.problem.parameters)
            p_nodes = (
                P_nodes[:n_p, :]
                if P_nodes.shape[1] == n_nodes
                else ca.repmat(P_nodes[:n_p, :], 1, n_nodes)
            )
            g_nodes = ca.vertcat(
                ca.repmat(t0_row, 1, n_nodes) if t0_row.shape[1] == 1 else t0_row,
                ca.repmat(span_row, 1, n_nodes) if span_row.shape[1] == 1 else span_row,
                p_nodes,
            )
            g_master = ca.vertcat(t0, tf - t0, p_all[:n_p])
        return _PhaseSymbols(
            xt=xt,
            X=X,
            U=U,
            t0=t0,
            tf=tf,
            X_nodes=X_nodes,
            T_nodes=t0_row + span_row * ca.DM(lay.node_frac).T,
            span_row=span_row,
            P_nodes=P_nodes,
            p_all=p_all,
            t=ts,
            x=xs,
            u=us,
            p=p_sym,
            xv=Vars(xs, ph.state_names),
            uv=Vars(us, ph.control_names),
            pv=p_vars,
            lift=lift,
            globals_nodes=g_nodes,
            globals_master=g_master,
            constants=c,
        )

    def _lifted_globals(
        self, lay: PhaseLayout, z: Any, c: Any, t0: Any, tf: Any, p_all: Any
    ) -> tuple[Any, Any, Any, list[tuple[Any, np.ndarray]]]:
        """Per-node values of the phase's t0, tf and parameters (with the constants), and the
        rows tying each lifted copy to its master; without lifting, the masters, no rows."""
        if not lay.n_lift:
            return t0, tf, p_all, []
        n_nodes = lay.n_nodes
        G = ca.reshape(z[lay.lift_slice], lay.n_lift, n_nodes)
        j = 0
        if lay.t0_index is not None:
            t0, j = G[j, :] * lay.t0_ref, j + 1
        if lay.tf_index is not None:
            tf, j = G[j, :] * lay.tf_ref, j + 1
        if self.problem.parameters:
            p_nodes = ca.mtimes(ca.diag(ca.DM(self.p_ref)), G[j:, :])
            p_all = ca.vertcat(p_nodes, ca.repmat(c, 1, n_nodes))
        times = ((lay.t0_index, lay.t0_ref), (lay.tf_index, lay.tf_ref))
        refs = [ref for idx, ref in times if idx is not None] + [float(r) for r in self.p_ref]
        # copies equal their master (in scaled units: rows of the variable's scale)
        lift = [
            ((G[jj, :] - z[idx]).T, np.full(n_nodes, ref))
            for jj, (idx, ref) in enumerate(zip(self._master_indices(lay), refs, strict=True))
        ]
        return t0, tf, p_all, lift

    def _at_nodes(self, fun: Any, lay: PhaseLayout, s: _PhaseSymbols, scaled: bool = False) -> Any:
        """A node function evaluated at all collocation nodes of the phase. With free
        globals, ``scaled`` multiplies it by each node's time span (the collocation and
        cost rows then stay linear in the node outputs)."""
        if not s.free:
            return self._mapped(fun, lay.n_nodes, s.T_nodes, s.X_nodes, s.U, s.P_nodes)
        return self._call_free(fun, s, lay.node_frac, s.X_nodes, s.U, s.globals_nodes, scaled)

    def _call_free(
        self, fun: Any, s: _PhaseSymbols, frac: Any, X: Any, U: Any, G: Any, scaled: bool = False
    ) -> Any:
        """``fun`` at the time fractions ``frac`` of a phase with free globals ``G`` (one
        column per call): mapped as :func:`_with_globals`, whose time input is a constant,
        so that the NLP keeps its structured derivatives (:mod:`.structure`)."""
        wrapped = _with_globals(fun, G.shape[0] - 2, scaled)
        frac_row = ca.DM(np.asarray(frac, dtype=float)).T
        return self._mapped(wrapped, X.shape[1], frac_row, ca.vertcat(X, G), U, s.constants)

    def _collocation_rows(self, lay: PhaseLayout, s: _PhaseSymbols, rows: Rows) -> None:
        """The dynamics at the nodes, then the collocation rows (nx per node) and the
        quadrature rows (nx per segment), both scaled by the state reference."""
        ph, nx, n_nodes = lay.phase, lay.nx, lay.n_nodes
        assert ph.dynamics is not None  # Phase.validate() requires it
        fdyn = ph.dynamics(s.t, s.xv, s.uv, s.pv)
        if isinstance(fdyn, dict):
            missing = set(ph.state_names) - set(fdyn)
            if missing:
                raise ProblemError(f"phase {ph.name!r} dynamics: no derivative for {missing}")
            fdyn = [fdyn[n] for n in ph.state_names]
        f_fun = s.node_function(f"f_{ph.name}", _column(fdyn, nx, f"phase {ph.name!r} dynamics"))
        F = self._at_nodes(f_fun, lay, s, scaled=True)
        lay.f_fun = f_fun

        D_all, E, Wq = _collocation_matrices(lay)
        dsig = np.repeat(np.diff(lay.mesh.fractions), lay.mesh.orders)
        F_scaled = ca.mtimes(ca.diag(ca.DM(1.0 / lay.x_ref)), F)
        # free times: F is already the span times f (each node's own copy, if lifted)
        half_span = 0.5 if s.free else 0.5 * (s.tf - s.t0)
        defect = ca.mtimes(s.xt, to_dm(D_all.T)) - half_span * ca.mtimes(
            F_scaled, ca.diag(ca.DM(dsig))
        )
        quad = ca.mtimes(s.xt, to_dm(E.T)) - half_span * ca.mtimes(F_scaled, to_dm(Wq.T))
        n_seg = lay.mesh.n_segments
        lay.defect_rows = rows.add(ca.vec(defect), 0.0, 0.0, np.tile(lay.x_ref, n_nodes), "defect")
        lay.quad_rows = rows.add(ca.vec(quad), 0.0, 0.0, np.tile(lay.x_ref, n_seg), "quadrature")

    def _path_rows(self, lay: PhaseLayout, s: _PhaseSymbols, rows: Rows) -> None:
        """The path constraints at the nodes, scaled by their bounds (or given scale): rows
        (n_path, N) column-major. Also chooses the rows imposed at segment ends."""
        ph = lay.phase
        if not ph.path:
            lay.path_rows = slice(rows.n, rows.n)
            return
        exprs, lo, hi, sc = _path_expressions(ph, s)
        cexpr = ca.vertcat(*exprs)
        c_fun = s.node_function(f"c_{ph.name}", cexpr / ca.DM(sc))
        C = self._grouped_path(ph, exprs, sc, lay, s)
        lay.c_fun = c_fun
        lay.n_path = cexpr.shape[0]
        lay.path_names = tuple(
            con.name for con, e in zip(ph.path, exprs, strict=True) for _ in range(e.shape[0])
        )
        n_nodes = lay.n_nodes
        lay.path_rows = rows.add(
            ca.vec(C),
            np.tile(lo / sc, n_nodes),
            np.tile(hi / sc, n_nodes),
            np.tile(sc, n_nodes),
            "path",
        )
        lay.path_bounds = (lo / sc, hi / sc)
        sel = ph.segment_end_path
        if not ph.segment_end_checks or sel == "all":
            lay.end_c = (c_fun, lo / sc, hi / sc, sc)
            return
        keep = [i for i, con in enumerate(ph.path) if con.name in sel]
        if not keep:
            lay.end_c = None
            return
        rows_of = np.cumsum([0] + [e.shape[0] for e in exprs])
        idx = np.concatenate([np.arange(rows_of[i], rows_of[i + 1]) for i in keep]).astype(int)
        c_end = s.node_function(f"c_end_{ph.name}", (cexpr / ca.DM(sc))[idx.tolist()])
        lay.end_c = (c_end, (lo / sc)[idx], (hi / sc)[idx], sc[idx])

    def _grouped_path(
        self, ph: Phase, exprs: list[Any], sc: np.ndarray, lay: PhaseLayout, s: _PhaseSymbols
    ) -> Any:
        """The scaled path rows at every node (rows in the constraints' order), one mapped
        node function per constraint group (``Phase.add_path_constraint``)."""
        rows_of = np.cumsum([0] + [e.shape[0] for e in exprs])
        groups: dict[str, list[int]] = {}
        for i, con in enumerate(ph.path):
            groups.setdefault(con.group, []).append(i)
        if len(groups) == 1:
            return self._at_nodes(
                s.node_function(f"c_{ph.name}", ca.vertcat(*exprs) / ca.DM(sc)), lay, s
            )
        where: dict[int, Any] = {}
        for g, (name, members) in enumerate(groups.items()):
            idx = np.concatenate([np.arange(rows_of[i], rows_of[i + 1]) for i in members])
            expr = ca.vertcat(*(exprs[i] for i in members)) / ca.DM(sc[idx])
            tag = f"c_{ph.name}" + (f"_g{g}" if name else "")
            block = self._at_nodes(s.node_function(tag, expr), lay, s)
            start = 0
            for i in members:
                n = exprs[i].shape[0]
                where[i] = block[start : start + n, :]
                start += n
        return ca.vertcat(*(where[i] for i in range(len(exprs))))

    def _segment_end_rows(self, lay: PhaseLayout, s: _PhaseSymbols, rows: Rows) -> None:
        """Path constraints at both ends of every segment, and the control bounds there (see
        :meth:`Phase.enforce_at_segment_ends`).

        The state at a segment's ends is its support point: the segment's start, and the
        next segment's start (or the final point) at its end, which the quadrature row
        makes equal to the state polynomial at tau = 1 (k-point Gauss quadrature integrates
        the polynomial's derivative exactly). Those points carry the state bounds as
        variable bounds, so no state-bound rows are added here: they would duplicate
        variable bounds (degenerate where active). The control is the segment's control
        polynomial extrapolated to tau = -1 and 1, linear in the unknowns. A path row that
        does not depend on the control is imposed once per boundary point (S + 1 rows), not
        at both neighbours' ends: those would be the same row twice (degenerate where
        active)."""
        ph, mesh = lay.phase, lay.mesh
        n_s = mesh.n_segments
        offs = mesh.point_offsets()
        eu, frac, ends = _segment_end_interpolation(lay)
        X, t0, tf = s.X, s.t0, s.tf
        Xe = X[:, ends.tolist()]
        Ue = ca.mtimes(s.U, to_dm(eu.T)) if lay.nu else ca.MX(0, 2 * n_s)
        Te = t0 + (tf - t0) * ca.DM(frac).T
        start = rows.n
        if lay.end_c is not None:
            # rows that depend on the control: at both ends of every segment (the control
            # polynomials of two neighbours differ at their shared boundary); the others
            # once per boundary point, since both neighbours' ends are the same point
            c_end, lo, hi, sc = lay.end_c
            with_u = np.zeros(c_end.numel_out(0), dtype=bool)
            with_u[c_end.sparsity_jac(2, 0).row()] = True
            n_b = n_s + 1
            Tb = t0 + (tf - t0) * ca.DM(mesh.fractions).T
            sym_in = c_end.sx_in()
            out = c_end(*sym_in)
            for mask, name, n, T_, X_, U_ in (
                (with_u, "u", 2 * n_s, Te, Xe, Ue),
                (~with_u, "x", n_b, Tb, X[:, offs.tolist()], ca.MX(lay.nu, n_b)),
            ):
                sel = np.flatnonzero(mask)
                if sel.size == 0:
                    continue
                fun = ca.Function(f"{c_end.name()}_{name}", sym_in, [out[sel.tolist()]])
                if s.free:
                    f_ = frac if name == "u" else mesh.fractions
                    G = ca.repmat(s.globals_master, 1, n)
                    C = self._call_free(fun, s, f_, X_, U_, G)
                else:
                    C = self._mapped(fun, n, T_, X_, U_, s.p_all)
                rows.add(
                    ca.vec(C),
                    np.tile(lo[sel], n),
                    np.tile(hi[sel], n),
                    np.tile(sc[sel], n),
                    "segment end",
                )
        lo = np.array([v.lower for v in ph.controls])
        hi = np.array([v.upper for v in ph.controls])
        keep = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        if keep.size:
            ref = lay.u_ref
            u_rows = ca.mtimes(ca.diag(ca.DM(1.0 / ref[keep])), Ue[keep.tolist(), :])
            rows.add(
                ca.vec(u_rows),
                np.tile(lo[keep] / ref[keep], 2 * n_s),
                np.tile(hi[keep] / ref[keep], 2 * n_s),
                np.tile(ref[keep], 2 * n_s),
                "segment end",
            )
        lay.segment_end_rows = slice(start, rows.n)

    def _duration_row(self, lay: PhaseLayout, s: _PhaseSymbols, rows: Rows) -> None:
        """``tf >= t0`` where the time bounds allow otherwise: a free phase time could run the
        phase backwards, the collocation rows then met by integrating the dynamics in reverse."""
        ph = lay.phase
        lo_dur = (ph.tf.lower if isinstance(ph.tf, Free) else ph.tf) - (
            ph.t0.upper if isinstance(ph.t0, Free) else ph.t0
        )
        if lo_dur <= 0:
            ref_dur = max(lay.t0_ref, lay.tf_ref)
            rows.add((s.tf - s.t0) / ref_dur, 0.0, np.inf, ref_dur, "duration")

    def _event_rows(
        self, lay: PhaseLayout, s: _PhaseSymbols, rows: Rows
    ) -> tuple[Endpoint, Endpoint, _ParamVars]:
        """The phase's event constraints on its endpoints, scaled by their bounds (or given
        scale); returns the endpoints and the parameters the user's functions see."""
        ph, prob = lay.phase, self.problem
        x0, xf = s.X[:, 0], s.X[:, lay.n_points - 1]
        start = Endpoint(s.t0, Vars(x0, ph.state_names))
        end = Endpoint(s.tf, Vars(xf, ph.state_names))
        p_mx = _ParamVars(s.p_all, prob, [v.name for v in prob.parameters])
        self._endpoints[ph.name] = (start, end, p_mx, None)
        first = rows.n
        names: list[str] = []
        for con in ph.events:
            raw = con.fun(start, end, p_mx)
            e = _column(raw, _n_rows(raw), f"event constraint {con.name!r}")
            lo = np.broadcast_to(con.lower, (e.shape[0],))
            hi = np.broadcast_to(con.upper, (e.shape[0],))
            sc = _ref_of_bounds(lo, hi, con.scale)
            rows.add(e / ca.DM(sc), lo / sc, hi / sc, sc, "event")
            names.extend([con.name] * e.shape[0])
        lay.event_rows = slice(first, rows.n)
        lay.event_names = tuple(names)
        return start, end, p_mx

    def _cost_terms(
        self, lay: PhaseLayout, s: _PhaseSymbols, start: Endpoint, end: Endpoint, p_mx: _ParamVars
    ) -> list[Any]:
        """The phase's cost terms in the order they are summed: the Gauss quadrature of the
        Lagrange term, then the Mayer term."""
        ph = lay.phase
        terms: list[Any] = []
        if ph.lagrange is not None:
            l_fun = s.node_function(f"l_{ph.name}", ca.vertcat(ph.lagrange(s.t, s.xv, s.uv, s.pv)))
            if l_fun.size1_out(0) != 1 or l_fun.size2_out(0) != 1:
                raise ProblemError(f"phase {ph.name!r}: the Lagrange term must be a scalar")
            L = self._at_nodes(l_fun, lay, s, scaled=True)
            lay.l_fun = l_fun
            if s.free:  # L is already the span times the running cost
                terms.append(ca.mtimes(L, ca.DM(lay.quad_weights)))
            else:
                terms.append((s.tf - s.t0) * ca.mtimes(L, ca.DM(lay.quad_weights)))
        if ph.mayer is not None:
            mexpr = ca.vertcat(ph.mayer(start, end, p_mx))
            if mexpr.shape != (1, 1):
                raise ProblemError(f"phase {ph.name!r}: the Mayer term must be a scalar")
            terms.append(mexpr)
        return terms

    def _problem_objective(self, phase_ends: dict[str, PhaseEnds]) -> Any:
        """The problem-level objective (:meth:`Problem.set_objective`) as an MX scalar."""
        assert self.problem.objective is not None  # called only for a problem objective
        p_mx = next(iter(self._endpoints.values()))[2]
        expr = ca.vertcat(self.problem.objective(phase_ends, p_mx))
        if expr.shape != (1, 1):
            raise ProblemError(f"problem {self.problem.name!r}: the objective must be a scalar")
        return expr

    def _link_rows(self, rows: Rows) -> None:
        """The linkages between a phase's end and the next one's start, scaled by their bounds."""
        first = rows.n
        for lk in self.problem.linkages:
            ea = self._endpoints[lk.a.name][1]
            sb = self._endpoints[lk.b.name][0]
            p_mx = self._endpoints[lk.a.name][2]
            raw = lk.fun(ea, sb, p_mx)
            e = _column(raw, _n_rows(raw), f"linkage {lk.name!r}")
            lo = np.broadcast_to(lk.lower, (e.shape[0],))
            hi = np.broadcast_to(lk.upper, (e.shape[0],))
            sc = _ref_of_bounds(lo, hi, None)
            rows.add(e / ca.DM(sc), lo / sc, hi / sc, sc, "linkage")
        self.link_rows = slice(first, rows.n)

    def _hook_derivatives(
        self, z: Any, c: Any, g_h: Any, objective_h: Any, objective_scale: float | str
    ) -> None:
        """Build the derivatives (structured where possible), then the NLP and its functions.

        ``g_h`` and ``objective_h`` are written with the mapped functions' output symbols;
        the blocks' values replace them: the solver's NLP uses the compiled ones, the public
        g and objective the interpreted ones (CasADi AD through them is exact).
        """
        self._scale_sym = ca.MX.sym("objscale")
        p_nlp = ca.vertcat(c, self._scale_sym)
        self._derivatives: dict[str, Any] | None = None
        self.derivatives_reason = "CasADi automatic differentiation requested"
        #: why the node functions are interpreted ("" when they were compiled)
        self.compiled_reason = self.derivatives_reason
        if self._derivative_mode != "casadi":
            no_compile = self._no_compile(z.shape[0])
            funs, self.derivatives_reason, compiled_why = structured_derivatives(
                z,
                p_nlp,
                self._scale_sym * objective_h,
                g_h,
                self._blocks,
                full_hessian=self.solver_spec.full_hessian,
                compile=False if no_compile else self._compile_mode,  # True or "auto"
            )
            if funs is None and self._derivative_mode == "structured":
                raise ProblemError(
                    f"structured derivatives are not available: {self.derivatives_reason}"
                )
            self._derivatives = funs
            self.compiled_reason = compiled_why if funs is None else no_compile or compiled_why
        if self._compile_mode is True and not self.compiled:
            warnings.warn(
                f"compile=True, but the node functions are interpreted: {self.compiled_reason}",
                stacklevel=4,  # the caller of __init__ (through _build)
            )
        nlp_g, nlp_f = self._real([g_h, objective_h])
        self.g, objective = self._real([g_h, objective_h], interpreted=True)
        self._objective_raw = objective
        self._z, self._c = z, c
        self._obj_fun = ca.Function("J", [z, c], [objective])
        self._g_fun = ca.Function("g", [z, c], [self.g])
        self._objective_scale_mode = objective_scale
        self.objective_scale = 1.0 if objective_scale == "auto" else float(objective_scale)
        self._nlp = {"x": z, "p": p_nlp, "f": self._scale_sym * nlp_f, "g": nlp_g}

    @property
    def objective_sign(self) -> float:
        """-1 for a maximised objective (the NLP minimises its negative), else 1."""
        return -1.0 if self.problem.maximize else 1.0

    @property
    def compiled(self) -> bool:
        """The node functions run as compiled C (:mod:`.compiled`)."""
        return not self.compiled_reason

    def _no_compile(self, n_unknowns: int) -> str:
        """Why the node functions are not to be compiled, or "" if they are."""
        if self._compile_mode is True:
            return ""
        if self._compile_mode is False:
            return "compile=False"
        if os.environ.get("GPMFORM_COMPILE", "").strip() == "0":
            return "GPMFORM_COMPILE=0"
        if n_unknowns < COMPILE_MIN_VARIABLES:
            return f"{n_unknowns} unknowns, below COMPILE_MIN_VARIABLES={COMPILE_MIN_VARIABLES}"
        return ""

    def _mapped(self, fun: Any, n: int, T: Any, X: Any, U: Any, P: Any) -> Any:
        """``fun.map(n)(T, X, U, P)``, written in the NLP as a symbol (see :mod:`.structure`)."""
        value = fun.map(n)(T, X, U, P)
        sym = ca.MX.sym(f"h{len(self._blocks)}", value.numel())
        self._blocks.append(Block(fun, n, (T, X, U, P), sym, ca.vec(value)))
        return ca.reshape(sym, value.shape[0], value.shape[1])

    def _real(self, exprs: list[Any], interpreted: bool = False) -> list[Any]:
        """``exprs`` with every mapped function's symbol replaced by its evaluation (the
        interpreted one with ``interpreted``, else the compiled one where there is one)."""
        if not self._blocks:
            return exprs
        vals = [
            b.interpreted if interpreted and b.interpreted is not None else b.value
            for b in self._blocks
        ]
        real: list[Any] = ca.substitute(exprs, [b.sym for b in self._blocks], vals)
        return real

    def _bounds(self) -> None:
        lbz = np.full(self.nz, -np.inf)
        ubz = np.full(self.nz, np.inf)
        for lay in self.layouts:
            ph = lay.phase
            # float arrays: integer bounds must not truncate a fractional boundary value
            lo = np.array([v.lower for v in ph.states], dtype=float)[:, None]
            hi = np.array([v.upper for v in ph.states], dtype=float)[:, None]
            lo, hi = lo.repeat(lay.n_points, axis=1), hi.repeat(lay.n_points, axis=1)
            for j, v in enumerate(ph.states):
                for col, pair in ((0, v.initial), (lay.n_points - 1, v.final)):
                    if pair is not None:
                        lo[j, col] = max(lo[j, col], pair[0])
                        hi[j, col] = min(hi[j, col], pair[1])
            lbz[lay.x_slice] = (lo / lay.x_ref[:, None]).ravel(order="F")
            ubz[lay.x_slice] = (hi / lay.x_ref[:, None]).ravel(order="F")
            if lay.nu:
                lo_u = np.array([v.lower for v in ph.controls], dtype=float) / lay.u_ref
                hi_u = np.array([v.upper for v in ph.controls], dtype=float) / lay.u_ref
                lbz[lay.u_slice] = np.tile(lo_u, lay.n_nodes)
                ubz[lay.u_slice] = np.tile(hi_u, lay.n_nodes)
            for idx, tv, ref in (
                (lay.t0_index, ph.t0, lay.t0_ref),
                (lay.tf_index, ph.tf, lay.tf_ref),
            ):
                if idx is not None and isinstance(tv, Free):
                    lbz[idx], ubz[idx] = tv.lower / ref, tv.upper / ref
        for i, v in enumerate(self.problem.parameters):
            lbz[self.p_slice.start + i] = v.lower / self.p_ref[i]
            ubz[self.p_slice.start + i] = v.upper / self.p_ref[i]
        self._copy_masters(lbz)
        self._copy_masters(ubz)
        self.lbz, self.ubz = lbz, ubz

    def _master_indices(self, lay: PhaseLayout) -> list[int]:
        """Indices of the master copies of a phase's lifted unknowns, in lifted order."""
        idx = [i for i in (lay.t0_index, lay.tf_index) if i is not None]
        return idx + list(range(self.p_slice.start, self.p_slice.stop))

    def _copy_masters(self, vec: np.ndarray) -> None:
        """Set the lifted per-node copies in ``vec`` (scaled units) to their masters' values."""
        for lay in self.layouts:
            if lay.n_lift:
                vec[lay.lift_slice] = np.tile(vec[self._master_indices(lay)], lay.n_nodes)

    # ------------------------------------------------------------------ sizes
    @property
    def n_variables(self) -> int:
        return self.nz

    @property
    def n_constraints(self) -> int:
        return int(self.lbg.size)

    def constants_vector(self, constants: dict[str, Any] | None = None) -> np.ndarray:
        vals = dict(self.problem.constants)
        for k, v in (constants or {}).items():
            if k not in vals:
                raise ProblemError(f"unknown constant {k!r}; known: {list(vals)}")
            arr = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
            if arr.size != vals[k].size:
                raise ProblemError(f"constant {k!r} needs {vals[k].size} values, got {arr.size}")
            vals[k] = arr
        return np.concatenate(list(vals.values())) if vals else np.zeros(0)

    # ------------------------------------------------------------------ violations
    def row_violations(self, z: np.ndarray, constants: np.ndarray) -> list[dict[str, Any]]:
        """The largest violation of each named group of rows at the scaled unknowns ``z``.

        Groups: per phase, the collocation defects and segment-end quadrature rows of each
        state (``"dynamics"``, ``name`` the state), each path constraint (``"path"``) and
        each event constraint (``"event"``); the segment-end rows, linkages and lifted
        copies as one group each. Largest scaled violation first.

        Returns
        -------
        list of dict
            ``kind``, ``name``, ``phase`` (None for linkages and lifted copies),
            ``violation`` (in the row's own units), ``scaled`` (in the NLP's scaled units,
            what the solver measures), ``node`` (the collocation node of the largest
            violation, or None) and ``row`` (its NLP row).
        """
        g = np.asarray(self._g_fun(z, constants), dtype=float).ravel()
        viol = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        groups: list[tuple[str, str, str | None, np.ndarray, np.ndarray | None]] = []
        for lay in self.layouts:
            ph = lay.phase.name
            nx = len(lay.phase.state_names)
            rows = np.arange(lay.defect_rows.start, lay.defect_rows.stop)
            nodes = (rows - lay.defect_rows.start) // max(nx, 1)
            states = (rows - lay.defect_rows.start) % max(nx, 1)
            quad = np.arange(lay.quad_rows.start, lay.quad_rows.stop)
            for j, name in enumerate(lay.phase.state_names):
                sel = rows[states == j]
                qsel = quad[(quad - lay.quad_rows.start) % max(nx, 1) == j]
                groups.append(
                    ("dynamics", name, ph, np.concatenate([sel, qsel]),
                     np.concatenate([nodes[states == j], np.full(qsel.size, -1)]))
                )  # fmt: skip
            prow = np.arange(lay.path_rows.start, lay.path_rows.stop)
            for name in dict.fromkeys(lay.path_names):
                mine = np.array([n == name for n in lay.path_names])
                r = prow[np.tile(mine, max(prow.size // max(lay.n_path, 1), 0))]
                groups.append(("path", name, ph, r, (r - lay.path_rows.start) // lay.n_path))
            if lay.segment_end_rows is not None:
                r = np.arange(lay.segment_end_rows.start, lay.segment_end_rows.stop)
                groups.append(("path", "segment ends", ph, r, None))
            erow = np.arange(lay.event_rows.start, lay.event_rows.stop)
            for name in dict.fromkeys(lay.event_names):
                r = erow[np.array([n == name for n in lay.event_names])]
                groups.append(("event", name, ph, r, None))
        groups.append(
            (
                "linkage",
                "linkages",
                None,
                np.arange(self.link_rows.start, self.link_rows.stop),
                None,
            )
        )
        groups.append(
            (
                "lift",
                "lifted copies",
                None,
                np.arange(self.lift_rows.start, self.lift_rows.stop),
                None,
            )
        )
        out = []
        for kind, name, phase, r, nodes in groups:
            if r.size == 0:
                continue
            i = int(np.argmax(viol[r]))
            node = None if nodes is None or nodes[i] < 0 else int(nodes[i])
            out.append({
                "kind": kind, "name": name, "phase": phase, "row": int(r[i]), "node": node,
                "scaled": float(viol[r[i]]), "violation": float(viol[r[i]] * self.g_scale[r[i]]),
            })  # fmt: skip
        return sorted(out, key=lambda d: -d["scaled"])

    def path_rows(
        self,
        z: np.ndarray,
        constants: np.ndarray,
        lam_g: np.ndarray,
        phase: str,
        name: str,
        objective_scale: float | None = None,
    ) -> dict[str, np.ndarray]:
        """Path constraint ``name`` of ``phase`` at the collocation nodes of the point ``z``.

        Returns
        -------
        dict
            ``value`` (N, m) in the constraint's own units; ``lower``, ``upper`` (m,);
            ``multiplier`` (N, m): ``lam_g`` of those rows per unit of the row and of the
            objective, in CasADi's sign (> 0 where the upper bound is active, < 0 at the
            lower), so that d(objective)/d(upper bound at node k) = -multiplier[k].
            ``objective_scale``: the one of the solve that gave ``lam_g`` (default: the
            current one).
        """
        lay = next((la for la in self.layouts if la.phase.name == phase), None)
        if lay is None:
            raise KeyError(f"no phase {phase!r}; known: {[la.phase.name for la in self.layouts]}")
        mine = np.array([n == name for n in lay.path_names], dtype=bool)
        if not mine.any():
            known = list(dict.fromkeys(lay.path_names))
            raise KeyError(f"no path constraint {name!r}; known: {known}")
        rows = np.arange(lay.path_rows.start, lay.path_rows.stop).reshape(lay.n_nodes, lay.n_path)
        rows = rows[:, mine]  # node-major: the n_path rows of node 0, then node 1, ...
        g = np.asarray(self._g_fun(z, constants), dtype=float).ravel()
        s = self.g_scale[rows]
        obj_scale = self.objective_scale if objective_scale is None else objective_scale
        return {
            "value": g[rows] * s,
            "lower": self.lbg[rows[0]] * s[0],
            "upper": self.ubg[rows[0]] * s[0],
            "multiplier": np.asarray(lam_g, dtype=float).ravel()[rows] / (s * obj_scale),
        }

    # ------------------------------------------------------------------ multipliers
    def multiplier_estimate(
        self, z: np.ndarray, constants: dict[str, Any] | None = None, *, active_tol: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """Least-squares multipliers ``(lam_x, lam_g)`` at the scaled point ``z``.

        The multipliers of the rows active at ``z`` (equalities, and inequalities and
        bounds within ``active_tol`` of a bound, in scaled units) that minimise the dual
        residual ``|grad f + J_A' lam_A|`` (Nocedal & Wright, *Numerical Optimization*,
        eq. 18.21), from one sparse solve of ``[[I, J_A'], [J_A, -1e-10 I]]``; the others
        are zero. They are in the NLP's units (scaled rows, the objective times
        :attr:`objective_scale`), as ``nlpsol`` takes them. An active inequality's
        multiplier keeps the sign the fit gives it: clipping it to its sign (CasADi:
        negative at a lower bound) made SQP slower than no start multipliers at all.

        SQP starts with them when it has no multipliers of its own (see :meth:`solve`):
        from zero multipliers its first Hessians miss the constraints' curvature.
        """
        import scipy.sparse.linalg as spla

        cvec = self.constants_vector(constants)
        pvec = np.concatenate((cvec, [self.objective_scale]))
        d = self._derivatives or {}
        if "jac_fg" in d:  # the solver's structured derivatives: SQP's, IPOPT's
            _, grad, g, jac = d["jac_fg"](z, pvec)
        elif "jac_g" in d:
            (g, jac), (_, grad) = d["jac_g"](z, pvec), d["grad_f"](z, pvec)
        else:
            if self._first_order_fun is None:
                x, pn = self._nlp["x"], self._nlp["p"]
                f_i, g_i = self._scale_sym * self._objective_raw, self.g
                self._first_order_fun = ca.Function(
                    "first_order", [x, pn], [ca.gradient(f_i, x), g_i, ca.jacobian(g_i, x)]
                )
            grad, g, jac = self._first_order_fun(z, pvec)
        grad, g = np.asarray(grad).ravel(), np.asarray(g).ravel()
        jac = sp.csc_matrix(
            (np.asarray(jac.nonzeros()), jac.row(), jac.colind()), shape=jac.shape
        ).tocsr()
        rows = np.flatnonzero((g - self.lbg <= active_tol) | (self.ubg - g <= active_tol))
        cols = np.flatnonzero((z - self.lbz <= active_tol) | (self.ubz - z <= active_tol))
        n, m = z.size, rows.size + cols.size
        lam_g, lam_x = np.zeros(g.size), np.zeros(n)
        if m:
            a = sp.vstack([jac[rows], sp.identity(n, format="csr")[cols]])
            kkt = sp.bmat([[sp.identity(n), a.T], [a, -1e-10 * sp.identity(m)]], format="csc")
            lam = spla.spsolve(kkt, np.concatenate([-grad, np.zeros(m)]))[n:]
            if np.all(np.isfinite(lam)):  # else zero, as without a fit
                lam_g[rows], lam_x[cols] = lam[: rows.size], lam[rows.size :]
        return lam_x, lam_g

    # ------------------------------------------------------------------ guess
    def initial_vector(self, guess: Any = None) -> np.ndarray:
        """The scaled NLP start point built from each phase's guess (or ``guess`` solution)."""
        z0 = np.zeros(self.nz)
        for lay in self.layouts:
            ph = lay.phase
            g = ph.guess
            src = guess.phase(ph.name) if guess is not None and hasattr(guess, "phase") else None
            if src is None and g.solution is not None:
                sol = g.solution
                src = sol.phase(ph.name) if hasattr(sol, "phase") else sol
            t0 = _guess_time(ph.t0, g.t0, src.t0 if src is not None else None)
            tf = _guess_time(ph.tf, g.tf, src.tf if src is not None else None)
            if src is None and g.t is not None:
                t0 = g.t[0] if isinstance(ph.t0, Free) and g.t0 is None else t0
                tf = g.t[-1] if isinstance(ph.tf, Free) and g.tf is None else tf
            tp, tn = lay.times(t0, tf)
            xp, _ = _default_guess(ph, tp, t0, tf)
            _, un = _default_guess(ph, tn, t0, tf)
            if src is not None:
                xp, _ = src.interpolate(np.clip(tp, src.t0, src.tf))
                _, un = src.interpolate(np.clip(tn, src.t0, src.tf))
            elif g.function is not None:
                xp, _ = (np.asarray(a, dtype=float) for a in g.function(tp))
                _, un = (np.asarray(a, dtype=float) for a in g.function(tn))
            elif g.t is not None:
                if g.x is not None:
                    for j in range(lay.nx):
                        if not np.all(np.isnan(g.x[:, j])):
                            xp[:, j] = np.interp(tp, g.t, g.x[:, j])
                if g.u is not None:
                    for j in range(lay.nu):
                        if not np.all(np.isnan(g.u[:, j])):
                            un[:, j] = np.interp(tn, g.t, g.u[:, j])
            xp = np.reshape(xp, (lay.n_points, lay.nx))
            un = np.reshape(un, (lay.n_nodes, lay.nu))
            z0[lay.x_slice] = (xp / lay.x_ref).ravel()
            if lay.nu:
                z0[lay.u_slice] = (un / lay.u_ref).ravel()
            if lay.t0_index is not None:
                z0[lay.t0_index] = t0 / lay.t0_ref
            if lay.tf_index is not None:
                z0[lay.tf_index] = tf / lay.tf_ref
        for i, v in enumerate(self.problem.parameters):
            val = v.guess
            if guess is not None and hasattr(guess, "parameters"):
                val = guess.parameters.get(v.name, val)
            if val is None:
                val = _mid(v.lower, v.upper)
            z0[self.p_slice.start + i] = val / self.p_ref[i]
        self._copy_masters(z0)
        return np.clip(z0, self.lbz, self.ubz)

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        guess: Any = None,
        *,
        constants: dict[str, Any] | None = None,
        warm: Any = None,
    ) -> Solution:
        """Solve the NLP; return a :class:`~gpmform.ocp.solution.Solution`.

        Parameters
        ----------
        guess : Solution, optional
            Interpolated onto this mesh as the start point (else each phase's guess).
        constants : dict, optional
            New values of problem constants (no rebuild).
        warm : Solution, optional
            A solution of *this* transcription: its primal and dual values are the start
            point (the fastest re-plan). With ``guess`` as well, the primal start is
            ``guess`` and only the multipliers come from ``warm`` (a re-plan whose
            trajectory has moved on the same mesh).

        Without ``warm``, gpmform's SQP starts from the least-squares multipliers of the
        start point (:meth:`multiplier_estimate`); CasADi's sqpmethod only where that point
        comes from a solution (``guess``, or a phase guess from one), else from zero. The
        option ``start_multipliers`` ("auto", "least-squares", "zero") overrides that; IPOPT
        fits its own.
        ``stats["start_multipliers"]`` says which were used.
        """
        cvec = self.constants_vector(constants)
        if warm is not None and getattr(warm, "_transcription", None) is self:
            z0 = warm._z_scaled if guess is None else self.initial_vector(guess)
            lam_x0, lam_g0 = warm._lam_x, warm._lam_g
        else:
            z0, lam_x0, lam_g0 = self.initial_vector(guess), None, None
        if self._objective_scale_mode == "auto":
            j0 = float(self._obj_fun(z0, cvec))
            self.objective_scale = 1.0 / max(1.0, abs(j0)) if math.isfinite(j0) else 1.0
        args = dict(
            x0=z0,
            lbx=self.lbz,
            ubx=self.ubz,
            lbg=self.lbg,
            ubg=self.ubg,
            p=np.concatenate((cvec, [self.objective_scale])),
        )
        from_solution = guess is not None or any(
            lay.phase.guess.solution is not None for lay in self.layouts
        )
        t_start = time.perf_counter()
        lam_x0, lam_g0, multipliers = self._start_multipliers(
            z0, lam_x0, lam_g0, constants, from_solution
        )
        if lam_x0 is not None:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
        try:
            res = self._solver.solve(
                args, warm=multipliers == "solution", from_solution=from_solution
            )
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN, etc.)
            raise SolverError(f"{self.solver_name} failed: {str(exc).splitlines()[-1]}") from exc
        stats = self._result_stats(res, multipliers, time.perf_counter() - t_start)
        z = np.asarray(res["x"]).ravel()
        return Solution(
            self, z, np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel(), cvec, stats
        )

    def _start_multipliers(
        self,
        z0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        constants: dict[str, Any] | None,
        from_solution: bool,
    ) -> tuple[np.ndarray | None, np.ndarray | None, str]:
        """The multipliers to start from and what they are ("solution", "solver",
        "least-squares", "zero"): IPOPT fits its own; gpmform's SQP's default is the
        least-squares fit from any start, sqpmethod's only where the start is a solution's,
        else zero."""
        if lam_x0 is not None:
            return lam_x0, lam_g0, "solution"
        fits = self.solver_spec.start_multipliers
        if fits == "solver":
            return None, None, "solver"
        start = self._solver.start_multipliers
        # gpmform's SQP fits them from any start ("any"): from zero multipliers its first
        # Hessians miss the constraints' curvature (Gong-Kang-Ross then ran into another
        # local minimum); sqpmethod only from a solution ("solution")
        auto_fit = from_solution or fits == "any"
        if start == "least-squares" or (start == "auto" and auto_fit):
            lam_x0, lam_g0 = self.multiplier_estimate(z0, constants)
            # all zero when nothing is active or the fit failed (non-finite)
            if np.any(lam_g0) or np.any(lam_x0):
                return lam_x0, lam_g0, "least-squares"
            return lam_x0, lam_g0, "zero"
        return None, None, "zero"

    def _result_stats(
        self, res: dict[str, Any], multipliers: str, solve_time: float
    ) -> dict[str, Any]:
        """The solver's statistics with the objective and the largest constraint violation
        (in the constraints' units and in the NLP's scaled units) of the result ``res``."""
        stats = read_stats(self._solver, res)
        z = np.asarray(res["x"]).ravel()
        g = np.asarray(res["g"]).ravel()
        viol = np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0)
        viol = np.where(np.isfinite(viol), viol, 0.0)
        zviol = np.maximum(self.lbz - z, 0.0) + np.maximum(z - self.ubz, 0.0)
        stats.update(
            solver=self.solver_name,
            build_time_s=self.build_time_s,
            compiled=self.compiled,
            solve_time_s=solve_time,
            start_multipliers=multipliers,
            objective=self.objective_sign * float(res["f"]) / self.objective_scale,
            constraint_violation=float(
                max(np.max(viol * self.g_scale, initial=0.0), np.max(zviol, initial=0.0))
            ),
            constraint_violation_scaled=float(np.max(viol, initial=0.0)),
            n_variables=self.nz,
            n_constraints=self.n_constraints,
            nodes=sum(lay.n_nodes for lay in self.layouts),
        )
        return stats


class _ParamVars(Vars):
    """Parameters and constants by name; a multi-valued constant comes back as a column."""

    __slots__ = ("_slices",)

    def __init__(self, vec: Any, problem: Problem, param_names: list[str]):
        names = list(param_names)
        slices: dict[str, slice] = {n: slice(i, i + 1) for i, n in enumerate(names)}
        i = len(names)
        for name, val in problem.constants.items():
            slices[name] = slice(i, i + val.size)
            i += val.size
            names.append(name)
        super().__init__(vec, names)
        object.__setattr__(self, "_slices", slices)

    def __getitem__(self, key: str | int | slice) -> Any:
        if isinstance(key, str):
            if key not in self._slices:
                raise KeyError(f"no parameter or constant {key!r}; known: {list(self._slices)}")
            return self.vec[self._slices[key]]
        return self.vec[key]

    def __getattr__(self, name: str) -> Any:
        try:
            return self.vec[self._slices[name]]
        except KeyError:
            raise AttributeError(name) from None


def _n_rows(value: Any) -> int:
    if isinstance(value, list | tuple):
        value = ca.vertcat(*value)
    if hasattr(value, "shape"):
        shp = value.shape
        return int(np.prod(shp)) if len(shp) else 1
    return 1


def _mid(lo: float, hi: float) -> float:
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    if math.isfinite(lo):
        return max(lo, 0.0)
    if math.isfinite(hi):
        return min(hi, 0.0)
    return 0.0


def _guess_time(spec: float | Free, given: float | None, from_sol: float | None) -> float:
    if not isinstance(spec, Free):
        return float(spec)
    if given is not None:
        return float(given)
    if from_sol is not None:
        return float(from_sol)
    return spec.guess_value


def _default_guess(ph: Phase, t: np.ndarray, t0: float, tf: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear from the initial to the final condition; controls at a mid value."""
    s = (t - t0) / (tf - t0) if tf > t0 else np.zeros_like(t)
    x = np.zeros((t.size, len(ph.states)))
    for j, v in enumerate(ph.states):
        a = _mid(*v.initial) if v.initial is not None else None
        b = _mid(*v.final) if v.final is not None else None
        if a is None:
            a = _mid(v.lower, v.upper) if b is None else b
        if b is None:
            b = a
        x[:, j] = a + (b - a) * s
    u = np.tile([_mid(v.lower, v.upper) for v in ph.controls], (t.size, 1))
    return x, u
