"""The planner's solver options: one named preset per stage, and one rule for the user's.

Every solve the planner and the re-planner run takes its options from
:func:`stage_options`: the stage's preset, then the scenario's ``solver.options`` over it
(nested tables such as ``qpsol_options`` merged one level down). That is the only rule:
the user's options win, in every stage, including warm re-solves.

==================  ===========================================================================
stage               when
==================  ===========================================================================
``first``           the transformed problem's first mesh, from the obstacle-aware guess
``free-time``       the same with a free final time (``mission.duration_s = {min, max}``)
``refined``         a refined mesh, started from the previous mesh's solution
``joint``           the joint problem (and its refined meshes), from the transformed optimum
``warm``            a primal-dual warm re-solve of an NLP already solved (the re-planner)
``replan-fast``     a re-plan's first pass, with a looser optimality tolerance
``replan-polish``   a re-plan's second pass, where the fast plan fails its verification
==================  ===========================================================================

Each preset carries one line of why and the benchmark that chose it; ``docs/architecture.md``
has the measured table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from gpmform.ocp.solvers import WARM_OPTIONS, merged_options
from gpmform.ocp.sqp import QPSOL_DEFAULTS

__all__ = [
    "PRESETS",
    "STAGES",
    "Preset",
    "SQP_WALL_TIME_S",
    "preset",
    "stage_options",
    "warm_options",
]

STAGES = ("first", "free-time", "refined", "joint", "warm", "replan-fast", "replan-polish")

#: Wall-clock budget of one SQP solve in the planner [s] (the heading seed's joint stage
#: with SQP: 8 iterations per mesh, 100-190 s each; benchmarks/sqp_seed.py)
SQP_WALL_TIME_S = 600.0


@dataclass(frozen=True)
class Preset:
    """Solver options of one stage, with the reason for them."""

    solver: str
    stage: str
    options: Mapping[str, Any]
    why: str


def _p(solver: str, stage: str, why: str, *bases: Mapping[str, Any], **options: Any) -> Preset:
    merged: dict[str, Any] = {}
    for b in bases:
        merged.update(b)
    merged.update(options)
    return Preset(solver, stage, MappingProxyType(merged), why)


# ---------------------------------------------------------------------- IPOPT
_IPOPT_FIRST = _p(
    "ipopt",
    "first",
    "monotone barrier from mu 3e-6 with bound multipliers on its path (mu-based), MUMPS "
    "with AMD and no MC64 scaling, IPOPT's curvature test, three barrier stages: the "
    "fewest iterations over the eight seed variants (benchmarks/seed_family.py); MUMPS "
    "pivot tolerance 1e-4: at 1e-6 the heading frame's iterative refinement failed at "
    "every iteration once mu reached 1e-8 and IPOPT raised it to 0.1, refactorising "
    "(benchmarks/formation_frame.py)",
    {},
    tol=1e-7,
    acceptable_tol=1e-5,
    acceptable_iter=5,
    mu_strategy="monotone",
    mu_init=3e-6,
    bound_mult_init_method="mu-based",
    mumps_pivot_order=0,
    mumps_permuting_scaling=0,
    mumps_pivtol=1e-4,
    neg_curv_test_tol=1e-12,
    mu_superlinear_decrease_power=1.8,
)

#: a start from a solution: IPOPT's constant bound-multiplier start (the first solve's
#: mu-based one made these crawl; benchmarks/seed_repeat.py --from-optimum)
_FROM_SOLUTION = {"bound_mult_init_method": "constant"}

_IPOPT_FREE_TIME = _p(
    "ipopt",
    "free-time",
    "a free final time moves the optimum far from the guess (tiny: 60 s to 33.5 s), where "
    "the first solve's mu-based bound multipliers crawled in tiny steps (599 iterations on "
    "tiny); the constant start with variables pushed little off their bounds took 20 "
    "(benchmarks/free_time.py)",
    _IPOPT_FIRST.options,
    _FROM_SOLUTION,
    bound_push=1e-6,
    bound_frac=1e-6,
)

_IPOPT_REFINED = _p(
    "ipopt",
    "refined",
    "near the end of the barrier path, variables pushed little off their bounds, constant "
    "bound multipliers (benchmarks/seed_repeat.py --from-optimum)",
    _IPOPT_FIRST.options,
    _FROM_SOLUTION,
    mu_init=1e-5,
    bound_push=1e-6,
    bound_frac=1e-6,
)

_IPOPT_JOINT = _p(
    "ipopt",
    "joint",
    "the transformed optimum is feasible and near the joint optimum: start at the end of "
    "the barrier path (mu 1e-8) and let Newton polish it (benchmarks/seed_scenario.py "
    "--formulations joint)",
    _IPOPT_REFINED.options,
    mu_init=1e-8,
)

_IPOPT_REPLAN_POLISH = _p(
    "ipopt",
    "replan-polish",
    "the planner's tolerance from a warm trajectory: mu 1e-4, constant bound multipliers, "
    "no curvature test (it took 8-24 iterations per warm re-plan against 4-7; "
    "benchmarks/replan.py)",
    _IPOPT_FIRST.options,
    _FROM_SOLUTION,
    mu_init=1e-4,
    neg_curv_test_tol=0.0,
)

_IPOPT_REPLAN_FAST = _p(
    "ipopt",
    "replan-fast",
    "optimality to 1e-5 and feasibility to 1e-8: 4-7 iterations per warm re-plan against "
    "about 20 (benchmarks/replan.py)",
    _IPOPT_REPLAN_POLISH.options,
    tol=1e-5,
    constr_viol_tol=1e-8,
)

_IPOPT_WARM = _p(
    "ipopt",
    "warm",
    "IPOPT's warm start from the previous primal-dual solution (benchmarks/replan.py)",
    _IPOPT_REPLAN_FAST.options,
    WARM_OPTIONS,
)

# ---------------------------------------------------------------------- SQP
#: IPOPT per QP in gpmform's SQP: gpmform's QP defaults, the first preset's barrier start,
#: tolerance 1e-8 (an order below the SQP's: the QP's dual accuracy bounds the NLP's)
_SQP_OWN_QP = {
    **QPSOL_DEFAULTS["nlpsol"],
    "nlpsol_options": {
        **QPSOL_DEFAULTS["nlpsol"]["nlpsol_options"],
        "ipopt.tol": 1e-8,
        "ipopt.mu_init": 3e-6,
        "ipopt.bound_mult_init_method": "mu-based",
    },
}

_SQP_FIRST = _p(
    "sqp",
    "first",
    "gpmform's SQP with the exact Hessian throughout, IPOPT per QP, warm QPs below a "
    "violation of 0.1 and IPOPT's tolerance (1e-7): the heading seed in 5 SQP iterations, "
    "x3.4 IPOPT, where CasADi's sqpmethod took x19 (benchmarks/sqp_seed.py); at tolerances "
    "1e-9/1e-8 the world-frame seed and tiny cycled along their flat attitude directions "
    "with J settled to 1e-8",
    {},
    engine="gpmform",
    qpsol="nlpsol",
    qpsol_options=_SQP_OWN_QP,
    exact_pr=math.inf,
    exact_du=math.inf,
    warm_qp_pr=0.1,
    tol_pr=1e-7,
    tol_du=1e-7,
    max_wall_time_s=SQP_WALL_TIME_S,
)

_SQP_QP_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-7,
    "ipopt.mumps_pivot_order": 0,
    "print_time": False,
}

#: CasADi's sqpmethod: the exact, unconvexified Hessian and IPOPT solving each (nonconvex)
#: QP (qpOASES and PIQP did not solve a formation in time, clipping converged linearly;
#: benchmarks/sqp_qpsolvers.py)
_SQPMETHOD = MappingProxyType(
    {
        "engine": "sqpmethod",
        "qpsol": "nlpsol",
        "qpsol_options": {
            "nlpsol": "ipopt",
            "nlpsol_options": _SQP_QP_IPOPT,
            "error_on_fail": False,
        },
        "convexify_strategy": None,
        "convexify_margin": None,
        "max_iter_eig": None,
        "max_wall_time_s": SQP_WALL_TIME_S,
    }
)

_SQP_JOINT = _p(
    "sqp",
    "joint",
    "gpmform's SQP from the transformed optimum with least-squares multipliers and its "
    "Hessian damped by 1e-2 from the first QP: undamped, the first step moved the "
    "followers' nearly free yaws and the violation rose from 8.7e-3 to 0.48 (15 SQP "
    "iterations), damped it stays below 1e-3 (8); CasADi's sqpmethod aborted on the "
    "heading seed (benchmarks/sqp_seed.py --scenario seed)",
    _SQP_FIRST.options,
    start_multipliers="least-squares",
    damping_start=1e-2,
)

#: sqpmethod's joint stage (a user's ``engine = "sqpmethod"``): the Hessian clipped at
#: 1e-3 (unclipped steps moved every yaw by up to 14 deg and the line search stalled),
#: tol_pr 1e-8 (benchmarks/seed_scenario.py --solvers sqp --formulations joint)
_SQPMETHOD_JOINT = MappingProxyType(
    {
        **_SQPMETHOD,
        "start_multipliers": "least-squares",
        "convexify_strategy": "eigen-clip",
        "convexify_margin": 1e-3,
        "max_iter_eig": 5000,
        "tol_pr": 1e-8,
    }
)

#: the options of each SQP engine that serve IPOPT as its QP solver (an exact, possibly
#: indefinite Hessian; warm IPOPT starts): a user's own ``qpsol`` goes without them
_IPOPT_QP_KEYS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "gpmform": ("qpsol", "qpsol_options", "exact_pr", "exact_du", "warm_qp_pr"),
        "sqpmethod": (
            "qpsol",
            "qpsol_options",
            "convexify_strategy",
            "convexify_margin",
            "max_iter_eig",
        ),
    }
)

#: each SQP engine's options outside its own stages: a user's ``engine`` takes these
_ENGINE_FIRST: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {"gpmform": _SQP_FIRST.options, "sqpmethod": _SQPMETHOD}
)

#: (solver, stage) -> preset
PRESETS: Mapping[tuple[str, str], Preset] = MappingProxyType(
    {
        (p.solver, p.stage): p
        for p in (
            _IPOPT_FIRST,
            _IPOPT_FREE_TIME,
            _IPOPT_REFINED,
            _IPOPT_JOINT,
            _IPOPT_WARM,
            _IPOPT_REPLAN_FAST,
            _IPOPT_REPLAN_POLISH,
            _SQP_FIRST,
            _SQP_JOINT,
        )
    }
)


def preset(stage: str, solver: str = "ipopt") -> Preset:
    """The preset of ``stage`` for ``solver``; a stage SQP has no preset of its own for
    takes SQP's first-solve options.

    Raises
    ------
    KeyError
        An unknown stage or solver.
    """
    if stage not in STAGES:
        raise KeyError(f"unknown stage {stage!r}; one of {', '.join(STAGES)}")
    if solver == "sqp":
        return PRESETS.get(("sqp", stage), _SQP_FIRST)
    if solver != "ipopt":
        raise KeyError(f"unknown solver {solver!r}; 'ipopt' or 'sqp'")
    return PRESETS[("ipopt", stage)]


def stage_options(
    stage: str, solver: str = "ipopt", user: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The options of one solve: the stage's preset, then ``user`` (the scenario's) over it.

    With SQP and ``engine = "sqpmethod"``, CasADi's sqpmethod runs with its own options
    (the Hessian clipped in the joint stage); with a ``qpsol`` of the user's own, the
    settings that serve IPOPT as the QP solver (the exact Hessian's policy, warm IPOPT
    QPs, IPOPT's options) are left out and the engine's defaults for that QP solver apply,
    under the user's; the tolerances, multipliers and damping stay.

    Parameters
    ----------
    stage : str
        One of :data:`STAGES`.
    solver : {"ipopt", "sqp"}
    user : mapping, optional
        The scenario's ``solver.options``.
    """
    user = dict(user or {})
    base = dict(preset(stage, solver).options)
    if solver == "sqp":
        engine = user.get("engine", base["engine"])
        first = _ENGINE_FIRST.get(engine, {})  # an unknown engine: the engine refuses it
        if engine != base["engine"]:
            base = dict(_SQPMETHOD_JOINT if stage == "joint" else first)
        if "qpsol" in user:  # the IPOPT-QP settings out, unless the stage changed them
            qp_keys = _IPOPT_QP_KEYS.get(engine, ())
            base = {k: v for k, v in base.items() if not (k in qp_keys and first.get(k) == v)}
    return merged_options(base, user)


def warm_options(stage: str, user: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``warm_options`` of an NLP built with ``stage``'s options (IPOPT): the engine's
    warm start over the stage's preset, then the user's."""
    base = {**preset(stage).options, **WARM_OPTIONS}
    return merged_options(base, dict(user or {}))
