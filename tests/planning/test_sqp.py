"""The SQP solver plans the tiny CI scenario in both formulations, checked against IPOPT."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from gpmform import examples, ocp, plan
from gpmform.options import stage_options

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture
def ipopt_plan(tiny_plan):
    """The independent reference: the tiny plan by IPOPT (tests/conftest.py)."""
    return tiny_plan


def _same_optimum(sqp, ipopt) -> None:
    s = sqp.summary
    assert s["solver"] == "sqp"
    assert s["status"] == "verified", [c.as_dict() for c in sqp.checks if not c.passed]
    assert s["solver_status"] == "Solve_Succeeded"  # sqpmethod's own tolerances, met
    # independent reference: IPOPT (an interior-point method) on the same NLP; both stop
    # at tolerance 1e-7 on a scaled objective, so their J agree to about 1e-6
    assert s["objective"] == pytest.approx(ipopt.summary["objective"], rel=1e-5)


def test_sqp_plans_the_transformed_problem(ipopt_plan):
    sqp = plan(TINY, solver="sqp")
    _same_optimum(sqp, ipopt_plan)
    assert sqp.summary["nodes"] == ipopt_plan.summary["nodes"]


@pytest.mark.slow
def test_sqp_plans_the_joint_problem(ipopt_plan):
    sqp = plan(TINY, solver="sqp", formulation="joint")
    # the joint relaxes the rigid formation to +-0.1 m: at most 1 % better (issue 4)
    gap = (ipopt_plan.summary["objective"] - sqp.summary["objective"]) / sqp.summary["objective"]
    assert 0.0 <= gap <= 0.01
    assert sqp.summary["status"] == "verified"
    assert sqp.summary["max_formation_error_m"] <= sqp.scenario.formation.tolerance_m


def test_a_users_sqp_options_merge_into_the_planners():
    """Nested QP options merge key by key; a user's own QP solver gets the engine's SQP."""
    first = stage_options("first", "sqp")
    assert first["engine"] == "gpmform" and first["exact_pr"] == math.inf  # the exact Hessian
    mine = stage_options("first", "sqp", {"qpsol_options": {"error_on_fail": True}})
    assert mine["qpsol_options"]["nlpsol_options"]["ipopt.tol"] == 1e-8  # merged, not replaced
    assert mine["qpsol_options"]["error_on_fail"] is True
    # the engine puts them over its defaults of IPOPT as the QP solver
    runs = ocp.REGISTRY["sqp"].plugin_options(mine)["qpsol_options"]
    assert runs["nlpsol"] == "ipopt" and runs["error_on_fail"] is True
    assert runs["nlpsol_options"]["ipopt.tol"] == 1e-8
    assert runs["nlpsol_options"]["ipopt.hessian_constant"] == "yes"  # the engine's default
    own = stage_options("first", "sqp", {"qpsol": "piqp"})
    # gpmform's SQP with its defaults for that QP solver: the IPOPT-QP settings left out,
    # the planner's tolerances kept
    assert own == {
        "engine": "gpmform",
        "qpsol": "piqp",
        "tol_pr": 1e-7,
        "tol_du": 1e-7,
        "max_wall_time_s": 600.0,
    }
    tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "sqp", own)
    assert tr.solve().success
    # CasADi's sqpmethod by name: its own first options, accepted by CasADi (the planner's
    # gpmform-SQP options left out)
    casadi = stage_options("first", "sqp", {"engine": "sqpmethod", "qpsol": "piqp"})
    assert casadi == {"engine": "sqpmethod", "qpsol": "piqp", "max_wall_time_s": 600.0}
    tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "sqp", casadi)
    assert tr.solve().success


def test_gpmforms_sqp_damps_the_weakly_determined_formation():
    """gpmform's own SQP (exact Hessian throughout) on the tiny formation's NLP, 3
    segments of order 4: near the solution its QPs propose long steps along the
    attitude's weakly determined directions, and undamped it ran out of 80 iterations at
    alpha = 1/64 per step. Damped (``damping_first``), it converges; the reference is
    IPOPT on the same NLP (both at tolerance 1e-7 on a flat objective: 1e-6 relative)."""
    from dataclasses import replace

    from gpmform.formation import build_model
    from gpmform.planning import first_problem
    from gpmform.scenario import load_scenario

    scn = load_scenario(TINY)
    model = build_model(replace(scn, solver=replace(scn.solver, segments=3, order=4)))
    ref = ocp.solve(first_problem(model), "ipopt", {})
    sol = ocp.solve(
        first_problem(model), "sqp", {"exact_pr": 1e30, "exact_du": 1e30, "max_iter": 60}
    )
    assert ref.success and sol.success, sol.status
    assert sol.stats["damping_max"] >= 1e-4  # the damping acted
    assert sol.objective == pytest.approx(ref.objective, rel=1e-6)


def test_the_planners_sqp_engine_follows_the_users_choice():
    """The planner's SQP is gpmform's in every stage (the joint one damped from its first
    QP); ``engine = "sqpmethod"`` replaces the presets by sqpmethod's own options."""
    joint = stage_options("joint", "sqp")
    assert joint["engine"] == "gpmform" and joint["damping_start"] > 0.0
    assert joint["start_multipliers"] == "least-squares"
    casadi = stage_options("joint", "sqp", {"engine": "sqpmethod"})
    assert casadi["convexify_strategy"] == "eigen-clip" and "damping_start" not in casadi
    first = stage_options("first", "sqp", {"engine": "sqpmethod"})
    assert first["convexify_strategy"] is None and "warm_qp_pr" not in first
    first = stage_options("first", "sqp", {"tol_pr": 1e-8})
    assert first["tol_pr"] == 1e-8 and first["engine"] == "gpmform"
    tr = ocp.Transcription(examples.bryson_denham(nodes=5, segments=3), "sqp", first)
    sol = tr.solve()
    assert sol.success and sol.stats["qp_solves"] > 0  # gpmform's SQP ran


def test_the_sqp_reports_each_iteration_on_its_logger(caplog):
    """gpmform's SQP says one line per iteration on ``gpmform.ocp.sqp`` (INFO): the
    iteration, the NLP objective, the violation, the dual residual, the step and the
    time, so that a long solve shows progress (``gpmform plan -v``); tiny on 3 segments of
    order 4, the planner's first-solve options."""
    import logging
    import re
    from dataclasses import replace

    from gpmform.formation import build_model
    from gpmform.planning import first_problem
    from gpmform.scenario import load_scenario

    scn = load_scenario(TINY)
    model = build_model(replace(scn, solver=replace(scn.solver, segments=3, order=4)))
    with caplog.at_level(logging.INFO, logger="gpmform.ocp.sqp"):
        sol = ocp.solve(first_problem(model), "sqp", stage_options("first", "sqp"))
    assert sol.success and sol.stats["iterations"] > 3
    lines = [r.getMessage() for r in caplog.records if r.name == "gpmform.ocp.sqp"]
    line = re.compile(
        r"sqp (\d+): NLP objective (\S+), violation (\S+), dual (\S+), step (-|\S+), ([0-9.]+) s"
    )
    found = [line.fullmatch(ln) for ln in lines]
    assert all(found), lines
    assert [int(m.group(1)) for m in found] == list(range(sol.stats["iterations"] + 1))
    times = [float(m.group(6)) for m in found]
    assert times == sorted(times) and found[0].group(5) == "-"
    assert float(found[-1].group(3)) <= stage_options("first", "sqp")["tol_pr"]  # converged
