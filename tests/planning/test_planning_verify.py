"""End-to-end planning of the tiny CI scenario, the verification and the pre-checks."""

from __future__ import annotations

import copy
import csv
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gpmform import PlanningError, plan
from gpmform.formation import build_model
from gpmform.planning import precheck
from gpmform.scenario import load_scenario, scenario_from_dict
from gpmform.verify import verify_samples

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def test_refinement_stops_at_the_first_verified_mesh(tiny_plan):
    """refine_until = "verified" (the default) against "tolerance" on the same scenario.

    The tiny scenario's first mesh passes the dense-grid checks while its error estimate is
    still above refine_tol, so the default stops there; "tolerance" refines on. The finer
    mesh is the reference for the objective (mesh refinement moved J by < 1e-5 here).
    """
    s = tiny_plan.summary
    refine_tol = tiny_plan.scenario.solver.refine_tol
    assert s["status"] == "verified"
    assert s["mesh_iterations"] == 1
    assert s["mesh_error_estimate"] > refine_tol  # stopped by the checks, not the estimate
    assert s["refinement_stopped_by"] == "verified"
    fine = plan(tiny_plan.scenario.with_solver(refine_until="tolerance")).summary
    assert fine["status"] == "verified"
    assert fine["mesh_iterations"] > 1
    expected = "tolerance" if fine["mesh_error_estimate"] <= refine_tol else "mesh iterations"
    assert fine["refinement_stopped_by"] == expected
    assert fine["nodes"] > s["nodes"]
    assert s["objective"] == pytest.approx(fine["objective"], rel=1e-4)


def test_refined_meshes_restart_with_constant_bound_multipliers():
    """The first solve starts the bound multipliers at mu / slack ("mu-based", with a small
    mu_init); a refined mesh restarts from the previous optimum with IPOPT's constant start
    (``planning.RESTART``). With the first solve's start, the refined mesh of an order-3,
    16-segment tiny plan took 50 iterations, against 23 (fifth session; the seed's refined
    meshes 142-457 against 35-43). The bound (35) sits between the two."""
    d = _tiny_dict()
    d["solver"]["order"], d["solver"]["segments"] = 3, 16
    messages: list[str] = []
    p = plan(scenario_from_dict(d), progress=messages.append)
    its = [int(m.split(", ")[1].split()[0]) for m in messages if m.startswith("mesh ")]
    assert p.status == "verified"
    assert len(its) >= 2, messages  # order 3 needs a refined mesh here
    assert max(its[1:]) <= 35, its


def test_a_large_bound_margin_keeps_the_rotor_floor_reachable():
    """The rotor floor is min(15 bound_margin, 15 %) of the hover share: with bound_margin
    0.3 an uncapped floor (450 % of hover) would make the tiny scenario infeasible."""
    d = _tiny_dict()
    d["solver"]["bound_margin"] = 0.3
    p = plan(scenario_from_dict(d))
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]


def test_single_vehicle_without_keepouts_is_verified(tmp_path):
    """Nothing to keep clear of: the clearance and separation checks pass with +inf, and
    summary.json stays strict JSON (null where nothing was measured)."""
    d = _tiny_dict()
    d["formation"]["rows"] = [1]
    d["terrain"]["peaks"] = [
        {"x_m": 80.0, "y_m": 4.0, "height_m": 3.0, "sigma_x_m": 12.0, "sigma_y_m": 12.0}
    ]  # below the ceiling: flown over, no keep-out cylinder
    p = plan(scenario_from_dict(d))
    assert not p.model.keepouts and p.states.shape[0] == 1
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    p.write(tmp_path)

    def reject(token):
        raise ValueError(f"non-standard JSON constant {token}")

    s = json.loads((tmp_path / "summary.json").read_text(), parse_constant=reject)
    assert s["min_obstacle_clearance_m"] is None and s["min_separation_m"] is None
    assert s["min_terrain_clearance_m"] >= p.scenario.limits.ground_clearance_m


def test_the_accepted_mesh_is_verified_once(monkeypatch):
    """The refinement's acceptance test verifies the plan; the Plan reuses that result."""
    import gpmform.planning as planning

    calls = []
    real = planning.verify_samples
    monkeypatch.setattr(planning, "verify_samples", lambda *a: calls.append(1) or real(*a))
    p = plan(TINY)
    assert p.summary["refinement_stopped_by"] == "verified"
    assert p.summary["mesh_iterations"] == len(calls) == 1


def _checks(model, t, s, c, r):
    checks, _ = verify_samples(model, t, s, c, r)
    return {k.name: k for k in checks}


def test_tiny_scenario_is_verified(tiny_plan):
    s = tiny_plan.summary
    assert s["status"] == "verified", [c.as_dict() for c in tiny_plan.checks if not c.passed]
    assert s["max_formation_error_m"] <= 0.1
    assert s["min_obstacle_clearance_m"] >= tiny_plan.scenario.limits.safety_distance_m
    assert s["terminal_position_error_m"] <= 0.05
    # the dense-grid objective agrees with the quadrature objective (independent integrals)
    assert s["objective_dense_grid"] == pytest.approx(s["objective"], rel=2e-3)
    # at least 20 samples per second for every vehicle
    assert tiny_plan.t.size >= 20 * tiny_plan.scenario.mission.duration_s
    assert tiny_plan.states.shape[0] == 3


def test_verification_catches_planted_violations(tiny_plan):
    p = tiny_plan
    base = (p.model, p.t, p.states, p.controls, _rates(p))
    assert all(c.passed for c in _checks(*base).values())
    k = p.model.keepouts[0]
    m = p.t.size // 2
    # 1. a follower inside the keep-out cylinder for one sample
    s = p.states.copy()
    s[2, m, 0:2] = [k.x_m + 0.5 * k.radius_m, k.y_m]
    got = _checks(p.model, p.t, s, p.controls, base[4])
    assert not got["obstacle clearance"].passed
    assert not got["formation error"].passed  # it also left its slot
    # 2. the leader above the ceiling
    s = p.states.copy()
    s[0, m, 2] = p.scenario.limits.ceiling_m + 0.5
    assert not _checks(p.model, p.t, s, p.controls, base[4])["bound violation"].passed
    # 3. a thrust that does not produce the planned motion
    c = p.controls.copy()
    c[1, m : m + 10, 0] += 0.5
    got = _checks(p.model, p.t, p.states, c, base[4])
    assert not got["dynamics residual, acceleration rows"].passed
    # 4. a vehicle short of its goal
    s = p.states.copy()
    s[1, -1, 0] -= 1.0
    assert not _checks(p.model, p.t, s, p.controls, base[4])["terminal position error"].passed
    # 5. two vehicles closer than formation.min_separation_m for one sample
    s = p.states.copy()
    s[2, m, 0:3] = s[1, m, 0:3] + [0.5 * p.scenario.formation.min_separation_m, 0.0, 0.0]
    got = _checks(p.model, p.t, s, p.controls, base[4])
    assert not got["vehicle separation"].passed
    assert got["vehicle separation"].value == pytest.approx(
        0.5 * p.scenario.formation.min_separation_m
    )


def _rates(p):
    from gpmform.planning import _sample

    return _sample(p.model, p.scenario, p.solution)[3]


def test_outputs_are_written(tiny_plan, tmp_path):
    files = tiny_plan.write(tmp_path)
    names = {f.name for f in files}
    assert {"summary.json", "trajectory.csv"} <= names
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "status",
        "formulation",
        "solver",
        "objective",
        "energy",
        "rotor_coefficient_energy_J",
        "solve_time_s",
        "iterations",
        "nodes",
        "vehicles",
        "max_dynamics_residual",
        "max_bound_violation",
        "min_obstacle_clearance_m",
        "min_terrain_clearance_m",
        "max_formation_error_m",
        "terminal_position_error_m",
    ):
        assert key in summary
    # the power model's shaft energy is the only one; the k_d figure is labelled as such
    assert "shaft_energy_J" not in summary
    kd = np.trapezoid(
        tiny_plan.model.params.k_torque * np.sum(tiny_plan.rotor_speeds**3, axis=2),
        tiny_plan.t,
        axis=1,
    )
    np.testing.assert_allclose(summary["rotor_coefficient_energy_J"], kd.sum(), rtol=1e-12)
    with open(tmp_path / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * tiny_plan.t.size
    assert set(rows[0]) >= {"vehicle", "t", "x", "U1", "omega4"}
    assert not list(tmp_path.glob(".*.tmp"))


def _tiny_dict() -> dict:
    return tomllib.loads(TINY.read_text())


def test_start_inside_obstacle_is_reported_before_solving():
    d = copy.deepcopy(_tiny_dict())
    d["mission"]["start_m"] = [80.0, 4.0, 2.0]
    with pytest.raises(PlanningError, match="mission.start_m"):
        precheck(build_model(scenario_from_dict(d)))


def test_unreachable_goal_is_reported_before_solving():
    d = copy.deepcopy(_tiny_dict())
    d["mission"]["duration_s"] = 10.0
    with pytest.raises(PlanningError, match="mission.duration_s"):
        precheck(build_model(scenario_from_dict(d)))


def test_slots_closer_than_the_minimum_separation_are_reported():
    d = copy.deepcopy(_tiny_dict())
    d["formation"]["spacing_m"] = 2.0
    d["formation"]["min_separation_m"] = 3.0
    with pytest.raises(PlanningError, match=r"formation.spacing_m: .* 2.00 m apart"):
        precheck(build_model(scenario_from_dict(d)))


def test_start_below_terrain_clearance_is_reported():
    d = copy.deepcopy(_tiny_dict())
    d["mission"]["start_m"] = [0.0, 0.0, 0.1]
    with pytest.raises(PlanningError, match="ground_clearance_m"):
        precheck(build_model(scenario_from_dict(d)))


def test_seed_precheck_passes():
    """The seed meets the pre-checks' conditions (measured here on its own geometry), the
    pre-check passes it, and at 90 % of the straight-line time at top speed it is refused."""
    model = build_model(load_scenario("seed"))
    scn, lim = model.scenario, model.scenario.limits
    for p in (scn.mission.start_m, scn.mission.goal_m):
        q = np.asarray(p) - model.offsets  # every vehicle's position, (V, 3)
        for k in model.keepouts:
            outside = np.hypot(q[:, 0] - k.x_m, q[:, 1] - k.y_m) - k.radius_m
            assert outside.min() >= lim.safety_distance_m
        assert q[:, 2].max() <= lim.ceiling_m
    assert precheck(model) is None
    straight = np.linalg.norm(np.subtract(scn.mission.goal_m, scn.mission.start_m))
    d = copy.deepcopy(scn.source)
    d["mission"]["duration_s"] = 0.9 * straight / (lim.velocity_mps * np.sqrt(2.0))
    with pytest.raises(PlanningError, match="mission.duration_s"):
        precheck(build_model(scenario_from_dict(d)))


def test_dense_grid_states_match_solution_nodes(tiny_plan):
    ps = tiny_plan.solution.phase()
    x, _ = ps.interpolate(ps.t_nodes)
    np.testing.assert_allclose(x, ps.x_nodes, atol=1e-9)


def test_the_shared_tiny_plan_is_read_only(tiny_plan):
    """The session's tiny plan (tests/conftest.py) refuses in-place changes."""
    p = tiny_plan
    for a in (p.states, p.controls, p.t, p.model.offsets, p.solution.phase().u_nodes):
        with pytest.raises(ValueError, match="read-only"):
            a[0, ...] = 0.0
