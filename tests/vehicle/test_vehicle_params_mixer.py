"""Parameter validation, the mixer and shaft power (hand values)."""

import math

import casadi as ca
import numpy as np
import pytest

from gpmform.vehicle import (
    VehicleParams,
    controls_from_rotor_speeds,
    rotor_speeds,
    shaft_power,
    shaft_power_from_controls,
)

P = VehicleParams()


def test_table1_defaults_and_hover_figures():
    assert (P.mass_kg, P.arm_m, P.k_thrust, P.k_torque) == (0.5, 0.075, 1.105e-5, 1.779e-7)
    assert (P.ixx, P.iyy, P.izz, P.air_density, P.rotor_area_m2) == (
        0.0219, 0.0219, 0.0366, 1.184, 0.02,
    )  # fmt: skip
    assert P.hover_thrust_N == pytest.approx(4.905)
    # hand: w = sqrt(4.905 / (4 * 1.105e-5)) = sqrt(110972.85...) = 333.13 rad/s
    assert P.hover_rotor_speed_radps == pytest.approx(333.1259, abs=1e-3)
    assert P.thrust_to_weight(12.03) == pytest.approx(2.4526, abs=1e-4)


def test_shaft_power_at_hover_hand_value():
    omega = rotor_speeds([P.hover_thrust_N, 0, 0, 0], P)
    w = math.sqrt(0.5 * 9.81 / (4 * 1.105e-5))
    p_hand = 4 * 1.779e-7 * w**3  # = 26.306 W
    assert p_hand == pytest.approx(26.31, abs=0.01)
    assert shaft_power(omega, P) == pytest.approx(p_hand, rel=1e-13)
    assert shaft_power_from_controls([P.hover_thrust_N, 0, 0, 0], P) == pytest.approx(
        p_hand, rel=1e-13
    )


def test_mixer_round_trip_to_1e12():
    rng = np.random.default_rng(0)
    for _ in range(50):
        omega = rng.uniform(150, 500, 4)
        u = controls_from_rotor_speeds(omega, P)
        np.testing.assert_allclose(rotor_speeds(u, P), omega, rtol=1e-12)
        np.testing.assert_allclose(controls_from_rotor_speeds(rotor_speeds(u, P), P), u,
                                   rtol=1e-12, atol=1e-12 * abs(u[0]))  # fmt: skip


def test_mixer_layout_against_cross_products():
    # independent reference: sum of r_i x (0, 0, T_i) plus reaction torques
    omega = np.array([300.0, 320.0, 340.0, 310.0])
    d = P.arm_m
    pos = np.array([[d, 0, 0], [0, d, 0], [-d, 0, 0], [0, -d, 0]])
    spin = np.array([+1, -1, +1, -1])  # +1 = counter-clockwise seen from above
    thrust = P.k_thrust * omega**2
    moment = sum(np.cross(pos[i], [0, 0, thrust[i]]) for i in range(4))
    moment = moment + sum(np.array([0, 0, -spin[i] * P.k_torque * omega[i] ** 2]) for i in
                          range(4))  # fmt: skip
    u = controls_from_rotor_speeds(omega, P)
    assert u[0] == pytest.approx(thrust.sum(), rel=1e-14)
    # U2 is the pitch (body y) moment, U3 the roll (body x) moment, U4 yaw
    np.testing.assert_allclose([u[3 - 1], u[2 - 1], u[4 - 1]], moment, rtol=1e-12, atol=1e-15)


def test_unreachable_control_raises():
    with pytest.raises(ValueError, match="not reachable"):
        rotor_speeds([1.0, 0.5, 0, 0], P)


def test_mixer_symbolic_matches_numeric():
    us = ca.SX.sym("u", 4)
    f = ca.Function("f", [us], [rotor_speeds(us, P), shaft_power_from_controls(us, P)])
    u = np.array([6.0, 0.03, -0.02, 0.004])
    w_sym, p_sym = f(u)
    np.testing.assert_allclose(np.asarray(w_sym).ravel(), rotor_speeds(u, P), rtol=1e-13)
    assert float(p_sym) == pytest.approx(shaft_power(rotor_speeds(u, P), P), rel=1e-13)


def test_from_dict_round_trip_and_defaults():
    assert VehicleParams.from_dict({}) == P
    assert VehicleParams.from_dict(P.to_dict()) == P
    q = VehicleParams.from_dict({"mass_kg": 1.4})
    assert q.mass_kg == 1.4 and q.hover_thrust_N == pytest.approx(1.4 * 9.81)


@pytest.mark.parametrize(
    ("d", "message"),
    [
        ({"mass_kg": -1}, r"^vehicle\.mass_kg must be > 0 \(got -1\)$"),
        ({"drag_coeff": -0.1}, r"^vehicle\.drag_coeff must be >= 0"),
        ({"arm_m": "long"}, r"^vehicle\.arm_m must be a number"),
        ({"ixx": True}, r"^vehicle\.ixx must be a number"),
        ({"gravity": float("nan")}, r"^vehicle\.gravity must be finite"),
        (
            {"masss_kg": 1.0},
            r"^vehicle\.masss_kg is not a vehicle parameter; did you mean vehicle\.mass_kg",
        ),
        ({"izz": 0.05}, r"^vehicle\.izz must be <= vehicle\.ixx \+ vehicle\.iyy"),
    ],
)
def test_from_dict_rejects_bad_values(d, message):
    with pytest.raises(ValueError, match=message):
        VehicleParams.from_dict(d)


def test_from_toml(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text("[vehicle]\nmass_kg = 0.6\nbody_area_m2 = 0.012\n")
    q = VehicleParams.from_toml(path)
    assert q.mass_kg == 0.6 and q.body_area_m2 == 0.012 and q.arm_m == 0.075
    flat = tmp_path / "flat.toml"
    flat.write_text("drag_coeff = 1.2\n")
    assert VehicleParams.from_toml(flat).drag_coeff == 1.2
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nrotor_area_m2 = 0\n")
    with pytest.raises(ValueError, match="vehicle.rotor_area_m2 must be > 0"):
        VehicleParams.from_toml(bad)
