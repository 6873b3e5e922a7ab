"""gpmform's own SQP: exact Hessian near the solution, convexified far from it, filter line search.

One iteration at the point ``x`` with multipliers ``(lam_x, lam_g)`` (CasADi's sign
convention, ``L = f + lam_g' g + lam_x' x``):

1. *Derivatives* -- ``f``, ``grad f``, ``g`` and ``dg/dx`` in one call, and the exact
   Lagrangian Hessian ``H`` (the transcription's structured ones of
   :mod:`gpmform.ocp.structure` where it has them, else CasADi's AD).
2. *Hessian* -- far from a KKT point (primal violation above ``exact_pr`` or dual residual
   above ``exact_du``) ``H`` is convexified block by block: the diagonal blocks of its
   sparsity (one per collocation node on a fixed-time mesh) have their eigenvalues raised
   to ``clip_margin``; a block larger than :attr:`SQP.DENSE_BLOCK_MAX` (the arrowhead of a
   free final time) is shifted by its smallest eigenvalue (``eigsh``). Near a KKT point
   the exact ``H`` is used, for superlinear steps; the QP solver (IPOPT) corrects the
   inertia of that QP's KKT matrices itself. Why: with the exact Hessian from the
   start, the nonconvex first QPs of Gong-Kang-Ross stepped into another local minimum
   (J = -14.09 with x2 < 0, against the published 3.35) and the brachistochrone took 105
   iterations; convexified, 7 and 13. Not an inertia correction of our own by CasADi's
   sparse ``ldl`` (``Linsol.neig`` of ``[[H + delta I, J'], [J, -eps I]]``): it does not
   pivot, so zero pivots raise ``delta`` where none is needed; inertia-corrected from the
   start Gong-Kang-Ross again reached J = -14.09, clipped far and inertia-corrected near
   the solution Goddard ran out of its 300 iterations.
3. *QP* -- ``min 1/2 d' H d + grad' d`` subject to ``lbg - g <= J d <= ubg - g`` and
   ``lbx - x <= d <= ubx - x``: by default IPOPT as an ``nlpsol`` whose parameters are the
   nonzeros of ``H`` and ``J`` and whose derivatives are given (:class:`_IpoptQP`; it also
   solves the possibly nonconvex QPs near the solution), else a CasADi ``conic``
   (``qpsol``). Once the violation is below ``warm_qp_pr`` the IPOPT QPs start warm
   (:data:`QP_WARM_IPOPT`: the last multipliers, the end of the barrier path; a warm QP
   that fails is solved again cold). IPOPT is given the largest power of two within the
   time left as its ``max_wall_time``, so that the budget ``max_wall_time_s`` holds
   inside a QP; ``bound_relax_factor`` 0 (a step leaving the box is clipped back and the
   rows then stayed violated at 3e-8 on Bryson-Denham). A QP that fails, or a line search that
   fails, is retried with ``delta I`` added (1e-4, then x10: shorter, better-conditioned
   steps).
4. *Globalisation* -- a backtracking filter line search (Waechter & Biegler 2006, without
   the restoration phase): a trial point is accepted if it improves the infeasibility
   or the objective against the filter, with an Armijo condition on the objective where
   the step mainly decreases it. A trial point where ``f`` or ``g`` is NaN or infinite
   (outside the domain of ``sqrt(mu / r)``, say) is rejected: the search backtracks. Not
   an l1-merit line search: its penalty grows to 2.8e4 on the brachistochrone and the
   steps shrink to 1e-5 (the Maratos effect).
5. *Second-order correction* -- when the full step is rejected, the QP is solved once
   more with the rows' bounds shifted by ``g(x + d) - g(x) - J d`` (Nocedal & Wright,
   sec. 18.3), and the corrected step tried before backtracking.
6. *Multipliers* -- ``lam <- lam + alpha (lam_qp - lam)``; the solve starts from the
   multipliers it is given (a previous solution's, or the transcription's least-squares
   fit).
7. *Damping* -- after a step shorter than ``damping_below`` (alpha), the next QPs' Hessian
   gets ``damping I`` (``damping_first``, x10 while the steps stay short, at most
   ``delta_max``; each full step divides it by 10, below 1e-8 it is dropped, and steps in
   between leave it; ``damping_first = 0`` turns off the damping after short steps). It
   adds to the retry's ``delta I`` of point 3. Why: near the solution of a problem with
   weakly determined directions (a formation's attitude, its cost nearly flat there) the
   exact-Hessian QP proposes long steps along them (|d| 0.34 at a violation of 9e-5 on the
   tiny CI scenario's first NLP), the filter accepted only alpha = 1/64, and the solve
   crawled to its 300 iterations; damped, it converges in 37. On 3 segments of order 4
   (the test, tests/planning/test_sqp.py): 23 iterations damped, 147 undamped.
   ``damping_start`` damps from the first QP (a proximal start, for a solve begun at
   another problem's optimum; full steps then divide it by 10 as above).

Convergence: the scaled rows' violation at most ``tol_pr``, and the dual residual
``|grad f + J' lam_g + lam_x|_inf`` and the complementarity at most ``tol_du`` after
IPOPT's multiplier scaling (divided by ``max(1, mean |lam| / 100)``).

Status is honest: only a point meeting those tests returns ``success`` True
("Solve_Succeeded"); otherwise the status names the reason ("Maximum_Iterations_Exceeded",
"Maximum_WallTime_Exceeded", "Line_Search_Failed", "QP_Failed" -- the last QP did not
solve --, "Invalid_Start_Point", "Evaluation_Failed") and the returned point is the last
iterate, which :class:`~gpmform.ocp.solution.Solution` labels as such.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import eigsh

__all__ = ["SQP", "SQP_DEFAULTS", "QPSOL_DEFAULTS"]

#: one INFO line per iteration (objective, violation, dual residual, step, time); the
#: line search's and the QPs' details at DEBUG (INFO with ``print_iteration``). Why:
#: a large problem's SQP runs for minutes, and an application (``gpmform plan -v``)
#: shows or hides these lines by the logger's level
_log = logging.getLogger(__name__)

#: the box and row bounds ``(lbx, ubx, lbg, ubg)`` of one solve
Bounds = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: an accepted step: the new point, its step length and the QP's (lam_g, lam_x)
Step = tuple[np.ndarray, float, np.ndarray, np.ndarray]

#: QP solver options by ``conic`` plugin: IPOPT (through ``nlpsol``) and the others (both
#: SQPs' defaults of ``qpsol_options``; :mod:`gpmform.ocp.solvers`)
QPSOL_DEFAULTS: dict[str, dict[str, Any]] = {
    "nlpsol": {
        "nlpsol": "ipopt",
        "nlpsol_options": {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-10,
            "ipopt.mumps_pivot_order": 0,
            # the planner's MUMPS settings (options.py, first preset): a seed QP iteration
            # 117-122 ms with these, 145 ms with IPOPT's defaults, back to back
            "ipopt.mumps_pivtol": 1e-4,
            "ipopt.mumps_permuting_scaling": 0,
            # no relaxed bounds: a step that leaves the box would be clipped back, and
            # the rows it then misses were stuck at 3e-8 on Bryson-Denham
            "ipopt.bound_relax_factor": 0.0,
            # a QP's Hessian and Jacobians are constant: evaluated once per QP (about a
            # tenth less solve time on orbit raising; benchmarks/ocp_examples.py)
            "ipopt.hessian_constant": "yes",
            "ipopt.jac_c_constant": "yes",
            "ipopt.jac_d_constant": "yes",
            "print_time": False,
        },
        "error_on_fail": False,
        "print_time": False,
    },
    "qpoases": {"printLevel": "none", "sparse": True, "error_on_fail": False},
    "osqp": {
        "osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "polish": True},
        "error_on_fail": False,
    },
    "piqp": {"piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10}, "error_on_fail": False},
    "highs": {"highs": {"output_flag": False}, "error_on_fail": False},
    "qrqp": {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "error_on_fail": False,
    },
}

#: IPOPT options of a warm QP (point 3): from the previous QP's multipliers at the end of
#: the barrier path, every variable and slack pushed little off its bounds (the seed's
#: last three QPs 14, 9, 7 IPOPT iterations, 21-23 started cold; benchmarks/sqp_first_nlp.py).
#: They take the place of the same keys in ``qpsol_options`` for a warm QP.
QP_WARM_IPOPT: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-8,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}

#: gpmform's SQP options and their defaults (see the module docstring)
SQP_DEFAULTS: dict[str, Any] = {
    "qpsol": "nlpsol",
    "qpsol_options": None,  # None: QPSOL_DEFAULTS of the plugin
    "max_iter": 300,
    "tol_pr": 1e-9,
    "tol_du": 1e-8,
    "max_iter_ls": 40,
    "armijo": 1e-4,
    "soc": True,
    "delta_first": 1e-4,
    "damping_first": 1e-4,
    "damping_start": 0.0,
    "damping_below": 0.25,
    "warm_qp_pr": 0.0,
    "clip_margin": 1e-4,
    "exact_pr": 1e-3,
    "exact_du": 1e-2,
    "delta_max": 1e10,
    "max_wall_time_s": 120.0,
    "print_iteration": False,  # the details too, at INFO (see _log)
}


@dataclass
class _Stats:
    return_status: str = "unknown"
    success: bool = False
    iter_count: int = 0
    qp_solves: int = 0
    qp_failures: int = 0
    qp_time_s: float = 0.0
    soc_accepted: int = 0
    regularised: int = 0
    delta_max_used: float = 0.0
    damping_max: float = 0.0
    qp_warm_retries: int = 0
    history: list[dict[str, float]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class _IpoptQP:
    """The QP ``min 1/2 d' H d + c' d, lba <= A d <= uba, lbx <= d <= ubx`` as an IPOPT
    ``nlpsol`` whose parameters are the nonzeros of ``H`` and ``A`` and the vector ``c``,
    called like a CasADi ``conic`` (``h``, ``g``, ``a``, bounds; ``x``, ``lam_a``, ``lam_x``).

    The QP's derivatives are given to IPOPT as functions (``H d + c``, ``A``,
    ``lam_f triu(H)``), so no AD runs at construction: CasADi's ``nlpsol`` conic, which
    derives them, took 4-5 s to build for a 4805-variable QP (orbit raising on 64 segments),
    this 0.04 s, for the same solution (``tests/ocp/test_ocp_sqp_qp.py``). One is built
    per power of two of the time left (:meth:`SQP._qpsol`): a cheap build keeps the budget.
    """

    def __init__(self, h_sp: ca.Sparsity, a_sp: ca.Sparsity):
        self.h_sp, self.a_sp = h_sp, a_sp
        nx, ng = h_sp.size1(), a_sp.size1()
        d = ca.MX.sym("d", nx)
        h_nz, a_nz = ca.MX.sym("h", h_sp.nnz()), ca.MX.sym("a", a_sp.nnz())
        c = ca.MX.sym("c", nx)
        hes, jac = ca.MX(h_sp, h_nz), ca.MX(a_sp, a_nz)
        p = ca.vertcat(h_nz, a_nz, c)
        hd, ad = ca.mtimes(hes, d), ca.mtimes(jac, d)
        f = 0.5 * ca.dot(d, hd) + ca.dot(c, d)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
        self.nlp = {"x": d, "p": p, "f": f, "g": ad}
        self.derivatives = {
            "grad_f": ca.Function("qp_grad_f", [d, p], [f, hd + c], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("qp_jac_g", [d, p], [ad, jac], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "qp_hess_lag",
                [d, p, lam_f, lam_g],
                [lam_f * ca.triu(hes)],
                ["x", "p", "lam_f", "lam_g"],
                ["triu_hess_gamma_x_x"],
            ),
        }

    def solver(self, ipopt_options: dict[str, Any]) -> _IpoptQPSolver:
        opts = {**ipopt_options, **self.derivatives, "calc_lam_p": False, "error_on_fail": False}
        return _IpoptQPSolver(self, ca.nlpsol("gpm_sqp_qp", "ipopt", self.nlp, opts))


class _IpoptQPSolver:
    """One IPOPT of :class:`_IpoptQP` (one set of options), called like a ``conic``."""

    def __init__(self, qp: _IpoptQP, nlpsol: ca.Function):
        self._qp, self._nlpsol = qp, nlpsol

    def __call__(self, **a: Any) -> dict[str, Any]:
        h = ca.project(ca.DM(a["h"]), self._qp.h_sp).nonzeros()
        jac = ca.project(ca.DM(a["a"]), self._qp.a_sp).nonzeros()
        p = np.concatenate((h, jac, np.asarray(a["g"], dtype=float).ravel()))
        res: dict[str, Any] = self._nlpsol(
            p=p,
            lbx=a["lbx"],
            ubx=a["ubx"],
            lbg=a["lba"],
            ubg=a["uba"],
            lam_g0=a.get("lam_a0", 0),
            lam_x0=a.get("lam_x0", 0),
        )
        return {"x": res["x"], "lam_a": res["lam_g"], "lam_x": res["lam_x"], "cost": res["f"]}

    def stats(self) -> dict[str, Any]:
        return self._nlpsol.stats()


class SQP:
    """An SQP solver for one NLP, called like a CasADi ``nlpsol`` (``x0``, bounds, ``p``,
    ``lam_x0``, ``lam_g0``); :meth:`stats` as CasADi's (``return_status``, ``success``,
    ``iter_count``) with the SQP's own counts.

    Parameters
    ----------
    nlp : dict
        ``x``, ``p``, ``f``, ``g`` (MX).
    options : dict
        Keys of :data:`SQP_DEFAULTS`.
    derivatives : dict, optional
        The transcription's ``jac_fg`` and full ``hess_lag`` functions; else CasADi's AD.
    expand : bool
        Expand CasADi's AD functions to SX (faster evaluation).
    """

    def __init__(
        self,
        nlp: dict[str, Any],
        options: dict[str, Any],
        derivatives: dict[str, Any] | None = None,
        expand: bool = True,
    ):
        unknown = set(options) - set(SQP_DEFAULTS)
        if unknown:
            raise ValueError(
                f"unknown SQP option(s) {sorted(unknown)}; known: {sorted(SQP_DEFAULTS)}"
            )
        self.opts = {**SQP_DEFAULTS, **options}
        start = self.opts["damping_start"]
        number = isinstance(start, (int, float)) and not isinstance(start, bool)
        if not (number and math.isfinite(start) and start >= 0.0):
            raise ValueError(
                f"SQP option damping_start must be a finite number >= 0 (got {start!r})"
            )
        x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        self.nx, self.ng = x.shape[0], g.shape[0]
        d = derivatives or {}
        self._fg = self._maybe_expand(ca.Function("sqp_fg", [x, p], [f, g]), expand)
        if "jac_fg" in d and "hess_lag" in d:
            self._jac_fg, self._hess = d["jac_fg"], d["hess_lag"]
        else:
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
            jac = ca.Function("sqp_jac_fg", [x, p], [f, ca.gradient(f, x), g, ca.jacobian(g, x)])
            lag = lam_f * f + ca.dot(lam_g, g)
            hes = ca.Function("sqp_hess", [x, p, lam_f, lam_g], [ca.hessian(lag, x)[0]])
            self._jac_fg = self._maybe_expand(jac, expand)
            self._hess = self._maybe_expand(hes, expand)
        # the QP's Hessian sparsity: the exact one's diagonal blocks made dense (room for
        # their convexification and for the regularisation delta I)
        h_sp = self._hess.sparsity_out(0) + ca.Sparsity.diag(self.nx)
        self._h_sp, self._groups, self._large = self._block_pattern(
            h_sp, self._hess.sparsity_out(0)
        )
        self._a_sp = self._jac_fg.sparsity_out(3)
        self._eye = ca.DM(ca.Sparsity.diag(self.nx), 1.0)
        self._qp_cache: dict[Any, Any] = {}
        self._warm_qp = False  # this iteration's QPs start warm (QP_WARM_IPOPT)
        inner = (self.opts["qpsol_options"] or QPSOL_DEFAULTS["nlpsol"]).get("nlpsol", "ipopt")
        self._ipopt_qps = self.opts["qpsol"] == "nlpsol" and inner == "ipopt"
        self._ipopt_qp: _IpoptQP | None = None
        self._stats = _Stats()

    @staticmethod
    def _maybe_expand(fun: ca.Function, expand: bool) -> ca.Function:
        if not expand:
            return fun
        try:
            return fun.expand()
        except RuntimeError:  # external (compiled) functions cannot be expanded
            return fun

    # ------------------------------------------------------------------ QP
    def _qpsol(self, budget_s: float | None, warm: bool = False) -> Any:
        """The QP solver. IPOPT's gets ``max_wall_time`` = the largest power of two within
        the time left (one build per power of two: a handful per solve), so that no QP
        runs past the solve's budget; a ``warm`` one also :data:`QP_WARM_IPOPT`."""
        name = self.opts["qpsol"]
        base = self.opts["qpsol_options"]
        base = copy.deepcopy(QPSOL_DEFAULTS.get(name, {}) if base is None else base)
        key: Any = name
        if name == "nlpsol":
            level = None if budget_s is None else math.floor(math.log2(max(budget_s, 1e-3)))
            key = (name, level, warm)
            inner = dict(base.get("nlpsol_options", {}))
            if level is not None:
                inner["ipopt.max_wall_time"] = 2.0**level
            if warm:
                inner = {**inner, **QP_WARM_IPOPT}
            base["nlpsol_options"] = inner
        if key not in self._qp_cache:
            if self._ipopt_qps:
                if self._ipopt_qp is None:
                    self._ipopt_qp = _IpoptQP(self._h_sp, self._a_sp)
                self._qp_cache[key] = self._ipopt_qp.solver(base.get("nlpsol_options", {}))
            else:
                self._qp_cache[key] = ca.conic(
                    "gpm_sqp_qp", name, {"h": self._h_sp, "a": self._a_sp}, base
                )
        return self._qp_cache[key]

    def _solve_qp(self, qp_args: dict[str, Any], deadline: float | None) -> tuple[Any, ...]:
        left = None if deadline is None else deadline - time.perf_counter()
        solver = self._qpsol(left, self._warm_qp)
        t = time.perf_counter()
        res = solver(**qp_args)
        self._stats.qp_time_s += time.perf_counter() - t
        self._stats.qp_solves += 1
        ok = bool(solver.stats().get("success", False))
        d = np.asarray(res["x"]).ravel()
        lam_a = np.asarray(res["lam_a"]).ravel()
        lam_x = np.asarray(res["lam_x"]).ravel()
        finite = bool(np.all(np.isfinite(d)) and np.all(np.isfinite(lam_a)))
        if not ok:
            self._stats.qp_failures += 1
        return d, lam_a, lam_x, ok, finite

    # ------------------------------------------------------------------ convexification
    #: diagonal blocks up to this size are eigen-clipped (made dense); larger ones (the
    #: arrowhead a free final time makes) are shifted by their smallest eigenvalue instead
    DENSE_BLOCK_MAX = 64

    def _block_pattern(
        self, h_sp: ca.Sparsity, exact_sp: ca.Sparsity
    ) -> tuple[
        ca.Sparsity,
        list[tuple[int, int, np.ndarray, np.ndarray]],
        list[tuple[np.ndarray, np.ndarray]],
    ]:
        """The diagonal blocks of ``h_sp`` (its connected components: one per node on a
        fixed-time mesh). Returns the QP's Hessian sparsity (``h_sp`` with the small
        blocks made dense); per size of small block, the positions of each block entry
        among the nonzeros of ``exact_sp`` (-1: a structural zero) and of that sparsity;
        per large block, its indices and its diagonal's positions in that sparsity."""
        n = self.nx
        rows, cols = (np.asarray(v) for v in h_sp.get_triplet())
        adj = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
        n_comp, labels = connected_components(adj, directed=False)
        order = np.argsort(labels, kind="stable")
        sizes = np.bincount(labels, minlength=n_comp)
        starts = np.concatenate(([0], np.cumsum(sizes)))
        groups: dict[int, list[np.ndarray]] = {}
        large: list[np.ndarray] = []
        for c in range(n_comp):
            idx = np.sort(order[starts[c] : starts[c + 1]])
            if idx.size > self.DENSE_BLOCK_MAX:
                large.append(idx)
            else:
                groups.setdefault(idx.size, []).append(idx)
        bi, bj = [rows], [cols]
        for k, blocks in groups.items():
            idx = np.array(blocks)
            bi.append(np.repeat(idx, k, axis=1).ravel())
            bj.append(np.tile(idx, (1, k)).ravel())
        pairs = np.unique(np.stack([np.concatenate(bi), np.concatenate(bj)]), axis=1)
        block_sp = ca.Sparsity.triplet(n, n, pairs[0].tolist(), pairs[1].tolist())

        def positions(sparsity: ca.Sparsity, i: np.ndarray, j: np.ndarray) -> np.ndarray:
            r, c = (np.asarray(v) for v in sparsity.get_triplet())
            lookup = sp.csr_matrix((np.arange(1, r.size + 1), (r, c)), shape=(n, n))
            found: np.ndarray = np.asarray(lookup[i, j]).ravel() - 1
            return found

        small = []
        for k, blocks in groups.items():
            idx = np.array(blocks)
            i = np.repeat(idx, k, axis=1).ravel()
            j = np.tile(idx, (1, k)).ravel()
            small.append((k, len(blocks), positions(exact_sp, i, j), positions(block_sp, i, j)))
        big = [(idx, positions(block_sp, idx, idx)) for idx in large]
        return block_sp, small, big

    def _clip(self, hes: Any, margin: float) -> Any:
        """``H`` convexified block by block: the eigenvalues of each small diagonal block
        raised to at least ``margin``, each large block shifted so that its smallest
        eigenvalue is at least ``margin``."""
        nz_h = np.append(np.asarray(hes.nonzeros()), 0.0)  # position -1: a structural zero
        nz = np.asarray(ca.project(hes, self._h_sp).nonzeros())
        for k, n_b, pos_h, pos_b in self._groups:
            blk = nz_h[pos_h].reshape(n_b, k, k)
            blk = 0.5 * (blk + np.swapaxes(blk, 1, 2))
            w, v = np.linalg.eigh(blk)
            if np.any(w < margin):
                blk = np.einsum("bij,bj,bkj->bik", v, np.maximum(w, margin), v)
            nz[pos_b] = blk.ravel()
        if self._large:
            h_full = hes.sparse().tocsr()
            for idx, pos_diag in self._large:
                sub = h_full[idx][:, idx]
                sub = 0.5 * (sub + sub.T)
                lam_min = float(eigsh(sub, k=1, which="SA", tol=1e-6, return_eigenvectors=False)[0])
                if lam_min < margin:
                    nz[pos_diag] += margin - lam_min
        return ca.DM(self._h_sp, nz)

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.maximum(lbg - g, 0.0) + np.maximum(g - ubg, 0.0)
        return out

    def _eval_fg(self, x: np.ndarray, p: Any) -> tuple[float, np.ndarray]:
        try:
            f, g = self._fg(x, p)
        except RuntimeError:  # an evaluation error (NaN checks) counts as a rejected point
            return math.inf, np.full(self.ng, np.nan)
        return float(f), np.asarray(g).ravel()

    @staticmethod
    def _complementarity(lam: np.ndarray, val: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
        """Largest ``|lam| * slack`` to the bound ``lam`` acts on; a multiplier acting on
        an infinite bound (a wrong sign) counts with its size."""
        slack = np.where(lam > 0, hi - val, val - lo)
        with np.errstate(invalid="ignore"):
            prod = np.where(np.isfinite(slack), np.abs(lam) * np.abs(slack), np.abs(lam))
        return float(np.max(prod, initial=0.0))

    # ------------------------------------------------------------------ solve
    def _measures(
        self,
        x: np.ndarray,
        grad: np.ndarray,
        g: np.ndarray,
        jac_sp: Any,
        lam_x: np.ndarray,
        lam_g: np.ndarray,
        bounds: Bounds,
    ) -> tuple[float, float, float]:
        """Primal violation, scaled dual residual and scaled complementarity at ``x``."""
        lbx, ubx, lbg, ubg = bounds
        pr = float(np.max(self._violation(g, lbg, ubg), initial=0.0))
        dual = grad + jac_sp.T @ lam_g + lam_x
        mean_lam = (np.sum(np.abs(lam_g)) + np.sum(np.abs(lam_x))) / (self.nx + self.ng)
        s_d = max(1.0, mean_lam / 100.0)  # IPOPT's scaling of the dual measures
        du = float(np.max(np.abs(dual), initial=0.0)) / s_d
        co = max(
            self._complementarity(lam_g, g, lbg, ubg), self._complementarity(lam_x, x, lbx, ubx)
        )
        return pr, du, co / s_d

    def __call__(self, **args: Any) -> dict[str, Any]:
        o = self.opts
        self._stats = st = _Stats()
        p = ca.DM(np.asarray(args.get("p", np.zeros(0)), dtype=float))
        lbx, ubx, lbg, ubg = (
            np.asarray(args[k], dtype=float).ravel() for k in ("lbx", "ubx", "lbg", "ubg")
        )
        bounds: Bounds = (lbx, ubx, lbg, ubg)
        x = np.clip(np.asarray(args["x0"], dtype=float).ravel(), lbx, ubx)
        lam_g = np.asarray(args.get("lam_g0", np.zeros(self.ng)), dtype=float).ravel().copy()
        lam_x = np.asarray(args.get("lam_x0", np.zeros(self.nx)), dtype=float).ravel().copy()
        limit = o["max_wall_time_s"]
        deadline = None
        if limit is not None and math.isfinite(limit):
            deadline = time.perf_counter() + float(limit)
        self._filter: list[tuple[float, float]] = []
        f, g = math.nan, np.full(self.ng, np.nan)
        status = "Maximum_Iterations_Exceeded"
        damping = float(o["damping_start"])
        st.damping_max = damping
        t_start, alpha = time.perf_counter(), math.nan
        for it in range(o["max_iter"] + 1):
            st.iter_count = it
            try:
                f_dm, grad, g_dm, jac = self._jac_fg(x, p)
            except RuntimeError:  # CasADi's NaN checks
                f_dm = grad = g_dm = jac = None
            if f_dm is not None:
                f, g, grad = float(f_dm), np.asarray(g_dm).ravel(), np.asarray(grad).ravel()
            if f_dm is None or not all(np.all(np.isfinite(a)) for a in (np.asarray(f), g, grad)):
                status = "Invalid_Start_Point" if it == 0 else "Evaluation_Failed"
                break
            jac_sp = jac.sparse()
            pr, du, co = self._measures(x, grad, g, jac_sp, lam_x, lam_g, bounds)
            theta = float(np.sum(self._violation(g, lbg, ubg)))
            if it == 0:
                self._theta_max = 1e4 * max(1.0, theta)
                self._theta_min = 1e-4 * max(1.0, theta)
            st.history.append({"f": f, "pr": pr, "du": du, "co": co})
            _log.info(
                "sqp %d: NLP objective %.10g, violation %.2e, dual %.2e, step %s, %.2f s",
                it,
                f,
                pr,
                du,
                "-" if it == 0 else f"{alpha:.3g}",
                time.perf_counter() - t_start,
            )
            if pr <= o["tol_pr"] and du <= o["tol_du"] and co <= o["tol_du"]:
                status = "Solve_Succeeded"
                break
            if it == o["max_iter"]:
                break
            if deadline is not None and time.perf_counter() >= deadline:
                status = "Maximum_WallTime_Exceeded"
                break
            hes = self._hess(x, p, 1.0, lam_g)
            # far from a KKT point the per-node blocks are convexified (a convex QP, whose
            # step stays in the basin the start lies in); near it the exact Hessian gives
            # superlinear steps (benchmarks/ocp_examples.py --solvers sqp)
            if not (pr <= o["exact_pr"] and du <= o["exact_du"]):
                hes = self._clip(hes, o["clip_margin"])
            else:
                hes = ca.project(hes, self._h_sp)
            if damping > 0.0:
                hes = hes + damping * self._eye
            # near feasibility the QP's solution is near the last one: start IPOPT there
            # (not a first QP from a solution's multipliers: the seed's refined meshes
            # then took 20-28 s against 15-16 s)
            self._warm_qp = self._ipopt_qps and it > 0 and pr < o["warm_qp_pr"]
            qp = {
                "h": hes,
                "g": ca.DM(grad),
                "a": jac,
                "lba": lbg - g,
                "uba": ubg - g,
                "lbx": lbx - x,
                "ubx": ubx - x,
                "lam_a0": lam_g,
                "lam_x0": lam_x,
            }
            step, failure = self._step(x, p, f, theta, g, jac_sp, qp, bounds, deadline)
            if step is None:
                status = failure
                break
            x, alpha, lq_g, lq_x = step
            damping = self._damping(damping, alpha)
            lam_g = lam_g + alpha * (lq_g - lam_g)
            lam_x = lam_x + alpha * (lq_x - lam_x)
            self._detail("sqp %d: complementarity %.2e, damping %.1e", it, co, damping)
        st.return_status = status
        st.success = status == "Solve_Succeeded"
        return {
            "x": ca.DM(x),
            "f": ca.DM(f),
            "g": ca.DM(g),
            "lam_x": ca.DM(lam_x),
            "lam_g": ca.DM(lam_g),
            "lam_p": ca.DM.zeros(p.shape[0]),
        }

    def _step(
        self,
        x: np.ndarray,
        p: ca.DM,
        f: float,
        theta: float,
        g: np.ndarray,
        jac_sp: Any,
        qp: dict[str, Any],
        bounds: Bounds,
        deadline: float | None,
    ) -> tuple[Step | None, str]:
        """One accepted step ``(x_new, alpha, lam_g_qp, lam_x_qp)`` and "" -- or ``None``
        and the status why none was found. A failed QP or line search is retried with
        ``delta I`` added to the Hessian (shorter, better-conditioned steps)."""
        o, st = self.opts, self._stats
        hes, delta = qp["h"], 0.0
        while True:
            args = {**qp, "h": hes + delta * self._eye} if delta else qp
            d, lq_g, lq_x, ok, finite = self._solve_qp(args, deadline)
            if deadline is not None and time.perf_counter() >= deadline:
                return None, "Maximum_WallTime_Exceeded"
            if not ok and self._warm_qp:  # a warm QP that fails is solved again cold
                self._warm_qp = False
                st.qp_failures -= 1
                st.qp_warm_retries += 1
                continue
            if finite and (ok or np.any(d)):
                gd = float(np.asarray(qp["g"]).ravel() @ d)
                found = self._line_search(x, d, p, f, theta, gd, g, jac_sp, args, bounds, deadline)
                if found is not None:
                    if delta:
                        st.regularised += 1
                        st.delta_max_used = max(st.delta_max_used, delta)
                    x_new, alpha, mult = found
                    step_g, step_x = mult or (lq_g, lq_x)
                    return (x_new, alpha, step_g, step_x), ""
            else:
                self._detail("sqp: the QP failed (finite step: %s): regularise", finite)
            delta = self._raise(delta)
            if delta > o["delta_max"]:
                # the last QP's own verdict: a QP that did not solve is no line search's fault
                return None, "Line_Search_Failed" if finite and ok else "QP_Failed"

    def _detail(self, msg: str, *args: Any) -> None:
        """A line search's or QP's detail line: INFO with ``print_iteration``, else DEBUG."""
        _log.log(logging.INFO if self.opts["print_iteration"] else logging.DEBUG, msg, *args)

    def _damping(self, damping: float, alpha: float) -> float:
        """The next QPs' Hessian damping after a step of length ``alpha`` (point 7)."""
        o = self.opts
        if alpha < o["damping_below"]:
            damping = min(max(o["damping_first"], 10.0 * damping), o["delta_max"])
            self._stats.damping_max = max(self._stats.damping_max, damping)
            return damping
        if alpha == 1.0:
            return damping / 10.0 if damping > 1e-8 else 0.0
        return damping

    def _raise(self, delta: float) -> float:
        return self.opts["delta_first"] if delta == 0.0 else 10.0 * delta

    def _line_search(
        self,
        x: np.ndarray,
        d: np.ndarray,
        p: ca.DM,
        f: float,
        theta: float,
        gd: float,
        g: np.ndarray,
        jac_sp: Any,
        qp: dict[str, Any],
        bounds: Bounds,
        deadline: float | None,
    ) -> tuple[np.ndarray, float, tuple[np.ndarray, np.ndarray] | None] | None:
        """Backtracking filter line search (Waechter & Biegler 2006, without restoration),
        with one second-order correction after a rejected full step; ``None`` when no
        step was accepted. A NaN or infinite trial point is rejected like any other."""
        lbx, ubx, lbg, ubg = bounds
        alpha = 1.0
        for k in range(self.opts["max_iter_ls"]):
            x_t = np.clip(x + alpha * d, lbx, ubx)
            f_t, g_t = self._eval_fg(x_t, p)
            if self._acceptable(f, theta, gd, alpha, f_t, g_t, lbg, ubg):
                return x_t, alpha, None
            if k == 0 and self.opts["soc"] and math.isfinite(f_t) and np.all(np.isfinite(g_t)):
                # rows' bounds shifted by the linearisation's error at the full step
                shift = g_t - g - jac_sp @ d
                soc = {**qp, "lba": qp["lba"] - shift, "uba": qp["uba"] - shift}
                d_c, lc_g, lc_x, ok_c, finite = self._solve_qp(soc, deadline)
                if finite and ok_c:  # a failed correction QP's step is no correction
                    x_c = np.clip(x + d_c, lbx, ubx)
                    f_c, g_c = self._eval_fg(x_c, p)
                    if self._acceptable(f, theta, gd, 1.0, f_c, g_c, lbg, ubg):
                        self._stats.soc_accepted += 1
                        return x_c, 1.0, (lc_g, lc_x)
            alpha *= 0.5
        return None

    def _acceptable(
        self,
        f: float,
        theta: float,
        gd: float,
        alpha: float,
        f_t: float,
        g_t: np.ndarray,
        lbg: np.ndarray,
        ubg: np.ndarray,
    ) -> bool:
        """The filter's acceptance test of a trial point (and the filter's update)."""
        if not (math.isfinite(f_t) and np.all(np.isfinite(g_t))):
            return False
        theta_t = float(np.sum(self._violation(g_t, lbg, ubg)))
        if theta_t > self._theta_max:
            return False
        g_theta, g_f = 1e-5, 1e-5
        for th_j, f_j in self._filter:
            if theta_t >= (1 - g_theta) * th_j and f_t >= f_j - g_f * th_j:
                return False
        eta: float = self.opts["armijo"]
        # switching condition: a step that mainly decreases f must decrease it (Armijo)
        f_type = gd < 0 and alpha * (-gd) ** 2.3 > theta**1.1 and theta <= self._theta_min
        if f_type:
            return f_t <= f + eta * alpha * gd
        ok = theta_t <= (1 - g_theta) * theta or f_t <= f - g_f * theta
        if ok and not (gd < 0 and f_t <= f + eta * alpha * gd):
            self._filter.append(((1 - g_theta) * theta, f - g_f * theta))
        return ok

    def stats(self) -> dict[str, Any]:
        return self._stats.as_dict()
