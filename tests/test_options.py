"""The planner's solver options: one preset per stage, and the user's options win in each."""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import pytest

from gpmform.ocp.solvers import WARM_OPTIONS, make_solver
from gpmform.options import PRESETS, STAGES, preset, stage_options, warm_options

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
@pytest.mark.parametrize("stage", STAGES)
def test_the_users_options_win_in_every_stage(stage, solver):
    user = {"tol_pr": 0.25} if solver == "sqp" else {"tol": 0.25, "mu_init": 0.5}
    opts = stage_options(stage, solver, user)
    for k, v in user.items():
        assert opts[k] == v
    # and nothing else of the preset is lost
    for k, v in preset(stage, solver).options.items():
        if k not in user:
            assert opts[k] == v


def test_warm_re_solves_take_the_warm_start_and_then_the_user():
    w = warm_options("replan-fast")
    assert w["warm_start_init_point"] == "yes" and w["mu_init"] == WARM_OPTIONS["mu_init"]
    assert w["tol"] == stage_options("replan-fast")["tol"]
    assert warm_options("replan-fast", {"mu_init": 1e-3})["mu_init"] == 1e-3


def test_the_engine_builds_its_warm_solver_from_warm_options():
    x = ca.MX.sym("x")
    nlp = {"x": x, "f": (x - 1) ** 2}
    default = make_solver("ipopt", nlp, {"print_level": 0, "mu_init": 0.1}, expand=True)
    # without warm_options: the engine's warm start over the cold options
    assert default._warm_plugin["mu_init"] == WARM_OPTIONS["mu_init"]
    assert default._warm_plugin["print_level"] == 0
    given = make_solver(
        "ipopt", nlp, {"print_level": 0, "warm_options": {"mu_init": 1e-3}}, expand=True
    )
    assert given._warm_plugin["mu_init"] == 1e-3
    assert "warm_start_init_point" not in given._warm_plugin  # exactly what was given


def test_the_stages_differ_where_they_should():
    first, refined, joint = (stage_options(s) for s in ("first", "refined", "joint"))
    assert first["bound_mult_init_method"] == "mu-based"
    # every start from a solution takes IPOPT's constant bound-multiplier start
    for s in ("refined", "joint", "replan-fast", "replan-polish"):
        assert stage_options(s)["bound_mult_init_method"] == "constant", s
    assert first["mu_init"] > joint["mu_init"] and refined["mu_init"] > joint["mu_init"]
    assert stage_options("replan-fast")["tol"] > first["tol"]
    assert stage_options("replan-polish")["neg_curv_test_tol"] == 0.0
    assert first["neg_curv_test_tol"] == 1e-12


def test_a_users_qp_solver_keeps_only_what_the_joint_stage_adds():
    own = stage_options("joint", "sqp", {"qpsol": "piqp"})
    assert "qpsol_options" not in own and own["qpsol"] == "piqp"
    assert "exact_pr" not in own and "warm_qp_pr" not in own  # the IPOPT-QP settings
    assert own["damping_start"] > 0.0 and own["start_multipliers"] == "least-squares"
    casadi = stage_options("joint", "sqp", {"qpsol": "piqp", "engine": "sqpmethod"})
    assert "qpsol_options" not in casadi
    assert casadi["convexify_strategy"] == "eigen-clip" and casadi["tol_pr"] == 1e-8


def test_every_preset_says_why_and_names_an_existing_benchmark():
    for (solver, stage), p in PRESETS.items():
        assert p.why, (solver, stage)
        names = re.findall(r"benchmarks/(\w+\.py)", p.why)
        assert names, f"{solver}/{stage}: no benchmark named"
        for n in names:
            assert (ROOT / "benchmarks" / n).is_file(), f"{solver}/{stage}: {n} missing"


def test_unknown_stage_or_solver_is_refused():
    with pytest.raises(KeyError, match="unknown stage"):
        stage_options("second")
    with pytest.raises(KeyError, match="unknown solver"):
        stage_options("first", "snopt")
