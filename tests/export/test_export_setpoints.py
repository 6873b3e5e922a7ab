"""csv and parquet setpoints read back with numpy's and pyarrow's readers."""

from __future__ import annotations

import numpy as np
import pytest

from gpmform.export import ExportError, export
from gpmform.export.setpoints import COLUMNS


def _read_csv(path):
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    names = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0, dtype=str)
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(1, len(header)))
    return header, names, data


def test_csv_at_the_plan_rate_is_the_plan(tiny_plan, tmp_path):
    res = export(tiny_plan, "csv", tmp_path / "sp.csv")
    header, names, data = _read_csv(res.files[0])
    assert header == ["vehicle", *COLUMNS]
    m = tiny_plan.t.size
    assert data.shape == (tiny_plan.n_vehicles * m, len(COLUMNS))
    for i, name in enumerate(tiny_plan.vehicle_names):
        rows = data[names == name]
        np.testing.assert_allclose(rows[:, 0], tiny_plan.t, atol=1e-9)
        # %.10g text: 1e-8 m relative to positions of ~100 m
        np.testing.assert_allclose(rows[:, 1:4], tiny_plan.states[i, :, 0:3], atol=1e-6)
        np.testing.assert_allclose(rows[:, 4:7], tiny_plan.states[i, :, 3:6], atol=1e-8)
        np.testing.assert_allclose(rows[:, 10], tiny_plan.states[i, :, 8], atol=1e-9)
        np.testing.assert_allclose(rows[:, 12], tiny_plan.controls[i, :, 0], atol=1e-8)
        # acceleration against central differences of the planned velocity (O(h^2))
        fd = np.gradient(tiny_plan.states[i, :, 3:6], tiny_plan.t, axis=0)
        assert np.max(np.abs(rows[1:-1, 7:10] - fd[1:-1])) < 0.05


def test_csv_between_samples_follows_the_phase(tiny_plan, tmp_path):
    res = export(tiny_plan, "csv", tmp_path / "sp.csv", rate_hz=7.0)
    _, names, data = _read_csv(res.files[0])
    lead = data[names == tiny_plan.vehicle_names[0]]
    x, _ = tiny_plan.phase.interpolate(lead[:, 0])
    np.testing.assert_allclose(lead[:, 1:4], x[:, 0:3], atol=1e-6)
    # linear interpolation of the plan's 20 Hz samples is within (h^2 / 8) |a| of the truth
    for i, name in enumerate(tiny_plan.vehicle_names):
        rows = data[names == name]
        lin = np.stack(
            [np.interp(rows[:, 0], tiny_plan.t, tiny_plan.states[i, :, k]) for k in range(3)],
            axis=1,
        )
        assert np.max(np.abs(rows[:, 1:4] - lin)) < 5e-3


def test_ned_frame_swaps_axes_and_turns_yaw(tiny_plan, tmp_path):
    enu = _read_csv(export(tiny_plan, "csv", tmp_path / "e.csv").files[0])[2]
    ned = _read_csv(export(tiny_plan, "csv", tmp_path / "n.csv", frame="ned").files[0])[2]
    np.testing.assert_allclose(ned[:, 1], enu[:, 2], atol=1e-9)  # north = y
    np.testing.assert_allclose(ned[:, 2], enu[:, 1], atol=1e-9)  # east = x
    np.testing.assert_allclose(ned[:, 3], -enu[:, 3], atol=1e-9)  # down = -up
    np.testing.assert_allclose(ned[:, 9], -enu[:, 9], atol=1e-9)
    turn = np.angle(np.exp(1j * (ned[:, 10] - (np.pi / 2 - enu[:, 10]))))
    assert np.max(np.abs(turn)) < 1e-9
    np.testing.assert_allclose(ned[:, 11], -enu[:, 11], atol=1e-9)


def test_parquet_matches_the_csv(tiny_plan, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="parquet needs pyarrow (gpmform[export])")
    res = export(tiny_plan, "parquet", tmp_path / "sp.parquet", rate_hz=10.0)
    table = pq.read_table(res.files[0])
    assert table.column_names == ["vehicle", *COLUMNS]
    meta = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert meta["gpmform.frame"] == "ENU" and meta["gpmform.rate_hz"] == "10"
    _, names, data = _read_csv(export(tiny_plan, "csv", tmp_path / "sp.csv", rate_hz=10.0).files[0])
    assert table.column("vehicle").to_pylist() == names.tolist()
    for j, c in enumerate(COLUMNS):
        np.testing.assert_allclose(table.column(c).to_numpy(), data[:, j], rtol=1e-9, atol=1e-9)


def test_parquet_without_pyarrow_says_what_to_install(tiny_plan, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(ExportError, match=r"pip install 'gpmform\[export\]'"):
        export(tiny_plan, "parquet", tmp_path / "sp.parquet")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"rate_hz": 0.0}, "--rate"), ({"frame": "xyz"}, "--frame")],
)
def test_bad_options_are_one_line_errors(tiny_plan, tmp_path, kwargs, match):
    with pytest.raises(ExportError, match=match):
        export(tiny_plan, "csv", tmp_path / "sp.csv", **kwargs)


def test_timestamps_in_microseconds_and_each_vehicles_home(tiny_plan, tmp_path):
    """timestamp_us is the mission time in whole microseconds (PX4's TrajectorySetpoint);
    with local_origin="start" each vehicle's positions are from the ground under its own
    start, so its first sample is (0, 0, start height above that ground)."""
    plan_rows = _read_csv(export(tiny_plan, "csv", tmp_path / "p.csv", frame="ned").files[0])
    home = export(tiny_plan, "csv", tmp_path / "h.csv", frame="ned", local_origin="start")
    header, names, data = _read_csv(home.files[0])
    j = header.index("timestamp_us") - 1
    np.testing.assert_array_equal(data[:, j], np.round(data[:, 0] * 1e6))
    raw = (tmp_path / "h.csv").read_text().splitlines()[1].split(",")
    assert raw[-1].isdigit()  # written as an integer
    for i, name in enumerate(tiny_plan.vehicle_names):
        rows = data[names == name]
        x0, y0, z0 = tiny_plan.states[i, 0, 0:3]
        ground = float(
            np.asarray(tiny_plan.terrain.height_exact(np.array([x0]), np.array([y0])))[0]
        )
        # NED: north, east, down of the start from its home
        np.testing.assert_allclose(rows[0, 1:4], [0.0, 0.0, -(z0 - ground)], atol=1e-6)
        shift = plan_rows[2][plan_rows[1] == name][:, 1:4] - rows[:, 1:4]
        np.testing.assert_allclose(
            shift, np.broadcast_to([y0, x0, -ground], shift.shape), atol=1e-6
        )
    with pytest.raises(ExportError, match="--local-origin"):
        export(tiny_plan, "csv", tmp_path / "x.csv", local_origin="ekf")
