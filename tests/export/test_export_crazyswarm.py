"""Crazyswarm polynomials read back as uav_trajectory does and evaluated with numpy."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from gpmform.export import ExportError, export
from gpmform.export.crazyswarm import _septic, header


def _load(path):
    """As Crazyswarm's uav_trajectory.Trajectory.loadcsv: skip the header, 33 columns."""
    with open(path, encoding="utf-8") as fh:
        head = fh.readline().strip()
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(33), ndmin=2)
    return head, data


def _evaluate(data, t, order=0):
    """Position (N, 3) and yaw (N,) of the pieces at times t (trajectory starts at t=0)."""
    starts = np.concatenate(([0.0], np.cumsum(data[:, 0])))
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(data) - 1)
    out = np.empty((t.size, 4))
    for p in np.unique(k):
        sel = k == p
        for d in range(4):
            poly = Polynomial(data[p, 1 + 8 * d : 9 + 8 * d]).deriv(order)
            out[sel, d] = poly(t[sel] - starts[p])
    return out


@pytest.fixture(scope="module")
def exported(tiny_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("cs") / "crazyswarm"
    return export(tiny_plan, "crazyswarm", out)


def test_septic_reproduces_a_degree_7_polynomial():
    rng = np.random.default_rng(3)
    c = rng.normal(size=8)
    poly = Polynomial(c)
    T = 1.7
    d0 = np.array([[poly.deriv(k)(0.0)] for k in range(4)])[None]
    d1 = np.array([[poly.deriv(k)(T)] for k in range(4)])[None]
    got = _septic(np.array([T]), d0, d1)[0, 0]
    np.testing.assert_allclose(got, c, rtol=1e-9, atol=1e-9)


def test_every_vehicle_within_the_stated_deviation(tiny_plan, exported):
    csvs = exported.files[: tiny_plan.n_vehicles]  # the whole trajectories first
    t = np.linspace(tiny_plan.t[0], tiny_plan.t[-1], 4 * tiny_plan.t.size)
    for i, (name, f) in enumerate(zip(tiny_plan.vehicle_names, csvs, strict=True)):
        head, data = _load(f)
        assert head == header()
        assert f.name == f"{name}.csv"
        np.testing.assert_allclose(data[:, 0].sum(), tiny_plan.t[-1], atol=1e-9)
        got = _evaluate(data, tiny_plan.t)
        dev = np.linalg.norm(got[:, 0:3] - tiny_plan.states[i, :, 0:3], axis=1).max()
        stated = exported.metrics[name]["max_position_deviation_m"]
        assert dev <= stated + 1e-9 <= 0.005 + 1e-9
        # between samples against the leader's own polynomials (followers: minus offsets)
        x, _ = tiny_plan.phase.interpolate(t)
        ref = x[:, 0:3] - tiny_plan.offsets[i]
        dense = np.linalg.norm(_evaluate(data, t)[:, 0:3] - ref, axis=1).max()
        assert dense <= 0.01
        yaw = _evaluate(data, tiny_plan.t)[:, 3]
        assert np.max(np.abs(yaw - np.unwrap(tiny_plan.states[i, :, 8]))) <= 0.005 + 1e-9


def test_pieces_join_continuously_to_the_jerk(exported):
    _, data = _load(exported.files[1])
    assert len(data) > 2
    for p in range(len(data) - 1):
        for d in range(4):
            left = Polynomial(data[p, 1 + 8 * d : 9 + 8 * d])
            right = Polynomial(data[p + 1, 1 + 8 * d : 9 + 8 * d])
            for order in range(4):
                a = left.deriv(order)(data[p, 0])
                b = right.deriv(order)(0.0)
                assert abs(a - b) <= 1e-6 * max(1.0, abs(a)), (p, d, order, a, b)


def test_a_tighter_tolerance_takes_more_pieces(tiny_plan, tmp_path, exported):
    tight = export(tiny_plan, "crazyswarm", tmp_path / "cs", tolerance_m=0.001)
    name = tiny_plan.vehicle_names[0]
    assert tight.metrics[name]["max_position_deviation_m"] <= 0.001
    assert tight.metrics[name]["pieces"] > exported.metrics[name]["pieces"]


def test_refuses_a_folder_with_other_files(tiny_plan, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="other files"):
        export(tiny_plan, "crazyswarm", tmp_path)
    with pytest.raises(ExportError, match="--tolerance"):
        export(tiny_plan, "crazyswarm", tmp_path / "new", tolerance_m=-1.0)
