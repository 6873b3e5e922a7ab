"""The hybrid wind field, its weights and the [wind] table schema."""

import copy

import numpy as np
import pytest

from gpmform.wind import (
    SEED_WIND,
    GustWind,
    HybridWind,
    RampWind,
    RandomWind,
    SteadyWind,
    wind_from_dict,
)


def test_seed_wind_is_the_weighted_sum_of_its_parts():
    w = wind_from_dict(SEED_WIND)
    assert w.names == ("steady", "gust", "ramp", "random")
    assert w.weights == (0.3, 0.3, 0.2, 0.2)
    parts = [
        SteadyWind(3.3, azimuth_deg=45.0),
        GustWind(5.0, 120.0, 40.0, azimuth_deg=135.0),
        RampWind(4.0, 200.0, 260.0, azimuth_deg=90.0),
        RandomWind(4.1, seed=2024, n_modes=48, f_max_hz=0.2, azimuth_deg=45.0),
    ]
    t = np.linspace(0.0, 350.0, 57)
    p = np.zeros((3, t.size))
    ref = sum(a * c.velocity_world(t, p) for a, c in zip(w.weights, parts, strict=True))
    np.testing.assert_allclose(w.velocity_world(t, p), ref, rtol=1e-14, atol=1e-15)
    assert w.breakpoints() == (120.0, 160.0, 200.0, 260.0)


def test_seed_wind_is_not_mutated_and_list_weights_work():
    before = copy.deepcopy(SEED_WIND)
    d = copy.deepcopy(SEED_WIND)
    d["weights"] = [0.3, 0.3, 0.2, 0.2]
    w = wind_from_dict(d)
    assert w.weights == (0.3, 0.3, 0.2, 0.2)
    assert SEED_WIND == before


def test_single_component_needs_no_weights():
    w = wind_from_dict({"steady": {"speed_mps": 2.0}})
    np.testing.assert_allclose(w.velocity_world(0.0, np.zeros(3)), [2.0, 0.0, 0.0])


def test_zero_weight_components_add_no_breakpoints():
    w = HybridWind([SteadyWind(1.0), GustWind(5.0, 10.0, 5.0)], [1.0, 0.0])
    assert w.breakpoints() == ()


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ([0.5, 0.4], r"^wind\.weights must sum to 1 \(got 0\.9.*rescale"),
        ([1.2, -0.2], r"^wind\.weights\[1\] must be >= 0 \(got -0\.2\)$"),
        ([1.0], r"^wind\.weights must have one entry per component \(2\), got 1"),
        ([0.5, float("nan")], r"^wind\.weights\[1\] must be a finite number"),
    ],
)
def test_bad_weights_give_a_clear_error(weights, message):
    with pytest.raises(ValueError, match=message):
        HybridWind([SteadyWind(1.0), SteadyWind(2.0)], weights)


def test_weights_within_tolerance_are_accepted():
    w = HybridWind([SteadyWind(1.0), SteadyWind(2.0)], [0.5, 0.5 + 5e-10])
    # the weighted sum as given: 0.5 * 1 + (0.5 + 5e-10) * 2 m/s along x
    v = np.asarray(w.velocity_world(np.array([0.0, 30.0]), np.zeros((3, 2))))
    np.testing.assert_allclose(v, [[1.5 + 1e-9] * 2, [0.0] * 2, [0.0] * 2], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="sum to 1"):
        HybridWind([SteadyWind(1.0), SteadyWind(2.0)], [0.5, 0.5 + 5e-9])


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"weights": {"steady": 0.5, "gust": 0.5, "ramp": 0.2, "random": 0.2}},
         r"^wind\.weights must sum to 1"),
        ({"weights": {"steady": 0.5, "gust": 0.5}}, r"^wind\.weights\.ramp is missing"),
        ({"weights": [0.5, 0.5]}, r"^wind\.weights has 2 entries for 4 components"),
        ({"gusty": {}}, r"^wind\.gusty is not a wind component"),
        ({"gust": {"v_max_mps": 5.0, "t_start_s": 1.0}}, r"^wind\.gust\.duration_s is required$"),
        ({"gust": {"v_max_mps": 5.0, "t_start_s": 1.0, "duration_s": -3}},
         r"^wind\.gust\.duration_s must be > 0 \(got -3\)$"),
        ({"steady": {"speed_mps": 3.3, "azimuth": 45}},
         r"^wind\.steady\.azimuth is not a parameter of the steady component"),
        ({"ramp": {"v_max_mps": 4, "t_start_s": 10, "t_end_s": 5}},
         r"^wind\.ramp\.t_end_s must be >"),
        ({"random": {"v_max_mps": 4.1, "seed": -1}}, r"^wind\.random\.seed must be a non-negative"),
        ({"dryden": {"duration_s": 10.0}}, r"^wind\.dryden is simulation-only"),
    ],
)  # fmt: skip
def test_wind_table_errors_name_the_key(patch, message):
    d = copy.deepcopy(SEED_WIND)
    if "dryden" in patch:
        d["weights"]["dryden"] = 0.0
    d.update(patch)
    with pytest.raises(ValueError, match=message):
        wind_from_dict(d)


def test_dryden_allowed_for_simulation():
    d = copy.deepcopy(SEED_WIND)
    d["dryden"] = {"duration_s": 400.0, "seed": 1}
    d["weights"] = {"steady": 0.3, "gust": 0.3, "ramp": 0.2, "random": 0.1, "dryden": 0.1}
    w = wind_from_dict(d, simulation=True)
    assert w.names[-1] == "dryden"
    assert w.velocity_world(100.0, np.zeros(3)).shape == (3,)
