"""Reconfiguration: a formation scale s(t) multiplies every slot of the ``heading`` frame.

The derived followers are checked against finite differences of a leader flight (with its
scale states) integrated by SciPy; the gap scenario (tests/data/gap.toml) must contract
through the gap and verify, and be rejected before solving with ``scale_min = 1``.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import casadi
import numpy as np
import pytest
from _flight import assert_flies_its_own_dynamics, derived, phase_flight

import gpmform
from gpmform.formation import build_model, build_transformed
from gpmform.formation.feasibility import gap_blocked, reachable_scale_min
from gpmform.ocp.problem import Vars
from gpmform.planfolder import read_plan
from gpmform.planning import PlanningError, planning_mesh, precheck
from gpmform.replan import Replanner
from gpmform.scenario import ScenarioError, load_scenario, scenario_from_dict

GAP = Path(__file__).parents[1] / "data" / "gap.toml"


def _load(path: Path = GAP, **formation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the seed vehicle's figure-of-merit note
        scn = load_scenario(path)
    return replace(scn, formation=replace(scn.formation, **formation)) if formation else scn


@pytest.fixture(scope="module")
def model():
    return build_model(_load())


@pytest.fixture(scope="module")
def flight(model):
    """A phase flight with a breathing formation: the leader, its chained thrust and yaw
    moment, and the scale chain s .. s''' under a smooth snap (tests/formation/_flight.py)."""
    x0 = np.array([10.0, 12.0, 5.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.8, 0.0, 0.0, 0.05])
    return phase_flight(model, x0, scale0=(0.8, -0.03, 0.01, 0.01 * math.cos(8.0)))


def test_scaled_follower_kinematics_match_finite_differences(model, flight):
    """p_i = p_L + s R r_i; v_i and a_i (with s', s'') against central differences.

    Step 0.01 s: the difference error is about h^2/6 |p'''| (below 1e-4 here)."""
    t, x, u, _, _ = flight
    h = t[1] - t[0]
    assert model.scaling
    for slot in _slots_with_height(model):
        xi, _, ai = derived(model, t, x, u, slot)
        turned = np.array([model.slot_world(c, slot) for c in x[:, 8]])
        np.testing.assert_allclose(xi[:, 0:3], x[:, 0:3] + x[:, 16:17] * turned, atol=1e-12)
        v_fd = (xi[2:, 0:3] - xi[:-2, 0:3]) / (2 * h)
        np.testing.assert_allclose(v_fd, xi[1:-1, 3:6], atol=1e-4)
        a_fd = (xi[2:, 3:6] - xi[:-2, 3:6]) / (2 * h)
        np.testing.assert_allclose(a_fd, ai[1:-1], atol=1e-4)
        # the scale terms are real: s' R r alone is 0.03 x 8 m/s
        unscaled = _unscaled_velocity(x, slot)
        assert np.max(np.abs(xi[:, 3:6] - unscaled)) > 0.1
        # vertically: v_iz = v_Lz + s' r_z (0.03 x 2.5 m/s for the slot above the line)
        np.testing.assert_allclose(xi[:, 5], x[:, 5] + x[:, 17] * slot[2], atol=1e-12)


def _slots_with_height(model):
    """The line's follower slots (z = 0) and one above and behind it, so the s' r_z and
    s'' r_z terms are exercised."""
    return [*model.slots[1:], np.array([-5.0, 3.0, 2.5])]


def _unscaled_velocity(x, slot):
    """v_L + chi' e_z x R r: a rigid formation's follower velocity (s = 1, s' = 0)."""
    c, s = np.cos(x[:, 8]), np.sin(x[:, 8])
    rx, ry = c * slot[0] - s * slot[1], s * slot[0] + c * slot[1]
    return x[:, 3:6] + x[:, 11:12] * np.column_stack((-ry, rx, 0.0 * rx))


def test_scaled_follower_flies_its_own_dynamics(model, flight):
    """The derived state and controls in the follower's own vehicle model reproduce
    central differences of the derived state in all 12 rows (step 0.01 s, 1e-4); the
    follower rate function is the time derivative."""
    t, x, u, xd, ud = flight
    h = t[1] - t[0]
    fr = model.follower_rate_fun.map(t.size)
    for slot in _slots_with_height(model):
        xi, _, _ = assert_flies_its_own_dynamics(model, t, x, u, slot)
        rate = np.asarray(fr(t[None, :], x.T, u.T, xd.T, ud.T, slot)).T
        fd = (xi[2:] - xi[:-2]) / (2 * h)
        np.testing.assert_allclose(fd, rate[1:-1], atol=1e-4)


def test_rigid_formation_has_no_scale_variables():
    """scale_min = 1: the heading frame's 16 states (the leader's 12, U1, U4 and their
    rates) and 4 controls; below 1 the scale's chain (4 states) and its snap."""
    rigid = build_model(_load(scale_min=1.0))
    scaled = build_model(_load())
    for m, nx, nu in ((rigid, 16, 4), (scaled, 20, 5)):
        ph = build_transformed(m, planning_mesh(m.scenario)).phases[0]
        assert (len(ph.states), len(ph.controls)) == (nx, nu)


def _path_rows(ph, name):
    """The symbolic rows of path constraint ``name`` at one node of the leader phase."""
    con = next(c for c in ph.path if c.name == name)
    x = Vars(casadi.SX.sym("x", len(ph.states)), ph.state_names)
    u = Vars(casadi.SX.sym("u", len(ph.controls)), ph.control_names)
    rows = casadi.vertcat(*con.fun(casadi.SX.sym("t"), x, u, None))
    return casadi.Function("rows", [x.vec, u.vec], [rows]), con


def test_stacked_followers_get_vertical_velocity_rows():
    """v_iz = v_Lz + s' r_iz: with a scale and slots at z = +-3 m the follower_velocity rows
    gain v_z of the lowest and highest slot, bounded like v_x, v_y; the row values are
    v_Lz + s' r_z, and the rigid formation has no v_z rows."""
    slots = [[-6.0, 4.0, 3.0], [-6.0, -4.0, -3.0], [-10.0, 0.0, 1.0]]
    kw = {"shape": "offsets", "offsets_m": tuple(map(tuple, slots))}
    x0 = np.array([10.0, 12.0, 5.0, 2.0, 2.0, 0.3, 0.0, 0.0, 0.8, 0.0, 0.0, 0.05,
                   0.0, 0.0, 0.0, 0.0, 0.8, -0.03, 0.01, 0.0])  # fmt: skip
    counts = {}
    for s_min in (1.0, 0.5):
        m = build_model(_load(scale_min=s_min, **kw))
        ph = build_transformed(m, planning_mesh(m.scenario)).phases[0]
        fun, con = _path_rows(ph, "follower_velocity")
        counts[s_min] = fun.size1_out(0)
        bound = m.scenario.limits.velocity_mps * (1.0 - m.scenario.solver.bound_margin)
        np.testing.assert_allclose(con.upper, bound)
        np.testing.assert_allclose(con.lower, -bound)
    # the hull in (x, y): all three followers (6 rows); the scale adds z = +3 and -3 (in
    # follower order)
    assert counts == {1.0: 6, 0.5: 8}
    x0[12] = m.params.hover_thrust_N
    u0 = np.zeros(5)
    vz = np.asarray(fun(x0, u0)).ravel()[-2:]
    np.testing.assert_allclose(vz, x0[5] + x0[17] * np.array([3.0, -3.0]), atol=1e-12)
    # the derived follower's v_z against a central difference of its z_i = z_L + s r_z
    xi = np.asarray(m.follower_fun(0.0, x0, u0, slots[0])[0]).ravel()
    h = 1e-6
    lay = m.layout
    xd = np.concatenate((np.asarray(m.rhs_fun(0.0, x0[:12], lay.controls(x0, u0))).ravel(),
                         lay.extra_rhs(x0, u0)))  # fmt: skip
    z = [x[2] + x[16] * slots[0][2] for x in (x0 + h * xd, x0 - h * xd)]
    assert xi[5] == pytest.approx((z[0] - z[1]) / (2 * h), abs=1e-7)
    assert xi[5] == pytest.approx(x0[5] + x0[17] * 3.0, abs=1e-12)


@pytest.mark.parametrize("value", [0, -1, 0.0, 1.5, 2])
def test_scale_min_out_of_range_gets_one_message_with_the_fix(value):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"formation": {"scale_min": value, "frame": "heading"}})
    assert str(err.value) == (
        f"formation.scale_min must be in (0, 1] (got {value}): the fraction of its size the "
        "formation may contract to; set e.g. 0.5 to let the formation contract to half its "
        "size, or 1 to keep it rigid"
    )


@pytest.mark.parametrize(
    ("key", "unit"),
    [
        ("max_scale_rate_per_s", "1/s"),
        ("max_scale_accel_per_s2", "1/s^2"),
        ("max_scale_jerk_per_s3", "1/s^3"),
    ],
)
def test_scale_bounds_must_be_positive_with_the_fix(key, unit):
    default = getattr(scenario_from_dict({}).formation, key)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"formation": {key: 0.0}})
    assert str(err.value) == (
        f"formation.{key} must be > 0 (got 0.0); set a positive bound, e.g. the default "
        f"{default:g} [{unit}]"
    )


def test_scale_keys_are_checked():
    with pytest.raises(ScenarioError, match="formation.scale_min = 0.5 needs formation.frame"):
        scenario_from_dict({"formation": {"scale_min": 0.5}})


# ---------------------------------------------------------------------- the gap
def _gate(scn):
    """Midpoint and free width of the gap between the scenario's two keep-outs."""
    a, b = scn.keepouts
    ca, cb = np.array([a.x_m, a.y_m]), np.array([b.x_m, b.y_m])
    u = (cb - ca) / np.linalg.norm(cb - ca)
    rs = scn.limits.safety_distance_m
    edge_a, edge_b = ca + (a.radius_m + rs) * u, cb - (b.radius_m + rs) * u
    return 0.5 * (edge_a + edge_b), float(np.linalg.norm(edge_b - edge_a))


@pytest.fixture(scope="module")
def gap_plan():
    return gpmform.plan(_load())


def test_gap_plan_contracts_through_the_gap_and_verifies(gap_plan, tmp_path):
    p = gap_plan
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    mid, free = _gate(p.scenario)
    k = int(np.argmin(np.linalg.norm(p.states[0, :, 0:2] - mid, axis=1)))
    assert np.linalg.norm(p.states[0, k, 0:2] - mid) < 1.0  # the leader flies the gap
    width = np.ptp(p.model.slots[:, 1])  # the line's span across its heading, 16 m
    assert width > free  # the full formation does not fit
    # in the gap the followers span less than the free width: s < free / width
    assert p.scale[k] < free / width < 1.0
    assert p.scale[0] == pytest.approx(1.0, abs=1e-9)
    assert p.scale[-1] == pytest.approx(1.0, abs=1e-9)
    assert p.summary["min_scale"] == pytest.approx(float(p.scale.min()))
    # the verification measured the followers against the scaled slots: against the full
    # slots they are metres off
    rigid = p.model.formation_error(p.states)
    assert np.abs(rigid).max() > 4.0 and p.summary["max_formation_error_m"] < 1e-6
    # the plan folder keeps s(t); a folder without it reads as a rigid formation
    p.write(tmp_path / "gap")
    back = read_plan(tmp_path / "gap")
    np.testing.assert_array_equal(back.scale, p.scale)


def test_a_scaled_plan_is_not_replanned(gap_plan):
    with pytest.raises(PlanningError, match=r"^replan: formation.scale_min = 0.4 ") as err:
        Replanner(gap_plan)
    assert "\n" not in str(err.value) and "formation.scale_min = 1" in str(err.value)


@pytest.mark.slow
def test_gap_joint_plan_follows_the_scale():
    p = gpmform.plan(_load(), formulation="joint")
    assert p.status == "verified"
    assert p.summary["min_scale"] < 0.5 and p.scale[-1] == pytest.approx(1.0, abs=1e-9)


def test_rigid_formation_is_rejected_before_solving():
    with pytest.raises(PlanningError, match=r"^formation.scale_min = 1: the gap") as err:
        gpmform.plan(_load(scale_min=1.0))
    assert "\n" not in str(err.value)


def test_cli_rejects_the_rigid_gap_formation_with_exit_2(tmp_path):
    f = tmp_path / "gap.toml"
    f.write_text(GAP.read_text().replace("scale_min = 0.4", "scale_min = 1.0"))
    r = subprocess.run(
        [sys.executable, "-m", "gpmform.cli", "plan", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("gpmform: error")]
    assert len(errors) == 1 and "formation.scale_min" in errors[0]
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()


def _check_cli(tmp_path, text):
    f = tmp_path / "gap.toml"
    f.write_text(text)
    r = subprocess.run(
        [sys.executable, "-m", "gpmform.cli", "scenario", "check", str(f)],
        capture_output=True,
        text=True,
    )
    return r, [line for line in r.stderr.splitlines() if line.startswith("gpmform: error")]


@pytest.mark.parametrize(
    ("key", "given", "slow"),
    [("max_scale_rate_per_s", "0.1", "1e-9"), ("max_scale_accel_per_s2", "0.05", "1e-3")],
)
def test_gap_check_knows_how_far_the_scale_can_move(tmp_path, key, given, slow):
    """In T = 34 s the scale moves out and back at most rate T/2 or accel T^2/16: a scale
    too slow to contract is rejected (exit 2, one line naming the key and its fix), and the
    value the message suggests passes the check."""
    base = GAP.read_text()
    assert f"{key} = {given}\n" in base
    r, errors = _check_cli(tmp_path, base.replace(f"{key} = {given}", f"{key} = {slow}"))
    assert r.returncode == 2 and len(errors) == 1, r.stderr
    assert errors[0].startswith(f"gpmform: error: formation.{key} = ")
    assert "Traceback" not in r.stderr
    fix = float(errors[0].split(f"set formation.{key} above ")[1].split()[0])
    precheck(build_model(_load(**{key: fix})))  # the suggested bound opens the gap
    with pytest.raises(PlanningError, match=f"^formation.{key}"):
        precheck(build_model(_load(**{key: 0.9 * fix})))


def test_reachable_scale_is_the_out_and_back_excursion():
    """T = 34 s: rate T/2 and accel T^2/16 against the hand-computed values."""
    assert reachable_scale_min(build_model(_load())) == (0.4, "formation.scale_min")
    s, key = reachable_scale_min(build_model(_load(max_scale_rate_per_s=0.01)))
    assert key == "formation.max_scale_rate_per_s" and s == pytest.approx(1 - 0.17, abs=1e-12)
    s, key = reachable_scale_min(build_model(_load(max_scale_accel_per_s2=1e-3)))
    assert key == "formation.max_scale_accel_per_s2"
    assert s == pytest.approx(1 - 1e-3 * 34**2 / 16, abs=1e-12)
    assert reachable_scale_min(build_model(_load(scale_min=1.0))) == (1.0, "formation.scale_min")


def test_gap_check_claims_only_what_cannot_be_flown():
    """A wider gap, or a flight long enough to go around the wall, is not rejected."""
    rigid = _load(scale_min=1.0)
    assert gap_blocked(build_model(rigid), 1.0) is not None
    wide = replace(rigid, formation=replace(rigid.formation, spacing_m=3.0))
    assert gap_blocked(build_model(wide), 1.0) is None  # 6 m across, the gap is 9.2 m
    slow = replace(rigid, mission=replace(rigid.mission, duration_s=120.0))
    assert gap_blocked(build_model(slow), 1.0) is None  # the ellipse reaches around
    precheck(build_model(_load()))  # contracting to 0.4 opens it
