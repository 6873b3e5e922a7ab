"""Height profiles: the log law against its closed form, heights above the ground, profile
scaling of the seed's components (wind.profile)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from gpmform.wind import LogWind, ShearWind, wind_from_dict


def log_closed_form(h, v_ref, z0, z_ref, d):
    return v_ref * np.log((h - d) / z0) / math.log((z_ref - d) / z0)


def test_log_law_against_its_closed_form():
    # with eps = 1e-4 the floor moves zeta by at most eps^2 / (4 (zeta - z_min)) < 1e-8 m
    # for zeta >= 1.5 m, i.e. V by less than v_ref 1e-8 / (zeta ln(...)) ~ 1e-9 m/s
    v_ref, z0, z_ref, d = 3.0, 0.1, 10.0, 1.0
    w = LogWind(v_ref, z0_m=z0, z_ref_m=z_ref, displacement_m=d, smooth_m=1e-4, above="datum")
    h = np.linspace(2.5, 60.0, 50)
    p = np.stack([np.zeros_like(h), np.zeros_like(h), h])
    v = w.velocity_world(0.0, p)
    np.testing.assert_allclose(v[0], log_closed_form(h, v_ref, z0, z_ref, d), rtol=0, atol=1e-8)
    np.testing.assert_allclose(v[1:], 0.0, atol=1e-15)
    # the default floor (eps = 0.1 m): the deviation stays within its bound
    w = LogWind(v_ref, z0_m=z0, z_ref_m=z_ref, displacement_m=d, above="datum")
    zeta = h - d
    bound = v_ref * (0.1**2 / (4 * (zeta - 0.5))) / (zeta * math.log((z_ref - d) / z0))
    dev = np.abs(w.velocity_world(0.0, p)[0] - log_closed_form(h, v_ref, z0, z_ref, d))
    assert np.all(dev <= bound * 1.01)
    # the reference height gives the reference speed
    assert float(w.speed(z_ref)) == pytest.approx(v_ref, abs=1e-3)


def test_log_law_on_casadi_equals_numpy():
    w = LogWind(2.0, z0_m=0.03, z_ref_m=10.0, azimuth_deg=30.0)
    p = ca.SX.sym("p", 3)
    f = ca.Function("f", [p], [w.velocity_world(0.0, p)])
    pts = np.array([[0.0, 0.0, 0.3], [5.0, 1.0, 4.0], [9.0, -3.0, 25.0]]).T
    np.testing.assert_allclose(np.asarray(f(pts)), w.velocity_world(0.0, pts), rtol=1e-14)


def test_height_above_the_ground():
    def ground(x, y):
        return 0.02 * x + 0.5 * y * y / 100.0

    x, y, z = np.array([10.0, 200.0, -50.0]), np.array([0.0, 5.0, 10.0]), np.full(3, 9.0)
    h = z - ground(x, y)
    for cls, kw in ((LogWind, {"z0_m": 0.05}), (ShearWind, {"exponent": 0.2})):
        on = cls(3.0, above="ground", ground=ground, smooth_m=1e-4, **kw)
        flat = cls(3.0, above="datum", smooth_m=1e-4, **kw)
        expect = flat.velocity_world(0.0, np.stack([x, y, h]))
        np.testing.assert_allclose(on.velocity_world(0.0, np.stack([x, y, z])), expect, rtol=1e-14)
        p = ca.SX.sym("p", 3)
        f = ca.Function("f", [p], [on.velocity_world(0.0, p)])
        np.testing.assert_allclose(np.asarray(f(np.stack([x, y, z]))), expect, rtol=1e-13)


def test_shear_keeps_world_height_by_default():
    s = ShearWind(3.0, ground=lambda x, y: 100.0 + 0 * x)
    assert s.above == "datum"
    np.testing.assert_allclose(
        s.velocity_world(0.0, np.array([0.0, 0.0, 10.0]))[0], 3.0, rtol=1e-4
    )  # 10 m is the reference height above the datum, whatever the ground


def test_profile_scales_steady_gust_and_ramp_not_random():
    table = {
        "weights": {"steady": 0.5, "gust": 0.3, "random": 0.2},
        "steady": {"speed_mps": 3.0, "azimuth_deg": 90.0},
        "gust": {"v_max_mps": 4.0, "t_start_s": 0.0, "duration_s": 20.0},
        "random": {"v_max_mps": 2.0, "seed": 3},
        "profile": {"law": "log", "z0_m": 0.1, "z_ref_m": 10.0, "smooth_m": 1e-4},
    }
    plain = wind_from_dict({k: v for k, v in table.items() if k != "profile"})
    scaled = wind_from_dict(table, ground=lambda x, y: 1.0 + 0 * x)
    t, h = 7.0, np.array([2.0, 5.0, 31.0])
    p = np.stack([np.zeros(3), np.zeros(3), h + 1.0])  # 1 m ground
    f = np.log(h / 0.1) / math.log(10.0 / 0.1)
    got = scaled.velocity_world(np.full(3, t), p)
    rnd = 0.2 * plain.component("random").velocity_world(np.full(3, t), p)
    base = plain.velocity_world(np.full(3, t), p) - rnd
    np.testing.assert_allclose(got, f * base + rnd, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"log": {"v_ref_mps": 3.0, "z0_m": 0.0}}, "wind.log.z0_m must be > 0"),
        ({"log": {"v_ref_mps": 3.0, "z0_m": 2.0}}, "wind.log.z_min_m must be > z0_m"),
        ({"log": {"v_ref_mps": 3.0, "displacement_m": 9.99}}, "wind.log.z_ref_m must exceed"),
        ({"log": {"v_ref_mps": 3.0, "above": "sea"}}, "wind.log.above must be"),
        ({"shear": {"v_ref_mps": 3.0, "z_ref_m": -1}}, "wind.shear.z_ref_m must be > 0"),
        ({"steady": {"speed_mps": 1.0}, "profile": {"law": "cubic"}}, "wind.profile.law"),
        (
            {"steady": {"speed_mps": 1.0}, "profile": {"law": "log", "alpha": 1}},
            "wind.profile.alpha is not a parameter",
        ),
        (
            {"steady": {"speed_mps": 1.0}, "profile": {"law": "power", "apply_to": ["log"]}},
            "wind.profile.apply_to",
        ),
    ],
)
def test_profile_errors_name_the_key(table, needle):
    with pytest.raises(ValueError, match=needle):
        wind_from_dict(table)
