"""Take-off and landing phases (``mission.takeoff``, ``mission.landing``): a plan from rest
on the ground to rest on the ground, checked by the independent CSV checker and a separate
integrator; bad combinations refused naming the key (its exports:
tests/export/test_export_ground.py)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gpmform import load_scenario, plan
from gpmform.scenario import ScenarioError, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "data" / "tiny.toml"


def _csvcheck():
    spec = importlib.util.spec_from_file_location("csvcheck", ROOT / "tests/corpus/csvcheck.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _tiny(**mission) -> dict:
    d = tomllib.loads(TINY.read_text())
    d["name"] = "tiny-ground"
    d["mission"].update(mission)
    return d


@pytest.fixture(scope="module")
def ground_plan(tmp_path_factory):
    """tiny with a take-off (its default length) and a 6 s landing, world frame."""
    scn = scenario_from_dict(_tiny(takeoff=True, landing={"duration_s": 6.0}))
    p = plan(scn)
    out = tmp_path_factory.mktemp("ground") / "plan"
    p.write(out)
    return p, out


def test_the_plan_verifies_from_the_ground_to_the_ground(ground_plan):
    p, out = ground_plan
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    names = [c.name for c in p.checks]
    assert "on the ground at take-off and landing" in names
    # the independent checker (no gpmform import) re-derives the phases from the docs:
    # the default take-off length, rest and ground contact at both ends, the clearance
    # per phase, start_m and goal_m where the formation flight starts and ends
    assert _csvcheck().check_plan_folder(out) == []
    phases = json.loads((out / "summary.json").read_text())["phases"]
    assert [r["phase"] for r in phases] == ["takeoff", "formation", "landing"]
    # the take-off climbs 2 m - ground: max(5 s, 3 h / 5 m/s) = 5 s; the landing is 6 s
    assert phases[0]["tf_s"] == 5.0 and phases[2]["tf_s"] - phases[2]["t0_s"] == 6.0
    assert p.t[-1] == pytest.approx(5.0 + 60.0 + 6.0, abs=1e-12)


def test_each_phase_reports_its_energy_and_they_add_up(ground_plan):
    p, _ = ground_plan
    rows = p.summary["phases"]
    total = p.summary["energy"]["electrical_Wh"]
    assert sum(r["electrical_Wh"] for r in rows) == pytest.approx(total, rel=1e-12)
    assert sum(r["objective_dense_grid"] for r in rows) == pytest.approx(
        p.summary["objective_dense_grid"], rel=1e-12
    )
    # a hover-like climb of 5 s and 6 s costs about their share of the hover power
    hover_w = rows[1]["electrical_Wh"] / 60.0  # Wh per s in the flight
    for r in (rows[0], rows[2]):
        per_s = r["electrical_Wh"] / (r["tf_s"] - r["t0_s"])
        assert 0.5 * hover_w < per_s < 2.0 * hover_w


def test_ground_phases_fly_their_dynamics_under_a_separate_integrator(ground_plan):
    # SciPy's DOP853 under the interpolated controls, from each phase's collocated start
    p, _ = ground_plan
    sims = p.solution.simulate()
    for name in ("takeoff", "landing"):
        assert sims[name].success
        assert np.max(sims[name].deviation[0:3]) < 0.01, name  # m


def test_the_phases_are_linked_and_start_and_end_at_rest(ground_plan):
    p, _ = ground_plan
    sol = p.solution
    assert list(sol.phases) == ["takeoff", "leader", "landing"]
    a, b, c = (sol.phases[n] for n in sol.phases)
    np.testing.assert_allclose(a.final_state, b.x_points[0], atol=1e-7)
    np.testing.assert_allclose(b.final_state, c.x_points[0], atol=1e-7)
    np.testing.assert_allclose(a.x_points[0, 3:6], 0.0, atol=1e-12)
    np.testing.assert_allclose(c.final_state[3:6], 0.0, atol=1e-12)
    # the lowest vehicle on the terrain at both ends: on the NLP's smooth surface, which
    # tiny's base terrain keeps within 1e-5 m of the exact one there
    for k in (0, -1):
        ground = p.states[:, k, 2] - p.terrain.height_exact(p.states[:, k, 0], p.states[:, k, 1])
        assert float(np.min(ground)) == pytest.approx(0.0, abs=1e-5)


def test_the_seed_stays_airborne_without_the_keys():
    scn = load_scenario("seed")
    assert scn.mission.takeoff is None and scn.mission.landing is None


@pytest.mark.parametrize(
    ("mission", "solver", "needle"),
    [
        ({"takeoff": 3}, {}, "mission.takeoff must be true, false or a table"),
        ({"landing": {"duration": 4}}, {}, "mission.landing.duration is not a known key"),
        ({"takeoff": {"duration_s": -1}}, {}, "mission.takeoff.duration_s"),
        ({"takeoff": True, "start_velocity_mps": [1, 0, 0]}, {}, "starts at rest"),
        ({"landing": True}, {"formulation": "joint"}, "solver.formulation"),
        ({"takeoff": True, "duration_s": {"min": 50, "max": 70}}, {}, "free flight time"),
    ],
)
def test_bad_combinations_are_refused_naming_the_key(mission, solver, needle):
    d = _tiny(**mission)
    d.setdefault("solver", {}).update(solver)
    with pytest.raises(ScenarioError, match=needle):
        scenario_from_dict(d)


def test_replanning_a_mission_with_ground_phases_is_refused(ground_plan):
    from gpmform import Replanner

    p, _ = ground_plan
    with pytest.raises(ValueError, match="mission.takeoff"):  # a PlanningError
        Replanner(p)


def test_cli_exit_2_for_a_bad_takeoff(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        TINY.read_text().replace(
            "goal_m = [160.0, 0.0, 2.0]", "goal_m = [160.0, 0.0, 2.0]\ntakeoff = 3"
        )
    )
    r = subprocess.run(
        [sys.executable, "-m", "gpmform.cli", "plan", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "mission.takeoff" in r.stderr
    assert "Traceback" not in r.stderr


def test_the_turning_formation_takes_off_and_lands_too(tmp_path):
    d = _tiny(takeoff=True, landing=True)
    d["formation"]["frame"] = "heading"
    p = plan(scenario_from_dict(d))
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    p.write(tmp_path / "plan")
    assert _csvcheck().check_plan_folder(tmp_path / "plan") == []
    # the followers stand on their slots about the landing's yaw, the reference heading
    # (start -> goal along +x: 0 rad), at rest
    assert p.states[0, -1, 8] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(p.states[:, -1, 3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(p.states[:, 0, 3:6], 0.0, atol=1e-9)


def test_the_report_lists_each_phase_s_energy(ground_plan):
    from gpmform.report.energy import energy_table_html

    p, _ = ground_plan
    text = energy_table_html(p.summary)
    for r in p.summary["phases"]:
        assert f"<td>{r['phase']}</td><td>{r['t0_s']:.1f} to {r['tf_s']:.1f}</td>" in text
        assert f"<td>{r['electrical_Wh']:.3f}</td>" in text


@pytest.mark.parametrize(
    ("mission", "formation", "needle"),
    [
        ({"takeoff": {"ground_m": [80.0, 4.0]}}, {}, "from a keep-out or no-fly zone"),
        (
            {"landing": True, "start_m": [0.0, 0.0, 4.0], "goal_m": [160.0, 0.0, 4.0]},
            {"shape": "offsets", "offsets_m": [[-5, 4, 0], [-5, -4, -2.2]]},
            r"leader would rest 2\.2\d m above its own ground",
        ),
    ],
)
def test_a_formation_that_cannot_stand_there_is_refused_before_solving(mission, formation, needle):
    from gpmform.planning import PlanningError

    d = _tiny(**mission)
    d["formation"].update(formation)
    if "offsets_m" in formation:
        d["formation"].pop("rows", None)
    with pytest.raises(PlanningError, match=needle):
        plan(scenario_from_dict(d))


def test_the_joint_formulation_is_refused_however_it_is_asked():
    from gpmform.planning import PlanningError

    with pytest.raises(PlanningError, match="--formulation joint"):
        plan(scenario_from_dict(_tiny(takeoff=True)), formulation="joint")
