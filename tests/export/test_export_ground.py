"""Every export of a plan with its own take-off and landing (tiny with ``mission.takeoff``
and ``mission.landing``), read the way its consumer reads it: the fake crazyflie_py with
the firmware's memory rules, rosbag2's Humble and Jazzy metadata rules with rosbags' reader,
QGroundControl's mission items converted back to the local frame, the setpoint table."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_export_crazyflie import MEMORY, PIECE, fly
from test_export_setpoints import _read_csv

from gpmform.export import export
from gpmform.world.site import Site

ORIGIN = (47.397742, 8.545594, 488.0)


def test_the_read_plan_knows_its_formation_flight(ground_plan):
    t_a, t_b = ground_plan.flight_span
    assert t_a == pytest.approx(5.0) and t_b == pytest.approx(65.0)
    assert (ground_plan.t[0], ground_plan.t[-1]) == (0.0, pytest.approx(70.0))


def test_crazyswarm_flies_from_the_floor_to_the_floor(ground_plan, tmp_path, monkeypatch):
    out = tmp_path / "cf"
    res = export(ground_plan, "crazyswarm", out)
    assert res.metrics["flight"]["lead_in_s"] == 0.0  # it starts at rest: no lead-in
    server, _ = fly(out, monkeypatch)
    for i, cf in enumerate(server.crazyflies):
        # no high-level take-off or go-to: the first upload starts where it stands
        assert [c[0] for c in cf.calls] == ["land"]
        for traj_id, offset, n, _ in cf.uploads:  # the firmware's memory
            assert (offset + n) * PIECE <= MEMORY and traj_id in (1, 2)
        begins = np.array([b for b, _ in cf.starts])
        lengths = np.array([sum(p.duration for p in pieces) for _, pieces in cf.starts])
        np.testing.assert_allclose(begins[1:], begins[:-1] + lengths[:-1], atol=1e-9)
        assert np.all(np.array([u[3] for u in cf.uploads]) <= begins)
        # on the plan's ground at both ends (within the fit's tolerance), its own floor
        np.testing.assert_allclose(
            cf.position(begins[0]), ground_plan.states[i, 0, 0:3], atol=0.005
        )
        end = begins[-1] + lengths[-1]
        np.testing.assert_allclose(cf.position(end), ground_plan.states[i, -1, 0:3], atol=0.005)
        np.testing.assert_allclose(cf.position(begins[0], order=1), 0.0, atol=1e-9)
        np.testing.assert_allclose(
            cf.initialPosition[0:2], ground_plan.states[i, 0, 0:2], atol=1e-6
        )
        # the closing land goes to the floor under it (4 cm above), after the flight
        kind, height, _, at = cf.calls[-1]
        x, y = ground_plan.states[i, -1, 0:2]
        floor = float(np.ravel(ground_plan.terrain.height(np.array([x]), np.array([y])))[0])
        assert at >= end and height == pytest.approx(floor + 0.04, abs=0.005)


def test_qgc_takes_off_and_lands_where_the_plan_does(ground_plan, tmp_path):
    site = Site(*ORIGIN)
    export(ground_plan, "qgc", tmp_path / "qgc", origin=",".join(map(str, ORIGIN)))
    t_a, _ = ground_plan.flight_span

    def local(lat, lon, alt):
        return np.asarray(site.to_local(lat, lon, alt), dtype=float).ravel()

    for i, name in enumerate(ground_plan.vehicle_names):
        doc = json.loads((tmp_path / "qgc" / f"{name}.plan").read_text())
        items = doc["mission"]["items"]
        assert items[0]["command"] == 22 and items[-1]["command"] == 21  # TAKEOFF ... LAND
        home = local(*doc["mission"]["plannedHomePosition"])
        np.testing.assert_allclose(home, ground_plan.states[i, 0, 0:3], atol=1e-6)
        start = [np.interp(t_a, ground_plan.t, ground_plan.states[i, :, j]) for j in range(3)]
        takeoff = local(*items[0]["params"][4:7])
        np.testing.assert_allclose(takeoff, start, atol=0.01)  # the curves' grid near t_a
        assert takeoff[2] - home[2] > 1.0  # a real take-off altitude above home
        land = local(*items[-1]["params"][4:7])
        np.testing.assert_allclose(land, ground_plan.states[i, -1, 0:3], atol=1e-6)


def test_rosbag2_opens_under_both_distributions_and_starts_on_the_ground(ground_plan, tmp_path):
    pytest.importorskip("rosbags", reason="rosbag2 export needs rosbags (gpmform[export])")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    from ruamel.yaml import YAML
    from test_export_rosbag2 import _metadata_problems

    out = tmp_path / "bag"
    export(ground_plan, "rosbag2", out)
    info = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert _metadata_problems(info, "humble") == [] and _metadata_problems(info, "jazzy") == []
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(out) as reader:
        poses = [
            (stamp, ts.deserialize_cdr(raw, conn.msgtype))
            for conn, stamp, raw in reader.messages()
            if conn.topic == "/leader/pose"
        ]
    assert poses[0][0] == 0 and poses[-1][0] == pytest.approx(70e9, abs=1)
    for (_, msg), k in ((poses[0], 0), (poses[-1], -1)):
        p = [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z]
        np.testing.assert_allclose(p, ground_plan.states[0, k, 0:3], atol=1e-9)


def test_setpoints_start_and_end_at_rest(ground_plan, tmp_path):
    export(ground_plan, "csv", tmp_path / "sp.csv", rate_hz=50, frame="ned", local_origin="start")
    header, names, data = _read_csv(tmp_path / "sp.csv")
    col = {c: j - 1 for j, c in enumerate(header)}  # data has no vehicle column
    for name in ground_plan.vehicle_names:
        rows = data[names == name]
        first, last = rows[0], rows[-1]
        assert first[col["timestamp_us"]] == 0
        assert last[col["timestamp_us"]] == pytest.approx(70e6, abs=1)
        for c in ("vx", "vy", "vz"):
            assert abs(first[col[c]]) < 1e-9 and abs(last[col[c]]) < 1e-9
        # NED from the vehicle's own home, the ground under where it stands: at its origin,
        # up by its height above that ground (the formation rests on its lowest vehicle)
        i = ground_plan.vehicle_names.index(name)
        x0, y0, z0 = ground_plan.states[i, 0, 0:3]
        above = z0 - float(
            np.ravel(ground_plan.terrain.height_exact(np.array([x0]), np.array([y0])))[0]
        )
        assert 0.0 <= above < 0.05
        np.testing.assert_allclose(
            [first[col[c]] for c in ("x", "y", "z")], [0.0, 0.0, -above], atol=1e-6
        )


def test_parquet_reads_the_same_ground_to_ground_table(ground_plan, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="parquet needs pyarrow (gpmform[export])")
    export(ground_plan, "parquet", tmp_path / "sp.parquet", rate_hz=10.0)
    table = pq.read_table(tmp_path / "sp.parquet").to_pydict()
    lead = [k for k, v in enumerate(table["vehicle"]) if v == "leader"]
    assert table["t"][lead[0]] == 0.0 and table["t"][lead[-1]] == pytest.approx(70.0)
    for c in ("vx", "vy", "vz"):
        assert abs(table[c][lead[0]]) < 1e-9 and abs(table[c][lead[-1]]) < 1e-9
    np.testing.assert_allclose(
        [table[c][lead[0]] for c in ("x", "y", "z")], ground_plan.states[0, 0, 0:3], atol=1e-9
    )
