"""Closed-loop flight: plan reproduction, hover against a wind step, determinism, propagation."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from gpmform.planfolder import Plan, read_plan
from gpmform.planning import plan
from gpmform.scenario import load_scenario
from gpmform.sim import (
    WindPerturbation,
    flight_wind,
    fly,
    phase_rhs,
    propagation_check,
)

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def tiny_written(tmp_path_factory, tiny_plan):
    out = tmp_path_factory.mktemp("tiny-plan")
    tiny_plan.write(out)
    return tiny_plan, out


def test_load_plan_round_trip(tiny_written):
    p, out = tiny_written
    fp = read_plan(out)
    np.testing.assert_array_equal(fp.states, p.states)
    np.testing.assert_array_equal(fp.controls, p.controls)
    np.testing.assert_allclose(fp.offsets, p.model.offsets)
    assert fp.formulation == p.formulation
    np.testing.assert_array_equal(fp.phase.x_points, p.solution.phase().x_points)


def test_planning_wind_reproduces_tiny_plan(tiny_written):
    p, _ = tiny_written
    m = fly(p).metrics()
    assert m["max_tracking_error_m"] <= 0.01
    assert m["max_formation_error_m"] <= 0.01
    # the simulator's energy is the seed's k_d sum(w^3) figure, as the plan's
    kd = p.summary["rotor_coefficient_energy_J"]
    assert abs(m["energy_J"] - kd) <= 1e-3 * kd
    assert m["keeps_all"]


def test_propagation_check_per_segment(tiny_written):
    p, out = tiny_written
    fp = read_plan(out)
    rep = propagation_check(fp.phase, phase_rhs(fp.model, fp.formulation))
    assert rep.success.all()
    assert rep.mismatch.shape == (fp.phase.mesh.n_segments, 12)
    # a verified plan's short segments propagate to within centimetres
    assert rep.position_mismatch_m().max() < 0.05
    # a corrupted control is seen in its segment
    bad = fp.phase
    bad.u_nodes = bad.u_nodes.copy()
    bad.u_nodes[bad.mesh.node_offsets()[3] :, 0] += 0.5
    rep2 = propagation_check(bad, phase_rhs(fp.model, fp.formulation), segments=[3])
    assert rep2.position_mismatch_m()[0] > 10 * rep.position_mismatch_m()[3]


def _hover_plan(duration_s: float = 30.0) -> Plan:
    """A hand-made plan: the tiny formation hovering in still air at 5 m."""
    from gpmform.formation import build_model

    scn = load_scenario(TINY)
    src = dict(scn.source)
    src["wind"] = {"steady": {"speed_mps": 0.0}}
    src["terrain"] = {"base": {"length_scale_m": 100.0, "amplitude_m": 0.0}}
    from gpmform.scenario import scenario_from_dict

    model = build_model(scenario_from_dict(src))
    t = np.arange(0.0, duration_s + 1e-9, 0.05)
    states = np.zeros((model.n_vehicles, t.size, 12))
    states[:, :, 0:3] = np.array([10.0, 10.0, 5.0]) - model.offsets[:, None, :]
    controls = np.zeros((model.n_vehicles, t.size, 4))
    controls[..., 0] = model.params.mass_kg * model.params.gravity
    return Plan.from_trajectory(model.scenario, t, states, controls, model=model)


def test_hover_rejects_a_wind_step():
    fp = _hover_plan()

    class Step:  # a 3 m/s step of horizontal wind at t = 5 s
        def velocity_world(self, t, p):
            t = np.asarray(t, dtype=float)
            s = np.where(t >= 5.0, 3.0, 0.0)
            return np.stack([s * np.cos(0.5), s * np.sin(0.5), 0.0 * s])

        def breakpoints(self):
            return (5.0,)

    f = fly(fp, Step())
    err = f.tracking_error
    assert np.all(np.isfinite(err))
    assert err.max() < 0.5  # bounded excursion under a 3 m/s step
    settled = f.t >= 20.0
    assert err[:, settled].max() < 0.02  # integral action removes the offset
    assert np.abs(f.states[:, settled, 3:6]).max() < 0.02


def test_flight_wind_is_deterministic_by_seed(tiny_written):
    p, _ = tiny_written
    pert = WindPerturbation(turbulence_w20_mps=7.7)
    w1, r1 = flight_wind(p.model, np.random.default_rng(5), pert)
    w2, r2 = flight_wind(p.model, np.random.default_rng(5), pert)
    w3, r3 = flight_wind(p.model, np.random.default_rng(6), pert)
    assert r1 == r2 and r1 != r3
    f1, f2 = fly(p, w1), fly(p, w2)
    np.testing.assert_array_equal(f1.states, f2.states)
    assert f1.metrics() == f2.metrics()
    assert not np.array_equal(f1.states, fly(p, w3).states)
    # gust draws stay within the stated ranges
    g = load_scenario(TINY).source["wind"]["gust"]
    assert abs(r1["gust"]["t_start_s"] - g["t_start_s"]) <= pert.gust_shift_s
    assert abs(r1["gust"]["v_max_mps"] / g["v_max_mps"] - 1) <= pert.gust_scale


def test_saturation_keeps_rotors_non_negative():
    from gpmform.sim import TrackingController

    fp = _hover_plan(1.0)
    ctrl = TrackingController(fp.model.params, fp.model.control_bounds)
    x = fp.states[:, 0].copy()
    x[:, 6] = 1.2  # a large roll error asks for a large moment
    u, _, sat = ctrl(x, np.zeros((3, 3)), fp.states[:, 0], fp.controls[:, 0] * 0.2)
    from gpmform.vehicle import rotor_speeds_squared

    w2 = np.asarray(rotor_speeds_squared(u.T, fp.model.params))
    assert (w2 >= -1e-9).all()
    cb = fp.model.control_bounds
    assert np.all(u >= cb[:, 0] - 1e-12) and np.all(u <= cb[:, 1] + 1e-12)
    assert sat.all()


@pytest.mark.slow
def test_planning_wind_reproduces_seed_plan(tiny_plan):
    # full size (the seed, about a minute to plan) with GPMFORM_FULL=1; CI runs it small
    p = plan("seed") if os.environ.get("GPMFORM_FULL") == "1" else tiny_plan
    m = fly(p).metrics()
    assert m["max_formation_error_m"] <= 0.01
    assert m["max_tracking_error_m"] <= 0.01


def test_every_bound_is_judged_by_name_with_its_worst_excess(tiny_written):
    """A flight's per-bound record against the same numbers taken from its states with
    NumPy: a horizontal speed bound set to half the flown maximum is the one bound broken,
    by exactly max |v_x| - v/2 - the allowed violation."""
    p, _ = tiny_written
    f = fly(p)
    vx = np.abs(f.states[..., 3]).max()
    sb = np.array(f.limits["state_bounds"])
    sb[3] = (-0.5 * vx, 0.5 * vx)
    f.limits["state_bounds"] = sb.tolist()
    m = f.metrics()
    allowed = f.limits["max_bound_violation"]
    assert m["excess"]["state.vx"] == pytest.approx(vx - 0.5 * vx - allowed, abs=1e-12)
    broken = [k for k, kept in m["keeps_bound"].items() if not kept]
    assert broken == ["state.vx"]
    assert not m["keeps"]["state_bounds"] and not m["keeps_all"]
    assert {"formation", "obstacles", "terrain", "ceiling", "separation"} <= set(m["keeps"])
    assert set(m["keeps_bound"]) >= {"state.phi", "state.phi_dot", "control.U1", "control.U4"}


def test_flown_energy_and_separation_in_the_plans_units(tiny_written):
    """Flown in the planning wind the closed loop tracks the plan within 1 cm, so its
    energy in the plan's power model is the plan's summary's to 0.5 %, and its closest
    pair the plan's to 2 cm."""
    p, _ = tiny_written
    m = fly(p).metrics()
    e = p.summary["energy"]
    assert m["shaft_Wh"] == pytest.approx(e["shaft_Wh"], rel=5e-3)
    assert m["electrical_Wh"] == pytest.approx(e["electrical_Wh"], rel=5e-3)
    assert m["min_separation_m"] == pytest.approx(p.summary["min_separation_m"], abs=0.02)


def test_the_ground_holds_a_take_off_and_a_landing_up_and_nothing_else():
    """tiny from the ground to the ground, flown closed loop in a perturbed wind: the ground
    holds the vehicles where they stand on it (no sinking below the data at lift-off or
    touch-down), so the terrain family is kept; in the formation flight it holds nothing."""
    import tomllib

    from gpmform.scenario import scenario_from_dict
    from gpmform.sim.flight import _ground_contact

    d = tomllib.loads(TINY.read_text())
    d["mission"].update(takeoff=True, landing=True)
    p = plan(scenario_from_dict(d))
    assert p.status == "verified"
    wind, _ = flight_wind(p.model, np.random.default_rng(3), WindPerturbation())
    flight = fly(p, wind)
    m = flight.metrics()
    assert m["keeps"]["terrain"], m["excess"]["terrain"]
    assert float(flight.terrain_clearance.min()) >= -1e-9
    # the contact acts in the ground phases only: a vehicle below the ground in the flight
    # stays there (its clearance broken), one in the take-off is put back on it
    t_a, t_b = p.flight_span
    steps = np.array([0.0, 0.5 * (t_a + t_b)])
    contact = _ground_contact(p.model, steps)
    y = np.zeros((1, 15))
    y[0, 0:3] = p.states[0, 0, 0:3] - [0.0, 0.0, 0.3]
    y[0, 5] = -1.0
    held = contact(0, y)
    assert held[0, 2] == pytest.approx(p.states[0, 0, 2], abs=0.05) and held[0, 5] == 0.0
    np.testing.assert_array_equal(contact(1, y), y)
    from gpmform.formation import build_model

    airborne = build_model(load_scenario(TINY))  # no ground phases: no contact anywhere
    assert _ground_contact(airborne, steps)(0, y) is y
