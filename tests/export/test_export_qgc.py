"""QGroundControl missions read back as JSON; geodetic positions converted back by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gpmform.export import ExportError, export
from gpmform.world.site import Site

ORIGIN = (47.397742, 8.545594, 488.0)
WGS84_A = 6378137.0  # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  # flattening
_E2 = WGS84_F * (2.0 - WGS84_F)


def geodetic_to_ecef(lat_deg, lon_deg, h_m):
    """WGS-84 geodetic to ECEF, the closed form (the reference pyproj is checked against)."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return np.stack(
        (
            (n + h_m) * np.cos(lat) * np.cos(lon),
            (n + h_m) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _E2) + h_m) * np.sin(lat),
        ),
        axis=-1,
    )


def enu_to_geodetic(enu, origin):
    return Site(*origin).to_geodetic(enu)


def _to_enu(lat, lon, h, origin):
    """Geodetic -> ECEF (closed form) -> ENU about origin: the inverse written apart."""
    lat0, lon0, _ = np.radians(origin[:2]).tolist() + [origin[2]]
    d = geodetic_to_ecef(lat, lon, h) - geodetic_to_ecef(*origin)
    e = np.array([-np.sin(lon0), np.cos(lon0), 0.0])
    n = np.array([-np.sin(lat0) * np.cos(lon0), -np.sin(lat0) * np.sin(lon0), np.cos(lat0)])
    u = np.array([np.cos(lat0) * np.cos(lon0), np.cos(lat0) * np.sin(lon0), np.sin(lat0)])
    return np.stack((d @ e, d @ n, d @ u), axis=-1)


def test_site_frame_against_the_closed_form_both_ways():
    # pyproj's topocentric frame against geodetic -> ECEF -> ENU written here
    rng = np.random.default_rng(5)
    enu = rng.uniform(-3000.0, 3000.0, (50, 3))
    lat, lon, h = enu_to_geodetic(enu, ORIGIN)
    np.testing.assert_allclose(_to_enu(lat, lon, h, ORIGIN), enu, atol=1e-6)
    back = Site(*ORIGIN).to_local(lat, lon, h)
    np.testing.assert_allclose(back, enu, atol=1e-6)


def test_tangent_plane_against_closed_forms():
    # 1 km east of (0, 0) on the ellipsoid: the tangent line leaves the equator plane never
    lat, lon, h = enu_to_geodetic(np.array([1000.0, 0.0, 0.0]), (0.0, 0.0, 0.0))
    assert abs(lat) < 1e-12
    assert abs(lon - np.degrees(np.arctan2(1000.0, WGS84_A))) < 1e-12
    assert abs(h - (np.hypot(WGS84_A, 1000.0) - WGS84_A)) < 1e-6
    # straight up at the origin is only altitude
    lat, lon, h = enu_to_geodetic(np.array([0.0, 0.0, 50.0]), ORIGIN)
    assert abs(lat - ORIGIN[0]) < 1e-12 and abs(lon - ORIGIN[1]) < 1e-12
    assert abs(h - (ORIGIN[2] + 50.0)) < 1e-6


@pytest.fixture(scope="module")
def missions(tiny_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("qgc") / "qgc"
    res = export(tiny_plan, "qgc", out, origin=",".join(map(str, ORIGIN)), spacing_m=10.0)
    return res, [json.loads(f.read_text(encoding="utf-8")) for f in res.files]


def test_waypoints_are_on_the_plan(tiny_plan, missions):
    res, docs = missions
    assert len(docs) == tiny_plan.n_vehicles
    for i, doc in enumerate(docs):
        assert doc["fileType"] == "Plan" and doc["version"] == 1
        items = doc["mission"]["items"]
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
        assert items[0]["command"] == 22
        nav = [it for it in items if it["command"] in (16, 22)]
        geo = np.array([it["params"][4:7] for it in nav])
        enu = _to_enu(geo[:, 0], geo[:, 1], geo[:, 2], ORIGIN)
        # every waypoint is on the planned path (distance to the nearest 20 Hz sample)
        p = tiny_plan.states[i, :, 0:3]
        near = np.min(np.linalg.norm(enu[:, None, :] - p[None], axis=2), axis=1)
        assert near.max() < 0.5 * 5.0 * (tiny_plan.t[1] - tiny_plan.t[0]) + 1e-6
        np.testing.assert_allclose(enu[0], p[0], atol=1e-6)
        np.testing.assert_allclose(enu[-1], p[-1], atol=1e-6)
        gaps = np.linalg.norm(np.diff(enu, axis=0), axis=1)
        assert np.all(gaps[:-1] <= 10.0 + 0.3)
        # the home is on the ground under the start: the take-off climbs from there
        home = _to_enu(*doc["mission"]["plannedHomePosition"], ORIGIN)
        ground = float(np.asarray(tiny_plan.terrain.height_exact(p[:1, 0], p[:1, 1]))[0])
        np.testing.assert_allclose(home, [p[0, 0], p[0, 1], ground], atol=1e-6)


def test_speeds_keep_the_plan_duration(tiny_plan, missions):
    _, docs = missions
    for doc in docs:
        items = doc["mission"]["items"]
        speed, pos, total = None, None, 0.0
        for it in items:
            if it["command"] == 178:
                assert it["params"][0] == 1  # ground speed
                speed = it["params"][1]
            elif it["command"] == 21:  # the landing, after the plan's end
                continue
            else:
                here = _to_enu(*it["params"][4:7], ORIGIN)
                if pos is not None:
                    total += np.linalg.norm(here - pos) / speed
                pos = here
        # speeds rounded to 1 mm/s and changed in steps of 0.05 m/s
        assert abs(total - (tiny_plan.t[-1] - tiny_plan.t[0])) < 0.03 * tiny_plan.t[-1]


def test_headings_are_compass_degrees(tiny_plan, missions):
    _, docs = missions
    it = docs[0]["mission"]["items"][0]
    want = 90.0 - np.degrees(tiny_plan.states[0, 0, 8])
    assert abs((it["params"][3] - want + 180.0) % 360.0 - 180.0) < 1e-6


@pytest.mark.parametrize("origin", [None, "1,2", "95,0,0", "a,b,c"])
def test_origin_is_required_and_checked(tiny_plan, tmp_path, origin):
    with pytest.raises(ExportError, match="--origin"):
        export(tiny_plan, "qgc", tmp_path / "q", origin=origin)


def test_a_mission_takes_off_from_the_ground_and_lands(tiny_plan, missions):
    """PX4 firmware type, absolute altitudes said (QGC's AltMode 2), a take-off whose
    altitude is the start's, above the home by the start's height above the ground, and a
    LAND on the ground under the goal."""
    _, docs = missions
    for i, doc in enumerate(docs):
        m = doc["mission"]
        assert m["firmwareType"] == 12 and m["globalPlanAltitudeMode"] == 2
        items = m["items"]
        first, last = items[0], items[-1]
        p = tiny_plan.states[i, :, 0:3]
        ground = np.asarray(tiny_plan.terrain.height_exact(p[[0, -1], 0], p[[0, -1], 1]), float)
        climb = first["params"][6] - m["plannedHomePosition"][2]
        assert climb == pytest.approx(p[0, 2] - ground[0], abs=1e-6)
        assert last["command"] == 21
        np.testing.assert_allclose(_to_enu(*last["params"][4:7], ORIGIN), [*p[-1, :2], ground[1]],
                                   atol=1e-6)  # fmt: skip
        for it in items:
            if it["frame"] == 0:
                assert it["AltitudeMode"] == 2 and it["Altitude"] == it["params"][6]


def test_ardupilot_missions_carry_the_yaw_as_condition_yaw(tiny_plan, tmp_path):
    res = export(tiny_plan, "qgc", tmp_path / "ap", origin=",".join(map(str, ORIGIN)),
                 spacing_m=10.0, firmware="ardupilot")  # fmt: skip
    doc = json.loads(res.files[0].read_text(encoding="utf-8"))
    items = doc["mission"]["items"]
    assert doc["mission"]["firmwareType"] == 3
    for k, it in enumerate(items):
        if it["command"] == 16:  # every waypoint follows a CONDITION_YAW to its heading
            yaw = next(x for x in reversed(items[:k]) if x["command"] in (115, 16, 22))
            assert yaw["command"] == 115 and yaw["params"][3] == 0  # absolute
            assert abs((yaw["params"][0] - it["params"][3] + 180.0) % 360.0 - 180.0) < 1e-9
    with pytest.raises(ExportError, match="--firmware"):
        export(tiny_plan, "qgc", tmp_path / "x", origin=",".join(map(str, ORIGIN)), firmware="dji")
