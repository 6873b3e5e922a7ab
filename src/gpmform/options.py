"""The planner's solver options: one named preset per stage, and one rule for the user's.

Every solve the planner and the re-planner run takes its options from
:func:`stage_options`: the stage's preset, then the scenario's ``solver.options`` over it
(:func:`gpmform.ocp.merge`: nested tables such as ``qpsol_options`` merged key by key), and
the engine puts both over the solver's defaults. That is the only rule: the user's options
win, in every stage, including warm re-solves.

The presets are attached to the solvers of the engine's registry
(:data:`gpmform.ocp.REGISTRY`, ``SolverSpec.presets``); a new solver gets its presets here,
one per stage it treats differently (the others take its ``first``).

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
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from gpmform.ocp import REGISTRY, SolverSpec, merge
from gpmform.ocp.solvers import SolverError

__all__ = [
    "PLANNERS",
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

_IPOPT, _SQP, _SQPMETHOD_SPEC = REGISTRY["ipopt"], REGISTRY["sqp"], REGISTRY["sqpmethod"]


@dataclass(frozen=True)
class Preset:
    """Solver options of one stage, with the reason for them.

    ``options`` is what the stage runs with (over the solver's defaults); it is ``own``,
    the options this preset states, over ``below``: its base preset's options and the
    engine's option sets it stacks (``SolverSpec.restart``, ``.warm``). ``engine`` is
    what the engine gives where the preset says nothing (the solver's defaults < those
    sets); ``overrides`` names the keys of ``engine`` that ``own`` changes on purpose.
    ``note``: one line the planner shows when the stage runs.
    """

    solver: str
    stage: str
    options: Mapping[str, Any]
    why: str
    own: Mapping[str, Any] = field(default_factory=dict)
    below: Mapping[str, Any] = field(default_factory=dict)
    engine: Mapping[str, Any] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    note: str = ""


def _p(
    spec: SolverSpec,
    stage: str,
    why: str,
    *,
    base: Preset | None = None,
    stacks: tuple[Mapping[str, Any], ...] = (),
    overrides: tuple[str, ...] = (),
    note: str = "",
    **own: Any,
) -> Preset:
    """A preset of ``spec``: ``own`` over ``base``'s options and the engine's ``stacks``."""
    below = merge(base.options if base else {}, *stacks)
    engine = merge(spec.plugin_options({}), base.engine if base else {}, *stacks)
    return Preset(
        spec.name,
        stage,
        MappingProxyType(merge(below, own)),
        why,
        MappingProxyType(own),
        MappingProxyType(below),
        MappingProxyType(engine),
        overrides,
        note,
    )


def _some(options: Mapping[str, Any], *keys: str) -> dict[str, Any]:
    return {k: options[k] for k in keys}


# ---------------------------------------------------------------------- IPOPT
_IPOPT_FIRST = _p(
    _IPOPT,
    "first",
    "monotone barrier from mu 3e-6 with bound multipliers on its path (mu-based), MUMPS "
    "with AMD and no MC64 scaling, IPOPT's curvature test, three barrier stages: the "
    "fewest iterations over the eight seed variants (benchmarks/seed_family.py); MUMPS "
    "pivot tolerance 1e-4: at 1e-6 the heading frame's iterative refinement failed at "
    "every iteration once mu reached 1e-8 and IPOPT raised it to 0.1, refactorising "
    "(benchmarks/formation_frame.py)",
    overrides=("tol", "mu_strategy"),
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
_FROM_SOLUTION = MappingProxyType({"bound_mult_init_method": "constant"})

_IPOPT_FREE_TIME = _p(
    _IPOPT,
    "free-time",
    "a free final time moves the optimum far from the guess (tiny: 60 s to 33.5 s), where "
    "the first solve's mu-based bound multipliers crawled in tiny steps (599 iterations on "
    "tiny); the constant start with variables pushed little off their bounds (the engine's "
    "restart pushes) took 20 (benchmarks/free_time.py)",
    base=_IPOPT_FIRST,
    stacks=(_FROM_SOLUTION, _some(_IPOPT.restart or {}, "bound_push", "bound_frac")),
)

_IPOPT_REFINED = _p(
    _IPOPT,
    "refined",
    "near the end of the barrier path, variables pushed little off their bounds (the "
    "engine's restart options), constant bound multipliers (benchmarks/seed_repeat.py "
    "--from-optimum)",
    base=_IPOPT_FIRST,
    stacks=(_FROM_SOLUTION, _IPOPT.restart or {}),
)

_IPOPT_JOINT = _p(
    _IPOPT,
    "joint",
    "the transformed optimum is feasible and near the joint optimum: start at the end of "
    "the barrier path (mu 1e-8) and let Newton polish it (benchmarks/seed_scenario.py "
    "--formulations joint)",
    base=_IPOPT_REFINED,
    overrides=("mu_init",),
    mu_init=1e-8,
)

_IPOPT_REPLAN_POLISH = _p(
    _IPOPT,
    "replan-polish",
    "the planner's tolerance from a warm trajectory: mu 1e-4, constant bound multipliers, "
    "no curvature test (it took 8-24 iterations per warm re-plan against 4-7; "
    "benchmarks/replan.py)",
    base=_IPOPT_FIRST,
    stacks=(_FROM_SOLUTION,),
    mu_init=1e-4,
    neg_curv_test_tol=0.0,
)

_IPOPT_REPLAN_FAST = _p(
    _IPOPT,
    "replan-fast",
    "optimality to 1e-5 and feasibility to 1e-8: 4-7 iterations per warm re-plan against "
    "about 20 (benchmarks/replan.py)",
    base=_IPOPT_REPLAN_POLISH,
    overrides=("tol",),
    tol=1e-5,
    constr_viol_tol=1e-8,
)

_IPOPT_WARM = _p(
    _IPOPT,
    "warm",
    "IPOPT's warm start from the previous primal-dual solution (benchmarks/replan.py)",
    base=_IPOPT_REPLAN_FAST,
    stacks=(_IPOPT.warm or {},),
)

# ---------------------------------------------------------------------- SQP
_SQP_FIRST = _p(
    _SQP,
    "first",
    "gpmform's SQP with the exact Hessian throughout, IPOPT per QP (at tolerance 1e-8, an "
    "order below the SQP's: the QP's dual accuracy bounds the NLP's; from the first IPOPT "
    "preset's barrier start), warm QPs below a violation of 0.1 and IPOPT's tolerance "
    "(1e-7): the heading seed in 5 SQP iterations, x3.4 IPOPT, where CasADi's sqpmethod "
    "took x19 (benchmarks/sqp_seed.py); at tolerances 1e-9/1e-8 the world-frame seed and "
    "tiny cycled along their flat attitude directions with J settled to 1e-8",
    overrides=("qpsol_options", "exact_pr", "exact_du", "warm_qp_pr", "tol_pr", "tol_du")
    + ("max_wall_time_s",),
    engine="gpmform",
    qpsol_options={
        "nlpsol_options": {
            "ipopt.tol": 1e-8,
            "ipopt.mu_init": _IPOPT_FIRST.own["mu_init"],
            "ipopt.bound_mult_init_method": _IPOPT_FIRST.own["bound_mult_init_method"],
        }
    },
    exact_pr=math.inf,
    exact_du=math.inf,
    warm_qp_pr=0.1,
    tol_pr=1e-7,
    tol_du=1e-7,
    max_wall_time_s=SQP_WALL_TIME_S,
)

_SQP_JOINT = _p(
    _SQP,
    "joint",
    "gpmform's SQP from the transformed optimum with least-squares multipliers and its "
    "Hessian damped by 1e-2 from the first QP: undamped, the first step moved the "
    "followers' nearly free yaws and the violation rose from 8.7e-3 to 0.48 (15 SQP "
    "iterations), damped it stays below 1e-3 (8); CasADi's sqpmethod aborted on the "
    "heading seed (benchmarks/sqp_seed.py --scenario seed)",
    base=_SQP_FIRST,
    overrides=("start_multipliers", "damping_start"),
    note="the joint stage with SQP is slow (the seed: about 7 min, against 30 s with IPOPT; "
    "README 'Known limits')",
    start_multipliers="least-squares",
    damping_start=1e-2,
)

#: CasADi's sqpmethod (``engine = "sqpmethod"``): the exact, unconvexified Hessian and
#: IPOPT solving each (nonconvex) QP
_SQPMETHOD_FIRST = _p(
    _SQPMETHOD_SPEC,
    "first",
    "the exact, unconvexified Hessian and IPOPT solving each (nonconvex) QP: qpOASES and "
    "PIQP did not solve a formation in time, clipping converged linearly "
    "(benchmarks/sqp_qpsolvers.py)",
    overrides=("qpsol", "convexify_strategy", "convexify_margin", "max_iter_eig")
    + ("max_wall_time_s",),
    engine="sqpmethod",
    qpsol="nlpsol",
    qpsol_options={
        "nlpsol": "ipopt",
        "nlpsol_options": {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-7,
            "ipopt.mumps_pivot_order": 0,
            "print_time": False,
        },
        "error_on_fail": False,
    },
    convexify_strategy=None,
    convexify_margin=None,
    max_iter_eig=None,
    max_wall_time_s=SQP_WALL_TIME_S,
)

_SQPMETHOD_JOINT = _p(
    _SQPMETHOD_SPEC,
    "joint",
    "sqpmethod's joint stage: the Hessian clipped at 1e-3 (unclipped steps moved every yaw "
    "by up to 14 deg and the line search stalled), tol_pr 1e-8 "
    "(benchmarks/seed_scenario.py --solvers sqp --formulations joint)",
    base=_SQPMETHOD_FIRST,
    overrides=("start_multipliers", "convexify_margin", "tol_pr"),
    start_multipliers="least-squares",
    convexify_strategy="eigen-clip",
    convexify_margin=1e-3,
    max_iter_eig=_SQPMETHOD_SPEC.defaults["max_iter_eig"],
    tol_pr=1e-8,
)


def _every_stage(first: Preset, **own: Preset) -> dict[str, Preset]:
    """A solver's presets by stage: ``own`` where it has one, else the first solve's."""
    return {stage: own.get(stage.replace("-", "_"), first) for stage in STAGES}


REGISTRY.attach_presets(
    _IPOPT.name,
    _every_stage(
        _IPOPT_FIRST,
        free_time=_IPOPT_FREE_TIME,
        refined=_IPOPT_REFINED,
        joint=_IPOPT_JOINT,
        warm=_IPOPT_WARM,
        replan_fast=_IPOPT_REPLAN_FAST,
        replan_polish=_IPOPT_REPLAN_POLISH,
    ),
)
REGISTRY.attach_presets(_SQP.name, _every_stage(_SQP_FIRST, joint=_SQP_JOINT))
REGISTRY.attach_presets(
    _SQPMETHOD_SPEC.name, _every_stage(_SQPMETHOD_FIRST, joint=_SQPMETHOD_JOINT)
)

#: (solver, stage) -> preset: every stage of every solver a planner offers
PRESETS: Mapping[tuple[str, str], Preset] = MappingProxyType(
    {(name, stage): p for name, spec in REGISTRY.items() for stage, p in spec.presets.items()}
)


#: the solvers a plan names (``solver.name``): the registry's choices, all with presets
PLANNERS = REGISTRY.choices()


def preset(stage: str, solver: str = "ipopt") -> Preset:
    """The preset of ``stage`` for ``solver`` (a stage without one of its own takes the
    solver's first-solve options).

    Raises
    ------
    KeyError
        An unknown stage or solver.
    """
    if stage not in STAGES:
        raise KeyError(f"unknown stage {stage!r}; one of {', '.join(STAGES)}")
    spec = REGISTRY[solver]
    if stage not in spec.presets:
        raise KeyError(f"unknown solver {solver!r} for planning; one of {', '.join(PLANNERS)}")
    return spec.presets[stage]


def stage_options(
    stage: str, solver: str = "ipopt", user: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The options of one solve: the stage's preset, then ``user`` (the scenario's) over it.

    With SQP and ``engine = "sqpmethod"``, CasADi's sqpmethod runs with its own presets
    (the Hessian clipped in the joint stage); with a ``qpsol`` of the user's own, the
    settings that serve IPOPT as the QP solver (``SolverSpec.qp_bound``: the exact
    Hessian's policy, warm IPOPT QPs, IPOPT's options) are left out where the stage has
    not changed them and the engine's defaults for that QP solver apply, under the
    user's; the tolerances, multipliers and damping stay.

    Parameters
    ----------
    stage : str
        One of :data:`STAGES`.
    solver : str
        One of :data:`PLANNERS` (``"ipopt"``, ``"sqp"``).
    user : mapping, optional
        The scenario's ``solver.options``.
    """
    user = dict(user or {})
    named = preset(stage, solver)
    try:
        spec = REGISTRY.resolve(solver, {**named.options, **user})
    except SolverError:  # an unknown engine: the engine's own check names it
        return merge(user)
    base = dict(spec.presets[stage].options)
    if "qpsol" in user:  # the IPOPT-QP settings out, unless the stage changed them
        first = spec.presets["first"].options
        base = {k: v for k, v in base.items() if not (k in spec.qp_bound and first.get(k) == v)}
    return merge(base, user)


def warm_options(
    stage: str, user: Mapping[str, Any] | None = None, solver: str = "ipopt"
) -> dict[str, Any]:
    """The ``warm_options`` of an NLP built with ``stage``'s options: the engine's warm
    start (``SolverSpec.warm``) over the stage's preset, then the user's."""
    return merge(preset(stage, solver).options, REGISTRY[solver].warm, user)
