"""The power model against hand-computed momentum theory (closed forms and an independent
SciPy root-solve of Glauert's inflow equation), each within 1e-9 relative."""

from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from gpmform.vehicle import VehicleParams, aero_forces, induced_velocity, power_components
from gpmform.vehicle.power import profile_coefficient

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    P = VehicleParams()
RHO, A_R = P.air_density, P.rotor_area_m2 / 4.0
W = P.mass_kg * P.gravity
R_TIP = math.sqrt(A_R / math.pi)
REL = 1e-9


def glauert_root(t_rotor: float, v_perp: float, v_par: float) -> float:
    """Largest root of v = T / (2 rho A sqrt(V_par^2 + (V_perp + v)^2)), by brentq."""

    def f(v):
        return v * math.sqrt(v_par**2 + (v_perp + v) ** 2) - t_rotor / (2 * RHO * A_R)

    hi = 2.0 * math.sqrt(t_rotor / (2 * RHO * A_R)) + abs(v_perp)
    root = brentq(f, 1e-9, hi, xtol=1e-15, rtol=1e-15)
    above = np.linspace(root, hi, 2001)[1:]
    assert all(f(v) > 0 for v in above)  # the largest root
    return root


def u1_for_thrust(state: np.ndarray, wind: np.ndarray, thrust: float) -> float:
    """U1 with U1 + F_w(U1) = thrust, F_w the dynamics' wind lift (brentq)."""

    def f(u1):
        return u1 + float(aero_forces(state, [u1, 0, 0, 0], wind, P)["wind_lift"]) - thrust

    return brentq(f, 0.2 * thrust, 3.0 * thrust, xtol=1e-15, rtol=1e-15)


def reference(state, wind, thrust, u1):
    """kappa T v_i + T V_perp + c0 w^3 (1 + K mu^2) summed over four equal rotors."""
    ez = np.array([math.sin(state[7]), 0.0, math.cos(state[7])])  # roll = yaw = 0
    v_rel = state[3:6] - wind
    v_perp = float(v_rel @ ez)
    v_par = float(np.linalg.norm(np.cross(v_rel, ez)))
    t_r = thrust / 4.0
    v_i = glauert_root(t_r, v_perp, v_par)
    omega = math.sqrt(u1 / (4 * P.k_thrust))
    mu = v_par / (omega * R_TIP)
    profile = 4 * profile_coefficient(P) * omega**3 * (1 + P.profile_power_K * mu**2)
    induced = 4 * P.induced_power_factor * t_r * v_i
    return induced, profile, thrust * v_perp


def test_hover_matches_ideal_power_over_figure_of_merit():
    pc = power_components(np.zeros(12), [W, 0, 0, 0], np.zeros(3), P)
    ideal = W**1.5 / math.sqrt(2 * RHO * P.rotor_area_m2)  # 49.92 W
    assert ideal == pytest.approx(49.92, abs=0.01)
    assert float(pc["shaft"]) == pytest.approx(ideal / P.figure_of_merit, rel=REL)
    assert float(pc["induced"]) == pytest.approx(P.induced_power_factor * ideal, rel=REL)
    assert float(pc["electrical"]) == pytest.approx(
        ideal / P.figure_of_merit / P.drivetrain_efficiency, rel=REL
    )


def test_consistent_coefficients_reproduce_k_d_shaft_power():
    q = VehicleParams(k_torque=4.0e-7)  # implied FM 0.84: kappa FM < 1
    assert q.power_reading == "coefficients"
    omega = math.sqrt(W / (4 * q.k_thrust))
    pc = power_components(np.zeros(12), [W, 0, 0, 0], np.zeros(3), q)
    assert float(pc["shaft"]) == pytest.approx(4 * q.k_torque * omega**3, rel=REL)


@pytest.mark.parametrize("v_c", [1.0, 3.0])
def test_steady_climb_closed_form(v_c):
    state = np.zeros(12)
    state[5] = v_c
    u1 = u1_for_thrust(state, np.zeros(3), W)
    pc = power_components(state, [u1, 0, 0, 0], np.zeros(3), P)
    v_h = math.sqrt(W / (2 * RHO * P.rotor_area_m2))
    v_i = -v_c / 2 + math.sqrt((v_c / 2) ** 2 + v_h**2)  # Leishman eq. 2.110
    assert float(pc["induced"]) == pytest.approx(P.induced_power_factor * W * v_i, rel=REL)
    assert float(pc["climb"]) == pytest.approx(W * v_c, rel=REL)
    omega = math.sqrt(u1 / (4 * P.k_thrust))
    shaft = P.induced_power_factor * W * v_i + W * v_c + 4 * profile_coefficient(P) * omega**3
    assert float(pc["shaft"]) == pytest.approx(shaft, rel=REL)


@pytest.mark.parametrize("speed", [4.0, 10.0])
@pytest.mark.parametrize("wind_along", [0.0, -3.3, 3.3])  # still, head wind, tail wind
def test_edgewise_forward_flight(speed, wind_along):
    """Level flight along +x at ground speed ``speed``, nose down by the trim tilt."""
    wind = np.array([wind_along, 0.0, 0.0])
    air = speed - wind_along
    drag = 0.5 * RHO * P.body_area_m2 * P.drag_coeff * math.sqrt(air**2 + 1e-4) * air
    tilt = math.atan2(drag, W)
    thrust = math.hypot(W, drag)
    state = np.zeros(12)
    state[3], state[7] = speed, tilt
    u1 = u1_for_thrust(state, wind, thrust)
    pc = power_components(state, [u1, 0, 0, 0], wind, P)
    induced, profile, axial = reference(state, wind, thrust, u1)
    assert float(pc["induced"]) == pytest.approx(induced, rel=REL)
    assert float(pc["profile"]) == pytest.approx(profile, rel=REL)
    assert float(pc["shaft"]) == pytest.approx(induced + profile + axial, rel=REL)
    # steady level trim: T V_perp is all parasitic power D V_air
    assert float(pc["parasitic"]) == pytest.approx(drag * air, rel=REL)
    assert abs(float(pc["acceleration"])) < 1e-9 * float(pc["shaft"])


def test_head_wind_costs_more_than_tail_wind():
    def shaft(wind_along):
        wind = np.array([wind_along, 0.0, 0.0])
        state = np.zeros(12)
        state[3] = 5.0
        air = 5.0 - wind_along
        drag = 0.5 * RHO * P.body_area_m2 * P.drag_coeff * math.sqrt(air**2 + 1e-4) * air
        state[7] = math.atan2(drag, W)
        u1 = u1_for_thrust(state, wind, math.hypot(W, drag))
        return float(power_components(state, [u1, 0, 0, 0], wind, P)["shaft"])

    assert shaft(-3.3) > shaft(0.0) > shaft(3.3)


@pytest.mark.parametrize("a", [-1.9, -1.0, -0.3, 0.0, 0.5, 3.0])
@pytest.mark.parametrize("b", [0.0, 0.2, 1.0, 3.0])
def test_newton_converges_to_the_largest_root(a, b):
    t_r = W / 4
    v_h = math.sqrt(t_r / (2 * RHO * A_R))
    got = float(induced_velocity(t_r, a * v_h, (b * v_h) ** 2, A_R, RHO))
    # 1e-10: the smooth |T| (POWER_THRUST_SMOOTH_N) moves v_h by 2e-11 relative
    assert got == pytest.approx(glauert_root(t_r, a * v_h, b * v_h), rel=1e-10)


def test_casadi_and_numpy_agree_and_are_smooth():
    x, u, w = ca.SX.sym("x", 12), ca.SX.sym("u", 4), ca.SX.sym("w", 3)
    pe = power_components(x, u, w, P)["electrical"]
    f = ca.Function("p", [x, u, w], [pe, ca.gradient(pe, ca.vertcat(x, u))])
    rng = np.random.default_rng(3)
    for _ in range(5):
        xs = rng.normal(scale=[0, 0, 0, 3, 3, 1, 0.3, 0.3, 1, 0, 0, 0])
        us = np.array([W * rng.uniform(0.8, 1.2), 0.01, -0.01, 1e-4])
        ws = rng.normal(scale=3.0, size=3)
        val, grad = f(xs, us, ws)
        assert float(val) == pytest.approx(
            float(power_components(xs, us, ws, P)["electrical"]), rel=1e-12
        )
        assert np.all(np.isfinite(np.asarray(grad)))
    # finite at zero thrust and zero speed (smooth |T|)
    val, grad = f(np.zeros(12), np.zeros(4), np.zeros(3))
    assert np.isfinite(float(val)) and np.all(np.isfinite(np.asarray(grad)))


def test_inconsistent_coefficients_warn_naming_the_keys():
    import gpmform.vehicle.params as params_mod

    params_mod._WARNED.clear()
    with pytest.warns(UserWarning, match=r"vehicle\.k_thrust, k_torque and rotor_area_m2"):
        VehicleParams()
    assert VehicleParams().implied_figure_of_merit == pytest.approx(1.8975, abs=1e-4)
    with pytest.raises(ValueError, match="vehicle.figure_of_merit"):
        VehicleParams(figure_of_merit=0.95)


def test_the_rotor_data_warning_points_at_the_callers_line(tmp_path):
    """From Python the note names the user's line, not one of gpmform's."""
    import subprocess
    import sys

    script = tmp_path / "mine.py"
    script.write_text('import gpmform\n\ns = gpmform.load_scenario("seed")\n')
    r = subprocess.run(
        [sys.executable, "-W", "always", str(script)], capture_output=True, text=True
    )
    first = r.stderr.splitlines()[0]
    assert first.startswith(f"{script}:3: RotorDataWarning:"), r.stderr
