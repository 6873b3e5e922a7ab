"""Every stop names its cause in the user's terms: a failed stage starts nothing after it,
the wall-clock budget ``solver.max_wall_s`` ends the plan with a clear status, and the
notes name scenario keys, never the engine's Python names (issue 27)."""

from __future__ import annotations

import time
import tomllib
import warnings
from pathlib import Path

import pytest

from gpmform import PlanningError, ocp, plan
from gpmform.formation import build_model
from gpmform.ocp import refine as refine_module
from gpmform.planning import precheck
from gpmform.scenario import scenario_from_dict

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny(**solver) -> dict:
    d = tomllib.loads(TINY.read_text(encoding="utf-8"))
    d["solver"].update(solver)
    return d


def _plan(d: dict):
    """The plan of ``d``, its progress lines, and the engine's MeshToleranceWarnings that
    reached the caller (the planner words them itself)."""
    lines: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = plan(scenario_from_dict(d), progress=lines.append)
    engine = [w for w in caught if issubclass(w.category, ocp.MeshToleranceWarning)]
    return p, lines, engine


def test_a_failed_transformed_stage_does_not_start_the_joint_one():
    """Three IPOPT iterations cannot solve the transformed problem: its last iterate is no
    start for the joint stage, which does not run; the plan is the failed transformed
    stage's, saying so, and the note names the limit's scenario key."""
    p, lines, _ = _plan(_tiny(formulation="joint", options={"max_iter": 3}))
    s = p.summary
    assert not any(ln.startswith("solving joint") for ln in lines), lines
    assert s["status"] == "failed" and s["solver_status"] == "Maximum_Iterations_Exceeded"
    assert s["incomplete_stages"] == ["joint"] and s["formulation"] == "transformed"
    assert s["failure"].startswith(
        "the transformed stage failed (Maximum_Iterations_Exceeded), so the joint stage did "
        "not start; most violated at the last iterate: "
    )
    assert s["stop_note"] == (
        "the solver stopped at its limit solver.options.max_iter = 3; raise it"
    )


def test_a_mesh_limit_is_named_by_its_scenario_key():
    """An order-3 tiny plan needs a refined mesh to verify (tests/planning/
    test_planning_verify.py); without refinement it stops unverified, and the note names
    solver.max_mesh_iterations, not the engine's RefineOptions (whose warning stays
    inside the planner)."""
    p, _, engine = _plan(_tiny(order=3, segments=16, max_mesh_iterations=0))
    s = p.summary
    assert s["status"] == "unverified" and s["refinement_stopped_by"] == "mesh iterations"
    assert s["stop_note"].startswith("refinement stopped at solver.max_mesh_iterations = 0 with ")
    fix = " or solver.refine_tol" if s["mesh_error_estimate"] > 1e-3 else ""
    assert s["stop_note"].endswith("; raise solver.max_mesh_iterations" + fix)
    assert not engine, [str(w.message) for w in engine]
    assert "RefineOptions" not in repr(s)


def test_the_budget_ends_the_first_solve_as_a_failure():
    """A budget far below what the first mesh needs (390 nodes): the solve is cut, there
    is no solved mesh, and the plan fails, saying the budget and its value."""
    p, _, _ = _plan(_tiny(segments=60, max_wall_s=0.01))
    s = p.summary
    assert s["status"] == "failed" and s["solver_status"] == "Maximum_WallTime_Exceeded"
    assert s["refinement_stopped_by"] == "wall-clock budget"
    assert s["stop_note"] == (
        "the plan's wall-clock budget solver.max_wall_s = 0.01 s ran out; raise "
        "solver.max_wall_s or leave it out"
    )


class _StillClock:
    """``time`` whose ``perf_counter`` jumps far ahead once the first mesh is solved (the
    engine estimates its error): the budget runs out then, whatever the machine's speed."""

    def __init__(self, monkeypatch, *modules):
        self._real = time.perf_counter
        self.now: float | None = None
        for m in modules:
            monkeypatch.setattr(m, "time", self)
        parts = refine_module._error_parts

        def after_a_solve(sol):
            self.now = self._real() + 1e6
            return parts(sol)

        monkeypatch.setattr(refine_module, "_error_parts", after_a_solve)

    def perf_counter(self) -> float:
        return self._real() if self.now is None else self.now


def test_the_budget_keeps_a_solved_mesh_that_fails_verification(monkeypatch):
    """The budget runs out after the first mesh, which solves but fails the checks (order
    3): no refined mesh starts, and the plan is that mesh, unverified, saying why."""
    _StillClock(monkeypatch, refine_module)
    p, lines, engine = _plan(_tiny(order=3, segments=16, max_wall_s=1000))
    s = p.summary
    assert s["status"] == "unverified" and s["mesh_iterations"] == 1
    assert s["solver_status"] == "Solve_Succeeded/Mesh_Tolerance_Not_Met"
    assert s["refinement_stopped_by"] == "wall-clock budget"
    assert "solver.max_wall_s = 1000 s ran out" in s["stop_note"]
    assert not engine


def test_the_budget_spent_before_the_joint_stage_leaves_the_transformed_plan(monkeypatch):
    """The transformed stage verifies on its first mesh, then no time is left: the joint
    stage does not start, and the plan is the transformed one, unverified (it is not the
    plan asked for), naming the budget."""
    import gpmform.planning as planning

    _StillClock(monkeypatch, refine_module, planning)
    p, lines, _ = _plan(_tiny(formulation="joint", max_wall_s=1000))
    s = p.summary
    assert not any(ln.startswith("solving joint") for ln in lines), lines
    assert all(c.passed for c in p.checks) and s["solver_status"] == "Solve_Succeeded"
    assert s["status"] == "unverified" and s["incomplete_stages"] == ["joint"]
    assert s["formulation"] == "transformed" and s["refinement_stopped_by"] == "wall-clock budget"
    assert s["stop_note"] == (
        "the plan's wall-clock budget solver.max_wall_s = 1000 s ran out before the joint "
        "stage finished; raise solver.max_wall_s or leave it out"
    )


def test_a_failed_free_time_start_ends_the_plan():
    """The free final time's start fails (three iterations): the same solve from the guess
    would fail the same way, so no mesh is solved after it."""
    d = _tiny(options={"max_iter": 3})
    d["mission"]["duration_s"] = {"min": 40.0, "max": 80.0}
    p, lines, _ = _plan(d)
    assert not any(ln.startswith("mesh ") for ln in lines), lines
    assert p.summary["status"] == "failed"
    assert p.summary["solver_status"] == "Maximum_Iterations_Exceeded"
    assert p.summary["iterations"] == 3


def test_an_infeasible_first_mesh_stops_every_later_mesh_and_stage():
    """Infeasible by construction where the checks before solving cannot see it: tilted
    at most 1 deg, a vehicle accelerates at g tan(1 deg) = 0.17 m/s^2, and covers at most
    a T^2 / 4 = 68 m of the 160 m in 40 s (from rest to rest). IPOPT reports the
    infeasibility on the first mesh; nothing is refined and the joint stage does not
    start, and the failure names the dynamics and their scenario keys."""
    d = _tiny(formulation="joint", segments=2, order=3)
    d["mission"]["duration_s"] = 40.0
    d["limits"].update(roll_deg=1.0, pitch_deg=1.0)
    d["formation"]["rows"] = [1]
    p, lines, _ = _plan(d)
    s = p.summary
    assert s["status"] == "failed" and s["mesh_iterations"] == 1
    assert not any(ln.startswith("solving joint") for ln in lines), lines
    assert s["refinement_stopped_by"] == "solver failure"
    assert "most violated at the last iterate: the dynamics of state" in s["failure"]
    assert "limits.u1_N, u2_Nm..u4_Nm, roll_deg, pitch_deg" in s["failure"]


def test_a_goal_out_of_reach_along_one_axis_is_refused_before_solving():
    """160 m along x at 5 m/s per axis needs 32 s: 25 s is refused before solving (the
    horizontal diagonal's sqrt(2) does not help; IPOPT ran 3000 iterations, 50 s, on it)."""
    d = _tiny()
    d["mission"]["duration_s"] = 25.0
    why = r"^mission\.duration_s: the goal is 160 m from the start along x, which needs at least "
    with pytest.raises(PlanningError, match=why + r"32\.0 s at limits\.velocity_mps = 5 m/s"):
        precheck(build_model(scenario_from_dict(d)))
    d["mission"]["duration_s"] = 33.0  # within reach along the axis: no refusal
    precheck(build_model(scenario_from_dict(d)))


def test_the_budget_is_checked_like_every_key():
    from gpmform.scenario import ScenarioError

    for bad, why in ((0, "must be > 0"), (-1.0, "must be > 0"), ("10", "must be a number")):
        with pytest.raises(ScenarioError, match=rf"^solver\.max_wall_s {why} "):
            scenario_from_dict({"solver": {"max_wall_s": bad}})
    assert scenario_from_dict({}).solver.max_wall_s is None
    assert scenario_from_dict({"solver": {"max_wall_s": 90}}).solver.max_wall_s == 90.0
