"""QGroundControl missions read by MAVSDK's own importer, not by rules written here.

``MissionRaw.import_qgroundcontrol_mission`` of the ``mavsdk`` package runs MAVSDK's C++
``MissionImport`` (src/mavsdk/plugins/mission_raw/mission_import.cpp). It needs a system,
which MAVSDK hands out once it has read an autopilot's HEARTBEAT: a heartbeat packed by
pymavlink is fed to a ``raw://`` connection (no socket, so no port to collide with another
test run), from a PX4 or an ArduPilot autopilot as the file's firmware. The importer's
rules: overall ``version`` 1, ``mission.version`` 2, ``geoFence`` and ``rallyPoints``
present at version 2, every item a ``SimpleItem`` with ``command``, ``autoContinue``,
``frame`` and a ``params`` array (a ``ComplexItem`` only as a version-5 survey); x and y
become degrees * 1e7 rounded (as given in MAV_FRAME_MISSION), params and z float32; for an
ArduPilot autopilot the planned home is inserted as item 0. It does not read ``fileType``.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from gpmform.export import export

mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK's importer: pip install -e '.[test]'")
mission_raw = pytest.importorskip("mavsdk.plugins.mission_raw")
mavlink2 = pytest.importorskip(
    "pymavlink.dialects.v20.common", reason="the faked heartbeat: pip install -e '.[test]'"
)

from test_export_qgc import ORIGIN, _to_enu  # noqa: E402

AUTOPILOTS = {
    "px4": (mavlink2.MAV_AUTOPILOT_PX4, mavsdk.Autopilot.PX4),
    "ardupilot": (mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, mavsdk.Autopilot.ARDUPILOT),
}
#: one letter per command, so the order of a mission is a string matched by a pattern
LETTERS = {
    mavlink2.MAV_CMD_NAV_TAKEOFF: "T",
    mavlink2.MAV_CMD_NAV_WAYPOINT: "W",
    mavlink2.MAV_CMD_DO_CHANGE_SPEED: "S",
    mavlink2.MAV_CMD_CONDITION_YAW: "Y",
    mavlink2.MAV_CMD_NAV_LAND: "L",
}
ORDER = {"px4": r"T(S?W)+L", "ardupilot": r"HT(YS?W)+L"}  # H: the home MAVSDK inserts
#: half of 1e-7 degree of latitude is 5.6 mm; a float32 altitude near 500 m is 3e-5 m
TOL_M = 0.01


@pytest.fixture(scope="module", params=sorted(AUTOPILOTS))
def vehicle(request):
    """(firmware, MissionRaw of a faked autopilot of that firmware)."""
    firmware = request.param
    sdk = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    )
    try:
        result = sdk.add_any_connection("raw://")
        if result != mavsdk.ConnectionResult.SUCCESS:
            pytest.skip(f"MAVSDK opened no raw connection: {result.name}")
        sdk.subscribe_raw_bytes_to_be_sent(lambda _data: None)  # its requests go nowhere
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        beat = mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, AUTOPILOTS[firmware][0], 0, 0,
                                    mavlink2.MAV_STATE_ACTIVE).pack(mav)  # fmt: skip
        sdk.pass_received_raw_bytes(beat)
        system = sdk.first_autopilot(5.0)
        if system is None:
            pytest.fail("MAVSDK found no autopilot in 5 s after its heartbeat")
        assert system.autopilot_type() == AUTOPILOTS[firmware][1]
        yield firmware, mission_raw.MissionRaw(system)
    finally:
        sdk.destroy()


@pytest.fixture(scope="module")
def imported(tiny_plan, vehicle, tmp_path_factory):
    """(firmware, [(the exported document, what MAVSDK imported from its file)])."""
    firmware, importer = vehicle
    out = tmp_path_factory.mktemp(f"qgc-{firmware}") / "qgc"
    res = export(tiny_plan, "qgc", out, origin=",".join(map(str, ORIGIN)), spacing_m=10.0,
                 firmware=firmware)  # fmt: skip
    assert [f.stem for f in res.files] == list(tiny_plan.vehicle_names)
    pairs = [(json.loads(f.read_text(encoding="utf-8")), importer.import_qgroundcontrol_mission(
        str(f))) for f in res.files]  # fmt: skip
    return firmware, pairs


def _f32(value) -> float:
    return float(np.float32(value))


def test_mavsdk_reads_every_item_as_written(imported):
    firmware, pairs = imported
    for doc, data in pairs:
        items = doc["mission"]["items"]
        got = data.mission_items
        home = 1 if firmware == "ardupilot" else 0  # ArduPilot's item 0 is its home
        assert len(got) == len(items) + home
        assert [it.seq for it in got] == list(range(len(got)))
        assert [it.current for it in got] == [int(k == home) for k in range(len(got))]
        assert {it.mission_type for it in got} == {mavlink2.MAV_MISSION_TYPE_MISSION}
        assert data.geofence_items == [] and data.rally_items == []
        for want, it in zip(items, got[home:], strict=True):
            p = want["params"]
            assert (it.command, it.frame, it.autocontinue) == (want["command"], want["frame"], 1)
            assert [it.param1, it.param2, it.param3, it.param4] == [_f32(v) for v in p[:4]]
            assert it.z == _f32(p[6])
            if it.frame == mavlink2.MAV_FRAME_MISSION:  # no position: x, y, z are zero
                assert (it.x, it.y, it.z) == (0, 0, 0.0)
            else:  # MISSION_ITEM_INT: degrees * 1e7, the nearest integer
                assert it.frame == mavlink2.MAV_FRAME_GLOBAL
                assert abs(it.x - p[4] * 1e7) <= 0.5 and abs(it.y - p[5] * 1e7) <= 0.5
        if home:
            h, lat_lon_alt = got[0], doc["mission"]["plannedHomePosition"]
            assert (h.command, h.frame) == (mavlink2.MAV_CMD_NAV_WAYPOINT,
                                            mavlink2.MAV_FRAME_GLOBAL_INT)  # fmt: skip
            assert abs(h.x - lat_lon_alt[0] * 1e7) <= 0.5
            assert abs(h.y - lat_lon_alt[1] * 1e7) <= 0.5
            assert h.z == _f32(lat_lon_alt[2])


def test_mavsdk_order_take_off_first_land_last(imported):
    firmware, pairs = imported
    for _, data in pairs:
        got = data.mission_items
        word = "".join(LETTERS[it.command] for it in got)
        if firmware == "ardupilot":
            word = "H" + word[1:]  # the home is a NAV_WAYPOINT (checked above)
        assert re.fullmatch(ORDER[firmware], word), word
        for k, it in enumerate(got):
            if it.command == mavlink2.MAV_CMD_CONDITION_YAW:  # to the next waypoint's yaw
                wp = next(x for x in got[k + 1 :] if x.command == mavlink2.MAV_CMD_NAV_WAYPOINT)
                assert it.param4 == 0  # absolute
                assert abs((it.param1 - wp.param4 + 180.0) % 360.0 - 180.0) < 1e-4


def test_mavsdk_positions_are_the_plans(tiny_plan, imported):
    """MAVSDK's integers and floats back to the plan's frame by the closed form: the
    take-off at the start, the waypoints on the path, its end, the LAND on the ground under
    the goal and (ArduPilot) the home on the ground under the start."""
    firmware, pairs = imported
    dt = tiny_plan.t[1] - tiny_plan.t[0]
    for i, (_, data) in enumerate(pairs):
        got = data.mission_items
        geo = [it for it in got if it.frame != mavlink2.MAV_FRAME_MISSION]
        enu = _to_enu(np.array([it.x for it in geo]) * 1e-7, np.array([it.y for it in geo]) * 1e-7,
                      np.array([it.z for it in geo], float), ORIGIN)  # fmt: skip
        cmd = np.array([it.command for it in geo])
        p = tiny_plan.states[i, :, 0:3]
        ground = np.asarray(tiny_plan.terrain.height_exact(p[[0, -1], 0], p[[0, -1], 1]), float)
        nav = enu[cmd == mavlink2.MAV_CMD_NAV_WAYPOINT]
        if firmware == "ardupilot":
            np.testing.assert_allclose(nav[0], [*p[0, :2], ground[0]], atol=TOL_M)
            nav = nav[1:]
        np.testing.assert_allclose(enu[cmd == mavlink2.MAV_CMD_NAV_TAKEOFF][0], p[0], atol=TOL_M)
        np.testing.assert_allclose(nav[-1], p[-1], atol=TOL_M)
        np.testing.assert_allclose(enu[-1], [*p[-1, :2], ground[1]], atol=TOL_M)
        near = np.min(np.linalg.norm(nav[:, None, :] - p[None], axis=2), axis=1)
        assert near.max() < 0.5 * 5.0 * dt + TOL_M  # on the path between its 20 Hz samples


def _broken(doc: dict, how: str) -> dict:
    doc = json.loads(json.dumps(doc))
    items = doc["mission"]["items"]
    if how == "an item without params":
        del items[1]["params"]
    elif how == "params not a list":
        items[1]["params"] = {"p1": 0}
    elif how == "an item of an unknown type":
        items[1]["type"] = "Waypoint"
    elif how == "a ComplexItem that is no survey":
        items[1] = {"type": "ComplexItem", "complexItemType": "CorridorScan", "version": 5}
    elif how == "overall version 2":
        doc["version"] = 2
    elif how == "mission version 3":
        doc["mission"]["version"] = 3
    elif how == "no geoFence":
        del doc["geoFence"]
    elif how == "rallyPoints version 1":
        doc["rallyPoints"]["version"] = 1
    elif how == "a home of two numbers":  # only read for an ArduPilot autopilot
        doc["mission"]["plannedHomePosition"] = doc["mission"]["plannedHomePosition"][:2]
    return doc


BREAKS = [
    "an item without params",
    "params not a list",
    "an item of an unknown type",
    "a ComplexItem that is no survey",
    "overall version 2",
    "mission version 3",
    "no geoFence",
    "rallyPoints version 1",
    "a home of two numbers",
]


@pytest.mark.parametrize("how", BREAKS)
def test_mavsdk_refuses_a_broken_copy(imported, vehicle, how):
    firmware, pairs = imported
    importer = vehicle[1]
    doc = pairs[0][0]
    # the export as it is passes the same path, so the refusal is the break's
    n = len(importer.import_qgroundcontrol_mission_from_string(json.dumps(doc)).mission_items)
    assert n == len(pairs[0][1].mission_items)
    if how == "a home of two numbers" and firmware == "px4":
        # for PX4 MAVSDK reads no planned home: it is never an item, so never refused
        data = importer.import_qgroundcontrol_mission_from_string(json.dumps(_broken(doc, how)))
        assert len(data.mission_items) == n == len(doc["mission"]["items"])
        return
    with pytest.raises(mission_raw.MissionRawError) as err:
        importer.import_qgroundcontrol_mission_from_string(json.dumps(_broken(doc, how)))
    assert err.value.result == mission_raw.MissionRawResult.FAILED_TO_PARSE_QGC_PLAN


def test_mavsdk_reads_a_mission_from_the_ground_to_the_ground(ground_plan, vehicle, tmp_path):
    """A plan with its own take-off and landing: TAKEOFF from where it stands (the home),
    LAND where its landing ends, as MAVSDK reads them."""
    firmware, importer = vehicle
    res = export(ground_plan, "qgc", tmp_path / "qgc", origin=",".join(map(str, ORIGIN)),
                 firmware=firmware)  # fmt: skip
    for i, f in enumerate(res.files):
        got = importer.import_qgroundcontrol_mission(str(f)).mission_items
        order = "".join(LETTERS.get(it.command, "?") for it in got)
        if firmware == "ardupilot":
            order = "H" + order[1:]
        assert re.fullmatch(ORDER[firmware], order), order
        land = got[-1]
        end = _to_enu(land.x * 1e-7, land.y * 1e-7, land.z, ORIGIN)
        np.testing.assert_allclose(end, ground_plan.states[i, -1, 0:3], atol=TOL_M)
