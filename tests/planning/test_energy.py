"""Energy of a plan against the battery; the objective choice; the free flight time."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from gpmform import PlanningError, plan
from gpmform.formation import build_model
from gpmform.planning import precheck
from gpmform.scenario import ScenarioError, scenario_from_dict
from gpmform.vehicle import power_components

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny(**sections) -> dict:
    d = tomllib.loads(TINY.read_text())
    for sec, kv in sections.items():
        d.setdefault(sec, {}).update(kv)
    return d


def test_energy_table_matches_numpy_power_on_the_grid(tiny_plan):
    """summary.json's Wh against the NumPy evaluation of the power model (not the CasADi
    function the summary uses), integrated by Simpson's rule on the same grid."""
    from scipy.integrate import simpson

    p = tiny_plan
    e = p.summary["energy"]
    wind = p.model.wind
    for i, name in enumerate(p.vehicle_names):
        x, u = p.states[i].T, p.controls[i].T
        w = np.stack([np.asarray(wind.velocity_world(tk, x[0:3, k])).ravel()
                      for k, tk in enumerate(p.t)], axis=1)  # fmt: skip
        pe = power_components(x, u, w, p.model.params)["electrical"]
        wh = simpson(pe, x=p.t) / 3600.0
        assert e["vehicles"][name]["electrical_Wh"] == pytest.approx(wh, rel=1e-4)
        assert e["vehicles"][name]["battery_share"] == pytest.approx(
            e["vehicles"][name]["electrical_Wh"] / p.model.params.battery_Wh, rel=1e-12
        )
    row = next(c for c in p.checks if c.name == "battery reserve at landing")
    assert row.value == pytest.approx(1.0 - e["max_battery_share"], rel=1e-12) and row.passed


def test_mission_beyond_the_battery_is_rejected_before_solving():
    d = _tiny(vehicle={"battery_Wh": 1.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(scenario_from_dict(d))
    with pytest.raises(PlanningError, match=r"vehicle\.battery_Wh.*mission\.duration_s = 60"):
        precheck(model)


def test_cli_battery_exit_2(tmp_path):
    f = tmp_path / "small.toml"
    f.write_text(TINY.read_text() + "\n[vehicle]\nbattery_Wh = 1.0\n")
    r = subprocess.run(
        [sys.executable, "-m", "gpmform.cli", "plan", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "vehicle.battery_Wh" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ("power", "solver.objective must be one of"),
        ({"seed": -1.0}, "solver.objective.seed must be >= 0"),
        ({"speed": 1.0}, "solver.objective.speed is not an objective"),
        ({"seed": 0.0}, "needs a weight > 0"),
    ],
)
def test_objective_errors_name_the_key(value, needle):
    with pytest.raises(ScenarioError, match=needle):
        scenario_from_dict(_tiny(solver={"objective": value}))


def test_duration_range_parses_and_rejects_bad_tables():
    scn = scenario_from_dict(_tiny(mission={"duration_s": {"min": 40.0, "max": 80.0}}))
    assert scn.mission.duration_range_s == (40.0, 80.0) and scn.mission.duration_s == 60.0
    with pytest.raises(ScenarioError, match="mission.duration_s.max"):
        scenario_from_dict(_tiny(mission={"duration_s": {"min": 80.0, "max": 40.0}}))
    with pytest.raises(ScenarioError, match="needs exactly min and max"):
        scenario_from_dict(_tiny(mission={"duration_s": {"min": 40.0}}))


def test_each_objective_wins_on_its_own_measure(tiny_plan):
    """The electrical plan spends no more Wh than the seed-index plan, which has no larger
    J: each optimum is best on the measure it minimises (both verified)."""
    elec = plan(scenario_from_dict(_tiny(solver={"objective": "electrical"})))
    assert elec.status == "verified"
    seed = tiny_plan.summary
    e = elec.summary
    assert e["energy"]["electrical_Wh"] <= seed["energy"]["electrical_Wh"] * (1 + 1e-6)
    assert seed["objective"] <= e["objective"] * (1 + 1e-6)
    # the NLP's electrical objective is the summary's Wh, by quadrature against trapezoid
    assert e["nlp_objective"] / 3600.0 == pytest.approx(e["energy"]["electrical_Wh"], rel=1e-3)


def test_free_duration_plan_verifies_within_its_range():
    d = _tiny(
        mission={"duration_s": {"min": 40.0, "max": 80.0}}, solver={"objective": "electrical"}
    )
    p = plan(scenario_from_dict(d))
    assert p.status == "verified"
    T = p.summary["duration_s"]
    assert 40.0 - 1e-9 <= T <= 80.0 + 1e-9
    assert p.t[-1] == pytest.approx(T) and p.scenario.mission.duration_s == pytest.approx(T)


def test_yaw_accel_weight_is_per_unit_of_the_objective():
    """``formation.yaw_accel_weight`` is per unit of the seed's index: doubled with the
    index's weight 2, and scaled by P_elec / U1^2 at hover for the electrical objective
    (P_elec at hover from momentum theory: T^1.5 / sqrt(2 rho A) / FM / eta in still air)."""
    from dataclasses import replace

    from gpmform.formation import build_model
    from gpmform.formation.cost import yaw_accel_weight
    from gpmform.scenario import load_scenario

    scn = load_scenario("seed")
    w = scn.formation.yaw_accel_weight
    assert yaw_accel_weight(build_model(scn)) == w
    two = replace(scn, solver=replace(scn.solver, objective={"seed": 2.0}))
    assert yaw_accel_weight(build_model(two)) == 2.0 * w
    elec = replace(scn, solver=replace(scn.solver, objective={"electrical": 1.0}))
    m = build_model(elec)
    p = m.params
    t = p.hover_thrust_N
    ideal = t**1.5 / np.sqrt(2.0 * p.air_density * p.rotor_area_m2)
    p_elec = ideal / p.figure_of_merit / p.drivetrain_efficiency
    assert yaw_accel_weight(m) == pytest.approx(w * p_elec / t**2, rel=1e-9)
