"""The registered NLP solvers (:data:`REGISTRY`): ``"ipopt"`` (interior point), ``"sqp"``
(gpmform's own SQP, :mod:`gpmform.ocp.sqp`) and ``"sqpmethod"`` (CasADi's SQP, kept for
comparison), each a :class:`~gpmform.ocp.registry.SolverSpec` that owns its defaults,
option checks, warm-start and restart options and statistics.

All are selected by name; plugin options are merged over gpmform's defaults
(:func:`~gpmform.ocp.registry.merge`), and an option given as ``None`` removes gpmform's
default (``{"convexify_strategy": None}``: no convexification).
Defaults were chosen by measurement (``benchmarks/ocp_examples.py``).

IPOPT
    ``tol=1e-9``, adaptive barrier. Warm re-solves (``Transcription.solve(warm=sol)``) use a
    second IPOPT instance with IPOPT's warm-start options.

SQP (``"sqp"``)
    See :mod:`gpmform.ocp.sqp`: its options are :data:`gpmform.ocp.sqp.SQP_DEFAULTS` plus
    gpmform's ``start_multipliers``; it starts from least-squares multipliers unless
    given a primal-dual start.

CasADi sqpmethod (``"sqpmethod"``): exact Hessian, convexified
    ``sqpmethod`` with the exact Lagrangian Hessian convexified by eigenvalue clipping
    (``convexify_strategy="eigen-clip"``, margin 1e-7), a line search on the l1 merit
    function, and an active-set (qpOASES) or interior-point (PIQP) sparse QP solver.
    Why (``benchmarks/ocp_examples.py``):

    * *Eigenvalue clipping, not regularisation*: ``"regularize"`` (a Gershgorin shift of
      the whole Hessian) did not converge in 300 iterations on a 20-node leader problem or
      the Moon lander, and ``hessian_approximation="limited-memory"`` crawls.
    * *Lifted global unknowns* (``Transcription(lift=True)``, the default for ``"sqpmethod"``).
      With a free final time every collocation row contains ``tf * f(x_k, u_k)``, so the
      Hessian is an arrowhead that couples all nodes through tf, and CasADi's convexifier
      (``casadi_cvx_symm_schur``) stalls on that dense, rank-deficient block until
      ``max_iter_eig``: sqpmethod then returns *without a status* ("SQP_aborted"). Per-node
      copies of t0, tf and the static parameters, tied to the master copy by equality rows,
      make the Hessian block diagonal by node: small blocks, no stall, a sparse QP, and the
      same NLP optimum and multipliers (the Moon lander solves on its first mesh).
    * *QP solver*: qpOASES (active set) on a cold start, where it is robust; the CasADi
      wheels lack the sparse solvers its Schur-complement mode needs, so it is slow on large
      meshes. PIQP (sparse proximal interior point, :data:`SQP_WARM_QPSOL`) when the solve
      starts from a previous solution (mesh refinement, ``guess=``/``warm=``): much faster
      per QP, but from a straight-line guess it returns huge multipliers on the degenerate
      first QPs. Naming ``qpsol`` in the options turns the switch off.
    * *Tolerances*: sqpmethod's ``tol_du`` is absolute on the Lagrangian gradient (IPOPT
      scales its own by the multipliers); tighter than ``tol_du=1e-6`` (CasADi's default)
      stalls at the residual the clip margin leaves on zero-curvature directions, and 1e-6
      still gives Gong-Kang-Ross costates to 1e-9. ``tol_pr=1e-9``.
    * *Limits.* ``max_iter=300``; ``max_iter_eig=5000`` (CasADi's 50 aborts on blocks of a
      few dozen); ``max_iter_ls=30``. A wall-clock budget, gpmform's own option
      ``max_wall_time_s`` (default :data:`SQP_MAX_WALL_TIME_S`; ``None`` disables it), is
      enforced by an iteration callback: the status is then "Maximum_WallTime_Exceeded".
      sqpmethod has no CPU-time option of its own; one QP cannot be interrupted.
    * *Elastic mode* (``elastic_mode=True``) is available but off: qpOASES's least-violation
      step recovers from infeasible linearised constraints, and elastic mode was slower for
      the same answer.

A missing sqpmethod status is reported as ``"SQP_aborted"``. ``stats["qpsol"]`` records
the QP solver used by each SQP solve.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import functools
import math
import os
import re
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import casadi as ca

from .registry import (
    OptionError,
    Registry,
    SolverError,
    SolverSpec,
    UnknownSolver,
    merge,
    pruned,
)
from .sqp import QPSOL_DEFAULTS, SQP, SQP_DEFAULTS

__all__ = [
    "SolverError",
    "OptionError",
    "UnknownSolver",
    "REGISTRY",
    "RESTART_OPTIONS",
    "WALL_TIME_STATUS",
    "capped_wall_time",
    "check_options",
    "make_solver",
    "read_stats",
    "SOLVERS",
    "WARM_OPTIONS",
    "default_options",
]

#: Values of gpmform's SQP option ``start_multipliers``: "auto" (least-squares when the
#: solve starts from a solution, else zero), "least-squares" (always), "zero" (never).
START_MULTIPLIERS = ("auto", "least-squares", "zero")

#: The status of a solve its wall-clock option stopped (IPOPT's, and both SQPs')
WALL_TIME_STATUS = "Maximum_WallTime_Exceeded"

#: Wall-clock budget of one SQP solve, seconds (option ``max_wall_time_s`` of both SQPs)
SQP_MAX_WALL_TIME_S = SQP_DEFAULTS["max_wall_time_s"]

#: QP solver of sqpmethod solves that start from a previous solution (module docstring)
SQP_WARM_QPSOL = "piqp"

#: gpmform's own options of both SQPs (not passed to sqpmethod)
_SQP_OWN = ("max_wall_time_s", "start_multipliers")

#: the limits that stop either SQP: status -> (option, unit)
_SQP_LIMITS = MappingProxyType(
    {
        "Maximum_Iterations_Exceeded": ("max_iter", ""),
        WALL_TIME_STATUS: ("max_wall_time_s", " s"),
    }
)


# ---------------------------------------------------------------------- IPOPT
class Ipopt(SolverSpec):
    """IPOPT (interior point, MUMPS), through CasADi's ``nlpsol``."""

    name = "ipopt"
    title = "IPOPT, interior point"
    #: CasADi's ``nlpsol`` plugin
    plugin = "ipopt"
    defaults = MappingProxyType(
        {"print_level": 0, "sb": "yes", "tol": 1e-9, "max_iter": 3000, "mu_strategy": "adaptive"}
    )
    #: a refined mesh starts from the previous one's optimum: near the end of the barrier
    #: path, variables pushed little off their bounds (``ocp.RESTART_OPTIONS``)
    restart = MappingProxyType({"mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6})
    #: IPOPT's primal-dual warm start, 1e-9 off the bounds (``WARM_OPTIONS``)
    warm = MappingProxyType(
        {
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-9,
            "warm_start_bound_frac": 1e-9,
            "warm_start_slack_bound_frac": 1e-9,
            "warm_start_slack_bound_push": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-6,
        }
    )
    wall_time_key = "max_wall_time"
    limits = MappingProxyType(
        {
            "Maximum_Iterations_Exceeded": ("max_iter", ""),
            WALL_TIME_STATUS: ("max_wall_time", " s"),
            "Maximum_CpuTime_Exceeded": ("max_cpu_time", " s"),
        }
    )
    #: iterations of the one-variable NLP that checks an option (None: to convergence)
    check_max_iter: int | None = None

    def make(
        self,
        nlp: dict[str, Any],
        options: Mapping[str, Any],
        *,
        expand: bool,
        derivatives: dict[str, Any] | None = None,
    ) -> Any:
        return _IpoptSolver(self, nlp, dict(options), expand, derivatives)

    def check(self, options: Mapping[str, Any], base: Mapping[str, Any]) -> None:
        for key, value in options.items():
            if key in _SQP_OWN:
                raise OptionError(key, "is an option of the SQP solver; remove it for IPOPT")
            _check_ipopt_value(self, key, value, base)
            reason = _refusal(self, {key: value}, base)
            if reason:
                raise OptionError(key, reason)

    def nlpsol_options(self, plugin: Mapping[str, Any]) -> dict[str, Any]:
        """CasADi ``nlpsol`` options that run IPOPT with ``plugin``."""
        return {"ipopt": dict(plugin), "print_time": False, "error_on_fail": False}


# ---------------------------------------------------------------------- gpmform's SQP
class GpmformSQP(SolverSpec):
    """gpmform's SQP (:mod:`gpmform.ocp.sqp`); with ``engine = "sqpmethod"``, CasADi's."""

    name = "sqp"
    title = "gpmform's SQP, IPOPT per QP"
    defaults = MappingProxyType({**SQP_DEFAULTS, "start_multipliers": "auto"})
    wall_time_key = "max_wall_time_s"
    limits = _SQP_LIMITS
    own_keys = ("start_multipliers",)
    engines = MappingProxyType({"gpmform": "sqp", "sqpmethod": "sqpmethod"})
    qp_bound = ("qpsol", "qpsol_options", "exact_pr", "exact_du", "warm_qp_pr")
    full_hessian = True
    start_multipliers = "any"

    def plugin_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """Its defaults < ``options`` (``None`` kept: it has meanings of its own here, such
        as no wall-clock budget), ``qpsol_options`` over the chosen QP solver's defaults."""
        out = merge(self.defaults, options)
        given = out.get("qpsol_options") or {}
        out["qpsol_options"] = pruned(merge(QPSOL_DEFAULTS.get(out["qpsol"], {}), given))
        return out

    def make(
        self,
        nlp: dict[str, Any],
        options: Mapping[str, Any],
        *,
        expand: bool,
        derivatives: dict[str, Any] | None = None,
    ) -> Any:
        return _OwnSQP(self, nlp, self.plugin_options(options), expand, derivatives)

    def check(self, options: Mapping[str, Any], base: Mapping[str, Any]) -> None:
        """gpmform's own SQP: its option names, values checked as it runs."""
        for key, value in options.items():
            if key in _SQP_OWN:
                _check_own_sqp_option(key, value)
            elif key in ("qpsol", "qpsol_options"):
                _check_qp_option(key, value, {**self.defaults, **base, **options}["qpsol"])
            elif key not in SQP_DEFAULTS:
                raise OptionError(
                    key, f"is not an option of gpmform's SQP ({', '.join(SQP_DEFAULTS)})"
                )
            else:
                _check_number(key, value, SQP_DEFAULTS[key])

    def known_options(self) -> tuple[str, ...]:
        return (*SQP_DEFAULTS, *_SQP_OWN, self.engine_key)

    def stats(self, solver: Any, res: Mapping[str, Any]) -> dict[str, Any]:
        out = super().stats(solver, res)
        st = solver.stats()
        out["qpsol"] = solver.used_qpsol
        for k in (
            "qp_solves",
            "qp_failures",
            "qp_time_s",
            "soc_accepted",
            "regularised",
            "damping_max",
            "qp_warm_retries",
        ):
            out[k] = st.get(k)
        return out


# ---------------------------------------------------------------------- CasADi's sqpmethod
class SqpMethod(SolverSpec):
    """CasADi's ``sqpmethod``: exact Hessian convexified by eigenvalue clipping, a sparse
    QP solver (see the module docstring)."""

    name = "sqpmethod"
    title = "CasADi's sqpmethod (kept for comparison)"
    #: CasADi's ``nlpsol`` plugin
    plugin = "sqpmethod"
    defaults = MappingProxyType(
        {
            "qpsol": "qpoases",
            "convexify_strategy": "eigen-clip",
            "convexify_margin": 1e-7,
            "max_iter_eig": 5000,
            "max_iter_ls": 30,
            "hessian_approximation": "exact",
            "max_iter": 300,
            "tol_pr": 1e-9,
            "tol_du": 1e-6,
            "min_step_size": 1e-12,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "error_on_fail": False,
            "max_wall_time_s": SQP_MAX_WALL_TIME_S,
            "start_multipliers": "auto",
        }
    )
    #: the QP solvers' own defaults; IPOPT as sqpmethod's QP solver (``nlpsol``, CasADi
    #: deriving the QP) takes the caller's options alone
    qp_defaults = MappingProxyType({k: v for k, v in QPSOL_DEFAULTS.items() if k != "nlpsol"})
    wall_time_key = "max_wall_time_s"
    limits = _SQP_LIMITS
    own_keys = _SQP_OWN
    engines = MappingProxyType({"sqpmethod": "sqpmethod"})
    qp_bound = ("qpsol", "qpsol_options", "convexify_strategy", "convexify_margin", "max_iter_eig")
    lift = True
    full_hessian = True
    start_multipliers = "solution"
    #: one iteration of the one-variable NLP is enough to check an option
    check_max_iter: int | None = 1

    def default_options(self) -> dict[str, Any]:
        return self.plugin_options({})

    def plugin_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """Its defaults, the chosen QP solver's defaults, ``options`` over them; ``None``
        dropped."""
        qpsol = options.get("qpsol", self.defaults["qpsol"])
        qp = {"qpsol_options": self.qp_defaults.get(qpsol, {})}
        return pruned(merge(self.defaults, qp, options))

    def make(
        self,
        nlp: dict[str, Any],
        options: Mapping[str, Any],
        *,
        expand: bool,
        derivatives: dict[str, Any] | None = None,
    ) -> Any:
        return _SqpMethodSolver(self, nlp, dict(options), expand, derivatives)

    def check(self, options: Mapping[str, Any], base: Mapping[str, Any]) -> None:
        for key, value in options.items():
            if key in _SQP_OWN:
                _check_own_sqp_option(key, value)
                continue
            reason = _refusal(self, {key: value}, base)
            if not reason and key == "max_iter" and isinstance(value, int) and value < 0:
                reason = f"must be >= 0 (got {value})"
            if reason:
                raise OptionError(key, reason)

    def nlpsol_options(self, plugin: Mapping[str, Any]) -> dict[str, Any]:
        """CasADi ``nlpsol`` options that run sqpmethod with ``plugin``."""
        return {**plugin, "print_time": False}

    def stats(self, solver: Any, res: Mapping[str, Any]) -> dict[str, Any]:
        out = super().stats(solver, res)
        clock = solver.clock
        if out["status"] == "User_Requested_Stop" and clock is not None and clock.stopped:
            out["status"] = WALL_TIME_STATUS
        out["qpsol"] = solver.used_qpsol
        return out


#: The registered solvers (a new one: its :class:`~gpmform.ocp.registry.SolverSpec` and a
#: line here)
REGISTRY = Registry(Ipopt(), GpmformSQP(), SqpMethod())

#: The registered solvers' names
SOLVERS = tuple(REGISTRY)

#: IPOPT's primal-dual warm start over a cold solve's options: what a warm re-solve uses
#: unless the caller gives ``warm_options``
WARM_OPTIONS: dict[str, Any] = dict(REGISTRY["ipopt"].warm or {})

#: IPOPT options of a solve on a refined mesh (``RefineOptions.restart_options``)
RESTART_OPTIONS: dict[str, Any] = dict(REGISTRY["ipopt"].restart or {})


def default_options(name: str) -> dict[str, Any]:
    """The plugin options gpmform uses for solver ``name`` (a copy)."""
    return REGISTRY[name].default_options()


def capped_wall_time(
    name: str, options: dict[str, Any], left_s: float
) -> tuple[dict[str, Any], bool]:
    """``options`` of solver ``name`` with its wall-clock option at most ``left_s`` seconds
    (a caller's deadline), and whether ``left_s`` is the binding limit.

    The options' own limit wins where it is shorter (IPOPT's default: none; gpmform's
    SQP's :data:`~gpmform.ocp.sqp.SQP_DEFAULTS`, sqpmethod's :data:`SQP_MAX_WALL_TIME_S`;
    ``None``: none). Why: a deadline over several solves must hold inside each one, while a
    caller's tighter per-solve limit stays its own.
    """
    return REGISTRY.resolve(name, options).capped_wall_time(options, left_s)


def _without_engine(name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` without the ``engine`` key, where solver ``name`` reads it."""
    named = REGISTRY[name]
    return {k: v for k, v in options.items() if not (named.engines and k == named.engine_key)}


def check_options(name: str, options: dict[str, Any], base: dict[str, Any] | None = None) -> None:
    """Check each of ``options`` of solver ``name`` on a one-variable NLP, before a solve.

    Every option is given alone (over gpmform's defaults and ``base``, the caller's own
    options) to a solver built for
    min x^2 s.t. -1 <= x <= 1 and run once, so that the solver's own checks of names,
    types and ranges run in milliseconds instead of after the real problem is built.

    Raises
    ------
    OptionError
        Naming the first refused option and the solver's reason (one line).
    """
    base = dict(base or {})
    spec = REGISTRY.resolve(name, {**base, **options})
    spec.check(_without_engine(name, options), _without_engine(name, base))


def make_solver(
    name: str,
    nlp: dict[str, Any],
    options: dict[str, Any],
    *,
    expand: bool,
    derivatives: dict[str, Any] | None = None,
) -> Any:
    """The solver ``name`` for ``nlp``; ``derivatives``: derivative Functions as ``nlpsol``
    options (``jac_g``/``jac_fg``, ``hess_lag``; see :mod:`gpmform.ocp.structure`). The
    option ``engine`` of ``"sqp"`` ("gpmform" or "sqpmethod") picks the SQP that runs."""
    spec = REGISTRY.resolve(name, options)
    return spec.make(nlp, _without_engine(name, options), expand=expand, derivatives=derivatives)


def read_stats(solver: Any, res: dict[str, Any]) -> dict[str, Any]:
    """``status``, ``success``, ``iterations`` of ``solver``'s last solve, and its own."""
    spec: SolverSpec = solver.spec
    return spec.stats(solver, res)


# ---------------------------------------------------------------------- the solvers
def _sqp_start(options: dict[str, Any]) -> str:
    """``start_multipliers`` taken out of an SQP's ``options`` (checked); IPOPT's
    ``warm_options`` refused."""
    if "warm_options" in options:
        raise SolverError("warm_options is an IPOPT option (remove it, or use 'ipopt')")
    start = options.pop("start_multipliers", "auto")
    if start not in START_MULTIPLIERS:
        raise SolverError(
            f"sqp option start_multipliers must be one of {START_MULTIPLIERS} (got {start!r})"
        )
    return str(start)


class _CasadiSolver:
    """A CasADi ``nlpsol`` of one spec, with the transcription's derivatives."""

    def __init__(
        self,
        spec: Ipopt | SqpMethod,
        nlp: dict[str, Any],
        expand: bool,
        derivatives: dict[str, Any] | None,
    ):
        self.spec = spec
        self.name = spec.name
        self._given: dict[str, Any] = dict(derivatives or {})
        self._nlp = nlp
        # the given functions are already per-node SX
        self._expand = False if self._given else expand
        self.start_multipliers = "auto"
        self.clock: _WallClock | None = None
        self.used_qpsol: str | None = None
        #: the solver of the last solve (each subclass sets it to its cold solver first)
        self.last: ca.Function

    def _calc(self) -> dict[str, Any]:
        # the parameters' multipliers need CasADi AD through the node functions, which
        # compiled ones do not have; gpmform does not use them
        return {"calc_lam_p": False} if self._given else {}

    def _nlpsol(self, plugin: Mapping[str, Any], label: str) -> ca.Function:
        opts = {
            **self.spec.nlpsol_options(plugin),
            "expand": self._expand,
            **self._calc(),
            **self._given,
        }
        if self.clock is not None:
            opts["iteration_callback"] = self.clock
        return ca.nlpsol(label, self.spec.plugin, self._nlp, opts)

    def stats(self) -> dict[str, Any]:
        return self.last.stats()


class _IpoptSolver(_CasadiSolver):
    """IPOPT, and a second IPOPT with the warm-start options for primal-dual re-solves."""

    def __init__(
        self,
        spec: Ipopt,
        nlp: dict[str, Any],
        options: dict[str, Any],
        expand: bool,
        derivatives: dict[str, Any] | None,
    ):
        super().__init__(spec, nlp, expand, derivatives)
        #: IPOPT options of primal-dual warm re-solves (gpmform's option), else the
        #: spec's warm start over the cold solve's
        warm_given = options.pop("warm_options", None)
        if "start_multipliers" in options:
            raise SolverError(
                "start_multipliers is an SQP option; IPOPT fits its own start multipliers "
                "(remove it, or use solver 'sqp')"
            )
        plugin = spec.plugin_options(options)
        self._plugin = plugin
        self._cold = self._nlpsol(plugin, "gpm_ipopt")
        self._warm: ca.Function | None = None
        if warm_given is None:
            self._warm_plugin = merge(plugin, spec.warm)
        else:
            self._warm_plugin = spec.plugin_options(dict(warm_given))
        self.last = self._cold

    def solve(
        self, args: dict[str, Any], warm: bool = False, from_solution: bool = False
    ) -> dict[str, Any]:
        """Run IPOPT; ``warm``: a primal-dual start (the warm-start options)."""
        solver = self._cold
        if warm:
            if self._warm is None:
                self._warm = self._nlpsol(self._warm_plugin, "gpm_ipopt")
            solver = self._warm
        self.last = solver
        with heap_padding():
            out: dict[str, Any] = solver(**args)
        return out


class _SqpMethodSolver(_CasadiSolver):
    """CasADi's sqpmethod, with a wall clock and the warm QP solver from a solution."""

    spec: SqpMethod

    def __init__(
        self,
        spec: SqpMethod,
        nlp: dict[str, Any],
        options: dict[str, Any],
        expand: bool,
        derivatives: dict[str, Any] | None,
    ):
        super().__init__(spec, nlp, expand, derivatives)
        plugin = spec.plugin_options(options)
        limit = plugin.pop("max_wall_time_s", None)
        if limit is not None and math.isfinite(limit):
            self.clock = _WallClock(nlp, limit)
        self.start_multipliers = _sqp_start(plugin)
        # switch to the warm QP solver only while the caller has not chosen a QP solver
        self._auto_qpsol = "qpsol" not in options
        self._plugin = plugin
        self._cold = self._make(plugin)
        self._warm: ca.Function | None = None
        self.last = self._cold
        self.used_qpsol = plugin.get("qpsol")

    def _make(self, plugin: Mapping[str, Any]) -> ca.Function:
        with _quiet_c_stdout():  # qpOASES prints its licence banner on construction
            return self._nlpsol(plugin, "gpm_sqp")

    def solve(
        self, args: dict[str, Any], warm: bool = False, from_solution: bool = False
    ) -> dict[str, Any]:
        """Run sqpmethod; from a solution (``warm``, ``from_solution``) with the warm QP
        solver unless the caller chose one."""
        solver = self._cold
        self.used_qpsol = self._plugin.get("qpsol")
        if self._auto_qpsol and (warm or from_solution):
            if self._warm is None:
                w = copy.deepcopy(self._plugin)
                w["qpsol"] = SQP_WARM_QPSOL
                w["qpsol_options"] = copy.deepcopy(self.spec.qp_defaults[SQP_WARM_QPSOL])
                self._warm = self._make(w)
            solver = self._warm
            self.used_qpsol = SQP_WARM_QPSOL
        self.last = solver
        if self.clock is not None:
            self.clock.start = time.perf_counter()
            self.clock.stopped = False
        with _quiet_c_stdout():
            out: dict[str, Any] = solver(**args)
        return out

    def stats(self) -> dict[str, Any]:
        try:
            return self.last.stats()
        except RuntimeError:  # sqpmethod can stop without setting a return status
            return {"return_status": "SQP_aborted", "success": False, "iter_count": -1}


class _OwnSQP:
    """gpmform's SQP (:mod:`gpmform.ocp.sqp`) behind the interface of the CasADi solvers."""

    def __init__(
        self,
        spec: GpmformSQP,
        nlp: dict[str, Any],
        options: dict[str, Any],
        expand: bool,
        derivatives: dict[str, Any] | None,
    ):
        self.spec = spec
        self.name = spec.name
        self.clock = None
        options = dict(options)
        self.start_multipliers = _sqp_start(options)
        try:
            self._sqp = SQP(nlp, options, derivatives, expand)
        except ValueError as exc:
            raise SolverError(str(exc)) from None
        self.used_qpsol = self._sqp.opts["qpsol"]
        self.last = self._sqp

    def solve(
        self, args: dict[str, Any], warm: bool = False, from_solution: bool = False
    ) -> dict[str, Any]:
        """Run the SQP (``warm``, ``from_solution``: the start multipliers say it all)."""
        with heap_padding():  # MUMPS inside IPOPT, once per QP
            return self._sqp(**args)

    def stats(self) -> dict[str, Any]:
        return self._sqp.stats()


class _WallClock(ca.Callback):
    """An sqpmethod iteration callback that stops the solve after ``limit_s`` seconds."""

    def __init__(self, nlp: dict[str, Any], limit_s: float):
        ca.Callback.__init__(self)
        nx, ng = nlp["x"].shape[0], nlp["g"].shape[0]
        npar = nlp["p"].shape[0] if "p" in nlp else 0
        self._shapes = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": npar}
        self.limit_s = float(limit_s)
        self.start = time.perf_counter()
        self.stopped = False
        self.construct("gpm_wall_clock", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._shapes[ca.nlpsol_out(i)], 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        self.stopped = time.perf_counter() - self.start > self.limit_s
        return [1 if self.stopped else 0]


#: glibc ``mallopt`` parameter numbers (malloc.h)
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
#: glibc's default top pad, and the mmap threshold its own adjustment stops at on 64-bit
#: systems (DEFAULT_MMAP_THRESHOLD_MAX; the trim threshold follows at twice it)
_GLIBC_TOP_PAD, _MMAP_THRESHOLD_MAX = 128 * 1024, 32 * 2**20
#: heap kept at the top while IPOPT runs
HEAP_PAD_BYTES = 256 * 2**20
#: environment variables through which a user tunes glibc's malloc: then gpmform does not
_MALLOC_ENV = (
    "MALLOC_TOP_PAD_",
    "MALLOC_MMAP_THRESHOLD_",
    "MALLOC_TRIM_THRESHOLD_",
    "GLIBC_TUNABLES",
)
_heap_lock = threading.Lock()
_heap_depth = 0


@contextlib.contextmanager
def heap_padding() -> Iterator[None]:
    """Keep :data:`HEAP_PAD_BYTES` of freed heap while IPOPT runs (glibc only).

    MUMPS allocates and frees its factorisation workspace at every iteration; with glibc's
    defaults the freed top of the heap goes back to the kernel and the next factorisation
    faults the pages in again: on the seed about a tenth of the solve in system time
    (IPOPT's timing statistics), which the pad removes.

    Any ``mallopt`` of these parameters turns glibc's self-adjusting mmap threshold off
    for the rest of the process, so afterwards the thresholds are left where that
    adjustment ends for large blocks (mmap above 32 MiB, trim above 64 MiB) with the
    default top pad, and ``malloc_trim`` gives the pad back. Nested and concurrent solves
    share one padding (the outermost sets and restores it). Nothing is changed elsewhere
    than glibc, or when the user tunes malloc through ``MALLOC_*_`` or ``GLIBC_TUNABLES``.
    """
    global _heap_depth
    libc = _glibc()
    if libc is None or any(v in os.environ for v in _MALLOC_ENV):
        yield
        return
    with _heap_lock:
        if _heap_depth == 0:
            libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)
            libc.mallopt(_M_TRIM_THRESHOLD, 2 * HEAP_PAD_BYTES)
            libc.mallopt(_M_TOP_PAD, HEAP_PAD_BYTES)
        _heap_depth += 1
    try:
        yield
    finally:
        with _heap_lock:
            _heap_depth -= 1
            if _heap_depth == 0:
                libc.mallopt(_M_TOP_PAD, _GLIBC_TOP_PAD)
                libc.mallopt(_M_TRIM_THRESHOLD, 2 * _MMAP_THRESHOLD_MAX)
                libc.malloc_trim(0)


@functools.cache
def _glibc() -> Any:
    if sys.platform != "linux":
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        libc.malloc_trim.argtypes = [ctypes.c_size_t]
        return libc
    except (OSError, AttributeError):  # musl and others have no mallopt
        return None


#: IPOPT's integer options are C ints: CasADi wraps a larger value round
_C_INT_MAX = 2**31 - 1

#: the keys of ``qpsol_options`` for IPOPT as gpmform's QP solver (``qpsol = "nlpsol"``)
_NLPSOL_QP_KEYS = ("nlpsol", "nlpsol_options", "error_on_fail", "print_time")


def _check_ipopt_value(spec: Ipopt, key: str, value: Any, base: Mapping[str, Any]) -> None:
    """What IPOPT's own check lets through: a bool (CasADi passes it as 0/1), NaN, a whole
    number beyond a C int for an integer option (CasADi wraps it round: 4294967301 -> 5)."""
    if isinstance(value, bool):
        raise OptionError(key, f"IPOPT takes numbers or strings such as 'yes'/'no' (got {value!r})")
    if isinstance(value, float) and math.isnan(value):
        raise OptionError(key, "must be a number, not NaN")
    whole = isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    # an integer option wraps 2**31 to a negative value its range refuses; a real one takes it
    if whole and abs(value) > _C_INT_MAX and _refusal(spec, {key: 2**31}, base):
        raise OptionError(
            key, f"{value:.0f} is beyond IPOPT's integer range (at most {_C_INT_MAX})"
        )


def _check_qp_option(key: str, value: Any, qpsol: str) -> None:
    """gpmform's SQP: ``qpsol`` a CasADi conic plugin's name, ``qpsol_options`` a table
    (for ``qpsol = "nlpsol"``, IPOPT as the QP solver: the keys gpmform passes on)."""
    if key == "qpsol":
        if not isinstance(value, str) or not value:
            raise OptionError(
                key, f"must be the name of a CasADi QP solver such as 'nlpsol' (got {value!r})"
            )
        return
    if value is None:
        return
    if not isinstance(value, dict):
        raise OptionError(key, f"must be a table of the QP solver's options (got {value!r})")
    inner = value.get("nlpsol_options")
    if inner is not None and not isinstance(inner, dict):
        raise OptionError(
            f"{key}.nlpsol_options", f"must be a table of IPOPT options (got {inner!r})"
        )
    unknown = sorted(set(value) - set(_NLPSOL_QP_KEYS)) if qpsol == "nlpsol" else []
    if unknown:
        raise OptionError(
            f"{key}.{unknown[0]}",
            f"is not an option of IPOPT as the QP solver ({', '.join(_NLPSOL_QP_KEYS)}; "
            "IPOPT's own go in nlpsol_options as 'ipopt.NAME')",
        )


def _check_number(key: str, value: Any, default: Any) -> None:
    """A numeric option of gpmform's SQP: a number >= 0 of its default's kind."""
    if isinstance(default, bool) or not isinstance(default, int | float):
        return
    kind = int if isinstance(default, int) else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or not value >= 0:
        what = "an integer" if kind is int else "a number"
        raise OptionError(key, f"must be {what} >= 0 (got {value!r})")


def _check_own_sqp_option(key: str, value: Any) -> None:
    if key == "start_multipliers" and value not in START_MULTIPLIERS:
        raise OptionError(key, f"must be one of {', '.join(START_MULTIPLIERS)} (got {value!r})")
    if key == "max_wall_time_s" and (
        isinstance(value, bool) or not isinstance(value, int | float) or not value > 0
    ):
        raise OptionError(key, f"must be a number of seconds > 0 (got {value!r})")


def _refusal(spec: Ipopt | SqpMethod, option: dict[str, Any], base: Mapping[str, Any]) -> str:
    """Why the solver refuses ``option`` (over ``base``) on a tiny NLP ("" if it accepts)."""
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": x * x, "g": x}
    try:
        with _captured_c_output() as text:
            given = spec.plugin_options(merge(base, option))
            plugin = {k: v for k, v in given.items() if k not in spec.own_keys}
            if spec.check_max_iter is not None and "max_iter" not in option:
                plugin["max_iter"] = spec.check_max_iter
            solver = ca.nlpsol("gpm_check", spec.plugin, nlp, spec.nlpsol_options(plugin))
            solver(x0=0.5, lbg=-1, ubg=1)
            status = str(solver.stats().get("return_status", ""))
    except (RuntimeError, NotImplementedError, TypeError) as exc:
        return _reason(str(exc), text())
    if status in ("Invalid_Option", "Invalid_Problem_Definition", "Internal_Error"):
        return f"the solver stops with {status} (e.g. a linear solver that is not installed)"
    return ""


def _reason(error: str, printed: str) -> str:
    """One line from what the solver raised or printed (source locations dropped)."""
    lines = [ln.strip() for ln in printed.splitlines() if ln.strip()]
    for i, line in enumerate(lines):
        if line.startswith("Setting:"):
            rest = lines[i + 1 :]
            valid = [ln.split()[0] for ln in rest if ln and printed.find("\t" + ln) >= 0][:12]
            rng = [ln for ln in rest if "<=" in ln or " < " in ln][:1]
            hint = f"; valid: {', '.join(valid)}" if valid else (f"; range {rng[0]}" if rng else "")
            m = re.match(r'Setting: "(.*)" is not a valid setting', line)
            return (f'"{m.group(1)}" is not a valid setting' if m else line) + hint
    for line in [*error.splitlines(), *lines]:
        m = re.search(r"(Unknown option: .*|No such IPOPT option: .*|Plugin .* not found.*"
                      r"|Illegal type .*|type mismatch.*)", line)  # fmt: skip
        if m:
            return m.group(1).strip()[:200]
    for line in lines:
        if "Exception" in line or "not" in line.lower() or "error" in line.lower():
            return re.sub(r"^\S*\.(cpp|hpp):\d+: ", "", line)[:200]
    last = error.strip().splitlines()[-1] if error.strip() else "refused by the solver"
    return re.sub(r"^\S*\.(cpp|hpp):\d+: ", "", last.strip())[:200]


@contextlib.contextmanager
def _captured_c_output() -> Iterator[Any]:
    """Capture what C libraries write to file descriptors 1 and 2 (the solver's option
    diagnostics); yields a function returning the text."""
    import io
    import tempfile

    box = {"text": ""}
    py_out = io.StringIO()  # CasADi's Python module prints the solver's output through Python
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_out):
                yield lambda: box["text"]
        finally:
            _flush_c_stdio()  # C stdio buffers what the solver printed: into tmp, now
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            box["text"] = tmp.read(20000).decode("utf-8", "replace") + py_out.getvalue()


def _flush_c_stdio() -> None:
    libc = _glibc() if sys.platform == "linux" else None
    if libc is not None:
        libc.fflush(None)


@contextlib.contextmanager
def _quiet_c_stdout() -> Iterator[None]:
    """Silence writes of C libraries to file descriptor 1 (not Python's own output)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # captured stdout (pytest): nothing to do
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
