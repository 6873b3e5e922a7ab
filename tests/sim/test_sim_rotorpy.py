"""RotorPy as a second simulator: the parameter mapping, the wind profile, the integrator,
tracking on the tiny plan, and the Monte Carlo / CLI wiring."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gpmform.cli import main
from gpmform.vehicle import VehicleParams, controls_from_rotor_speeds

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _rotorpy():
    return pytest.importorskip(
        "rotorpy.vehicles.multirotor", reason="RotorPy is an optional extra (gpmform[rotorpy])"
    )


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory):
    from gpmform.planning import plan

    out = tmp_path_factory.mktemp("tiny-rotorpy") / "plan"
    plan(TINY).write(out)
    return out


def _head(fp, seconds: float):
    """The plan's first ``seconds`` (a shorter flight for the slow pure-Python simulator)."""
    n = int(round(seconds / (fp.t[1] - fp.t[0]))) + 1
    return replace(
        fp,
        t=fp.t[:n],
        states=fp.states[:, :n],
        controls=fp.controls[:, :n],
        rotor_speeds=fp.rotor_speeds[:, :n],
        formation_error=fp.formation_error[:, :n],
    )


def test_rotor_layout_and_coefficients_match_the_mixer():
    mr = _rotorpy()
    from gpmform.scenario import load_scenario
    from gpmform.sim.rotorpy_sim import quad_params

    scn = load_scenario("seed")
    vp = VehicleParams()
    q = quad_params(vp, scn.limits)
    vehicle = mr.Multirotor(q, aero=False)
    rng = np.random.default_rng(5)
    for _ in range(5):
        w = rng.uniform(200.0, 500.0, 4)
        force, moment = vehicle.compute_body_wrench(np.zeros(3), w, np.zeros(3))
        u = np.asarray(controls_from_rotor_speeds(w, vp)).ravel()
        # U1 thrust, U2 pitch (body y), U3 roll (body x), U4 yaw (body z)
        np.testing.assert_allclose(force, [0.0, 0.0, u[0]], atol=1e-12)
        np.testing.assert_allclose(moment, [u[2], u[1], u[3]], rtol=1e-12, atol=1e-14)
    # hover: 4 k_T w^2 = m g at RotorPy's rotor speed for the thrust limit's quarter
    assert q["rotor_speed_max"] == pytest.approx(np.sqrt(12.03 / 4 / vp.k_thrust))
    # parasitic drag: RotorPy's -c |v| v equals gpmform's -1/2 rho S C_d |v| v
    assert q["c_Dx"] == pytest.approx(0.5 * vp.air_density * vp.body_area_m2 * vp.drag_coeff)


def test_wind_profile_is_the_field_at_the_vehicle(tiny_dir):
    _rotorpy()
    import gpmform
    from gpmform.sim import WindPerturbation, flight_wind
    from gpmform.sim.rotorpy_sim import PlanWind

    fp = gpmform.read_plan(tiny_dir)
    still = WindPerturbation(gust_shift_s=0.0, gust_scale=0.0)  # the gust stays at 20-30 s
    wind, _ = flight_wind(fp.model, np.random.default_rng(1), still)
    n = fp.n_vehicles
    for i in range(n):
        prof = PlanWind(wind, i, n)
        for t in (0.0, 22.5, 41.0):
            p = fp.states[i, int(t / 0.05), 0:3]
            pts = np.repeat(p[:, None], n, axis=1)
            want = np.asarray(wind.velocity_world(np.full(n, t), pts)).reshape(3, -1)
            np.testing.assert_allclose(prof.update(t, p), np.broadcast_to(want, (3, n))[:, i])
    # the gust (20-30 s in tiny) is seen: not a constant profile
    lead = PlanWind(wind, 0, n)
    assert (
        np.linalg.norm(
            lead.update(25.0, fp.states[0, 500, 0:3]) - lead.update(5.0, fp.states[0, 100, 0:3])
        )
        > 0.5
    )


def test_rk4_agrees_with_rotorpys_own_step(tiny_dir):
    _rotorpy()
    import gpmform
    from gpmform.sim.rotorpy_sim import fly_rotorpy

    fp = _head(gpmform.read_plan(tiny_dir), 6.0)
    fp = replace(
        fp,
        states=fp.states[:1],
        controls=fp.controls[:1],
        rotor_speeds=fp.rotor_speeds[:1],
        vehicle_names=fp.vehicle_names[:1],
    )
    a = fly_rotorpy(fp, fp.scenario.wind, integrator="rk4")["leader"]
    b = fly_rotorpy(fp, fp.scenario.wind, integrator="rotorpy")["leader"]
    assert a["completed"] and b["completed"]
    assert abs(a["max_tracking_error_m"] - b["max_tracking_error_m"]) < 1e-3
    assert abs(a["rms_tracking_error_m"] - b["rms_tracking_error_m"]) < 1e-3


def test_tracks_the_tiny_plan(tiny_dir):
    _rotorpy()
    import gpmform
    from gpmform.sim.rotorpy_sim import fly_rotorpy

    fp = gpmform.read_plan(tiny_dir)
    out = fly_rotorpy(fp, fp.scenario.wind)
    assert set(out) == set(fp.vehicle_names)
    for v in out.values():
        assert v["completed"]
        # a different model and controller: within decimetres, not the builtin's centimetres
        assert 1e-3 < v["max_tracking_error_m"] < 0.3
        assert v["rms_tracking_error_m"] < v["max_tracking_error_m"]
        assert 0.0 <= v["saturated_fraction"] <= 1.0


def test_monte_carlo_reports_both_simulators_per_vehicle(tiny_dir):
    _rotorpy()
    import gpmform
    from gpmform.sim import MonteCarloSettings, dask_client, monte_carlo

    fp = _head(gpmform.read_plan(tiny_dir), 8.0)
    with dask_client(workers=1, processes=False) as c:
        res = monte_carlo(fp, 2, 3, settings=MonteCarloSettings(simulator="rotorpy"), client=c)
    assert res["completed"] == 2
    per = res["per_vehicle"]
    assert set(per) == {"builtin", "rotorpy"}
    for sim in per:
        assert set(per[sim]) == set(fp.vehicle_names)
    for r in res["per_run"]:
        b = r["simulators"]["builtin"]
        # the builtin's per-vehicle maximum is the run's worst tracking error
        assert max(v["max_tracking_error_m"] for v in b.values()) == pytest.approx(
            r["max_tracking_error_m"]
        )
    assert res["settings"]["simulator"] == "rotorpy"


def test_cli_without_rotorpy_is_one_line_exit_2(tiny_dir, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rotorpy", None)
    monkeypatch.setitem(sys.modules, "rotorpy.vehicles.multirotor", None)
    monkeypatch.setitem(sys.modules, "rotorpy.controllers.quadrotor_control", None)
    assert main(["simulate", str(tiny_dir), "--simulator", "rotorpy", "--runs", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'gpmform[rotorpy]'" in err[0]
