"""The ``heading`` frame: followers derived from the leader, checked against independent
references (finite differences of a leader flight integrated by SciPy, and the vehicle
model each follower has in the joint formulation)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from _flight import assert_flies_its_own_dynamics, derived, phase_flight

from gpmform.formation import build_model
from gpmform.formation.geometry import formation_slots, slots_to_offsets, triangle_offsets
from gpmform.scenario import ScenarioError, load_scenario, scenario_from_dict


@pytest.fixture(scope="module")
def model():
    scn = load_scenario("seed")
    return build_model(replace(scn, formation=replace(scn.formation, frame="heading")))


@pytest.fixture(scope="module")
def flight(model):
    """A phase flight integrated by SciPy (DOP853, rtol 1e-11): the leader, its chained
    thrust and yaw moment (tests/formation/_flight.py)."""
    x0 = np.array([100.0, 120.0, 5.0, 3.0, 3.0, 0.0, 0.0, 0.0, 0.8, 0.0, 0.0, 0.05])
    return phase_flight(model, x0)


def test_follower_kinematics_match_finite_differences(model, flight):
    """p_i = p_L + R r_i; v_i and a_i against central differences of p_i and v_i.

    Step 0.01 s: the difference error is about h^2/6 |p'''| (below 1e-4 here); the
    integrator's error is below 1e-8.
    """
    t, x, u, _, _ = flight
    h = t[1] - t[0]
    for slot in model.slots[1:]:
        xi, _, ai = derived(model, t, x, u, slot)
        p_expected = x[:, 0:3] + np.array([model.slot_world(c, slot) for c in x[:, 8]])
        np.testing.assert_allclose(xi[:, 0:3], p_expected, atol=1e-12)
        v_fd = (xi[2:, 0:3] - xi[:-2, 0:3]) / (2 * h)
        np.testing.assert_allclose(v_fd, xi[1:-1, 3:6], atol=1e-4)
        a_fd = (xi[2:, 3:6] - xi[:-2, 3:6]) / (2 * h)
        np.testing.assert_allclose(a_fd, ai[1:-1], atol=1e-4)
        # the turn is real: the rear slots move relative to the leader
        assert np.max(np.abs(xi[:, 3:6] - x[:, 3:6])) > 0.05


def test_follower_flies_its_own_dynamics(model, flight):
    """Exact followers: the derived state and controls in the vehicle model the joint
    formulation gives each follower reproduce central differences of the derived state in
    all 12 rows (attitude rates and angular accelerations too), and those differ from the
    leader's, so the check is not the leader's own."""
    t, x, u, _, _ = flight
    lead_u = model.layout.controls(x, u)
    lead = np.asarray(model.rhs_fun.map(t.size)(t[None, :], x[:, :12].T, lead_u.T)).T
    for slot in model.slots[1:]:
        xi, ui, own = assert_flies_its_own_dynamics(model, t, x, u, slot)
        np.testing.assert_allclose(xi[:, 8], x[:, 8], atol=0)  # yaw = chi
        assert np.all(ui[:, 0] > 0)
        assert np.max(np.abs(xi[:, 9:11] - x[:, 9:11])) > 1e-3
        assert np.max(np.abs(own[:, 9:11] - lead[:, 9:11])) > 1e-3


def test_follower_rate_is_the_time_derivative(model, flight):
    """follower_rate_fun (the verification's dx_i/dt) against central differences of the
    derived state (step 0.01 s, error below 1e-4)."""
    t, x, u, xd, ud = flight
    h = t[1] - t[0]
    fr = model.follower_rate_fun.map(t.size)
    for slot in model.slots[1:]:
        xi, _, _ = derived(model, t, x, u, slot)
        rate = np.asarray(fr(t[None, :], x.T, u.T, xd.T, ud.T, slot)).T
        fd = (xi[2:] - xi[:-2]) / (2 * h)
        np.testing.assert_allclose(fd, rate[1:-1], atol=1e-4)


def test_world_frame_keeps_the_seed_offsets():
    scn = load_scenario("seed")
    m = build_model(replace(scn, formation=replace(scn.formation, frame="world")))
    assert m.frame == "world" and m.follower_fun is None
    np.testing.assert_array_equal(m.offsets, triangle_offsets((1, 2, 3), 8.0, 45.0))
    np.testing.assert_allclose(slots_to_offsets(m.slots, 45.0), m.offsets, atol=0)


def test_heading_frame_yaw_bound_is_relative_to_the_track(model):
    np.testing.assert_allclose(np.degrees(model.state_bounds[8]), [45.0 - 60.0, 45.0 + 60.0])


def test_formation_error_in_the_leader_frame(model):
    """A follower exactly in its rotated slot has zero error; 0.3 m off along the leader's
    left axis shows as 0.3 m in the frame's y."""
    chi = 0.7
    pos = model.slot_positions(np.array([5.0, 6.0, 3.0]), chi)
    states = np.zeros((model.n_vehicles, 1, 12))
    states[:, 0, 0:3] = pos
    states[0, 0, 8] = chi
    np.testing.assert_allclose(model.formation_error(states), 0.0, atol=1e-12)
    states[2, 0, 0:2] += 0.3 * np.array([-math.sin(chi), math.cos(chi)])
    err = model.formation_error(states)[2, 0]
    np.testing.assert_allclose(err, [0.0, 0.3, 0.0], atol=1e-12)


@pytest.mark.parametrize("shape", ["line", "column", "vee", "echelon", "diamond"])
def test_shapes_keep_their_spacing(shape):
    n = 4 if shape == "diamond" else 5
    slots = formation_slots(shape, spacing_m=6.0, n_vehicles=n)
    assert slots.shape == (n, 3)
    np.testing.assert_array_equal(slots[0], 0.0)
    d = np.linalg.norm(slots[:, None] - slots[None], axis=2) + np.eye(n) * 1e9
    np.testing.assert_allclose(d.min(), 6.0, rtol=1e-12)  # nearest neighbours: the spacing


def test_explicit_offsets_and_their_errors():
    scn = scenario_from_dict(
        {"formation": {"shape": "offsets", "offsets_m": [[-5, 3, 0], [-5, -3, 0]]}}
    )
    m = build_model(scn)
    np.testing.assert_allclose(m.slots, [[0, 0, 0], [-5, 3, 0], [-5, -3, 0]])
    with pytest.raises(ScenarioError, match="formation.offsets_m"):
        scenario_from_dict({"formation": {"offsets_m": [[1, 0, 0]]}})
    with pytest.raises(ScenarioError, match=r"formation.offsets_m\[0\]"):
        scenario_from_dict({"formation": {"shape": "offsets", "offsets_m": [[0, 0, 0]]}})
    with pytest.raises(ScenarioError, match="formation.frame"):
        scenario_from_dict({"formation": {"frame": "body"}})


def test_precheck_names_the_slot_inside_a_keepout():
    """A follower slot (explicit offsets, heading frame) that starts inside a keep-out is
    rejected before solving, naming the key."""
    from gpmform.planning import PlanningError, precheck

    d = {
        "mission": {"start_m": [0.0, 0.0, 2.0], "goal_m": [400.0, 0.0, 2.0], "duration_s": 150.0},
        "formation": {"shape": "offsets", "offsets_m": [[0.0, 40.0, 0.0]], "frame": "heading"},
        "terrain": {
            "peaks": [
                {"x_m": 0.0, "y_m": 45.0, "height_m": 40.0, "sigma_x_m": 5.0, "sigma_y_m": 5.0}
            ]
        },  # fmt: skip
    }
    m = build_model(scenario_from_dict(d))
    with pytest.raises(PlanningError, match=r"mission.start_m: follower1 \(its slot"):
        precheck(m)
    d["formation"]["offsets_m"] = [[0.0, -40.0, 0.0]]  # the other side: clear
    precheck(build_model(scenario_from_dict(d)))


def test_sideslip_ratio_closes_linearly_to_the_bound(model):
    """|v_side| / b(t), b(t) = b + (sqrt(2) v_max - b)(1 - t/t_a) before t_a, b after."""
    fm, v_max = model.scenario.formation, model.scenario.limits.velocity_mps
    b, t_a = fm.max_sideslip_mps, fm.align_after_s
    assert t_a > 0
    psi = 0.3
    x = np.zeros(12)
    x[8] = psi
    x[3:5] = [-math.sin(psi) * 1.7, math.cos(psi) * 1.7]  # 1.7 m/s across the heading
    for t in (0.0, 0.25 * t_a, 0.5 * t_a, t_a, 2.0 * t_a):
        allowed = b + (math.sqrt(2.0) * v_max - b) * max(0.0, 1.0 - t / t_a)
        assert float(model.sideslip_ratio(t, x)) == pytest.approx(1.7 / allowed, rel=1e-12)


def test_velocity_rows_at_the_hull_bound_every_follower():
    """An affine function of the slot (a follower's velocity per axis) is largest at a
    slot :func:`extreme_slots` keeps, for random formations and random coefficients."""
    from gpmform.formation.geometry import extreme_slots, triangle_slots

    assert extreme_slots(triangle_slots((1, 2, 3), 8.0)) == [0, 3, 5]
    line = np.array([[0.0, 0.0, 0.0], [0.0, 8.0, 0.0], [0.0, -8.0, 0.0], [0.0, 16.0, 0.0]])
    assert extreme_slots(line) == [2, 3]
    rng = np.random.default_rng(7)
    for _ in range(200):
        slots = rng.normal(size=(int(rng.integers(2, 9)), 3)) * 10.0
        keep = extreme_slots(slots)
        a, c = rng.normal(size=2), rng.normal()
        vals = slots[:, :2] @ a + c
        assert vals[keep].max() == pytest.approx(vals.max(), abs=1e-12)
        assert vals[keep].min() == pytest.approx(vals.min(), abs=1e-12)
