"""The data both renderers draw: decimation keeps every trace's extremes and its shape."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gpmform.report.prep import MAX_POINTS, decimate, decimate_indices, prepare


def _signals() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 350.0, 7001)
    spike = np.sin(t / 30.0)
    spike[3210] = 40.0  # one sample a pixel column could hide
    spike[5000] = -25.0
    return {
        "smooth": np.sin(t / 17.0) + 0.1 * t,
        "noise": rng.standard_normal(t.size),
        "spikes": spike,
        "step": np.where(t < 120.0, 0.0, 3.0),
        "constant": np.zeros(t.size),
    }


@pytest.mark.parametrize("name", list(_signals()))
def test_decimation_keeps_min_max_first_last_and_order(name):
    y = _signals()[name]
    idx = decimate_indices(y)
    assert idx.size <= MAX_POINTS
    assert np.all(np.diff(idx) > 0), "sample order kept"
    assert idx[0] == 0 and idx[-1] == y.size - 1
    assert y[idx].min() == y.min() and y[idx].max() == y.max()


def test_decimation_keeps_each_buckets_extremes():
    """Every run of 12 samples (7001 / 599 buckets) has its min and max within the points
    drawn around it: the drawn envelope is the data's at that resolution."""
    y = _signals()["noise"]
    idx = decimate_indices(y)
    bucket = (np.arange(y.size) * (MAX_POINTS // 2 - 1)) // y.size
    for b in range(bucket.max() + 1):
        members = np.flatnonzero(bucket == b)
        kept = np.intersect1d(idx, members)
        assert y[kept].min() == y[members].min() and y[kept].max() == y[members].max()


def test_constant_runs_shrink_to_their_ends_and_short_series_are_kept():
    y = _signals()["step"]
    idx = decimate_indices(y)
    assert y[idx].tolist() == [0.0, 0.0, 3.0, 3.0]
    short = np.array([1.0, 2.0, 2.0, 2.0, 5.0])
    assert decimate_indices(short).tolist() == [0, 1, 3, 4]
    assert decimate_indices(np.zeros(7001)).tolist() == [0, 7000]


def test_decimate_returns_the_samples_at_the_indices():
    t = np.linspace(0.0, 10.0, 5001)
    y = np.cos(t) ** 3
    s = decimate(t, y)
    idx = decimate_indices(y)
    np.testing.assert_array_equal(s.t, t[idx])
    np.testing.assert_array_equal(s.y, y[idx])


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, st.integers(2, 5000), elements=st.floats(-1e6, 1e6)),
    st.integers(4, 2000),
)
def test_decimation_keeps_extremes_for_any_series(y, max_points):
    idx = decimate_indices(y, max_points)
    assert idx.size <= max(max_points, 2) or y.size <= max_points
    assert idx[0] == 0 and idx[-1] == y.size - 1
    assert y[idx].min() == y.min() and y[idx].max() == y.max()


def test_prepare_is_idempotent_and_validates(plan_for_prep):
    d = prepare(plan_for_prep)
    assert prepare(d) is d
    assert len(d.positions) == 3 and len(d.positions[0]) == len(d.names)
    # each vehicle's z series keeps the plan's extremes, so axis ranges are unchanged
    for i, s in enumerate(d.positions[2]):
        z = plan_for_prep.states[i, :, 2]
        assert s.y.min() == z.min() and s.y.max() == z.max()
    np.testing.assert_allclose(
        d.formation_error_max, np.abs(plan_for_prep.formation_error[1:]).max(axis=(0, 1))
    )


@pytest.fixture(scope="module")
def plan_for_prep():
    from test_report_figures import make_plan

    return make_plan()
