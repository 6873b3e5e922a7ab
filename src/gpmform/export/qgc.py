"""QGroundControl ``.plan`` missions, one per vehicle, for PX4 and ArduPilot autopilots.

Each mission is a take-off at the vehicle's start, then ``NAV_WAYPOINT`` items at a chosen
spacing along its planned path (and at its end), each preceded by a ``DO_CHANGE_SPEED``
(ground speed) whenever the planned mean speed of the coming leg (its length over its
planned time) changes; a waypoint's yaw is the plan's heading there. Coordinates are
geodetic (WGS-84) from the plan's local frame: East, North and Up at the scenario's
``[site] origin``, or at ``--origin LAT,LON,ALT`` (which overrides it; needed when the
scenario has no site), converted by pyproj (:class:`gpmform.world.site.Site`). Altitudes
are absolute (``MAV_FRAME_GLOBAL``): ALT plus the height in the tangent plane, so the
plane's departure from the ellipsoid, d^2 / (2 R) at a distance d from the origin (0.2 m at
1.6 km), is kept. Headings are compass (NED) degrees, 90 - psi.

What a mission loses: time (the autopilot flies from waypoint to waypoint at the commanded
speeds, so the vehicles are not synchronised with one another or with the plan's clock),
the path between waypoints (straight legs; the largest distance of the plan's path from its
legs is reported), the accelerations, attitudes, thrust and the wind compensation.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gpmform._choices import QGC_FIRMWARES
from gpmform._files import write_text
from gpmform._limits import MAX_WAYPOINTS, SPACING_RANGE_M
from gpmform.world.site import Site

from .common import ExportError, ExportResult, check_finite, check_folder_out, staged_folder
from .curves import PlanCurves
from .frames import yaw_enu_to_ned

__all__ = [
    "DEFAULT_SPACING_M",
    "FIRMWARES",
    "MAX_WAYPOINTS",
    "SPACING_RANGE_M",
    "mission",
    "parse_origin",
    "waypoint_times",
    "write_qgc",
]

DEFAULT_SPACING_M = 20.0
#: A DO_CHANGE_SPEED is issued when the coming leg's speed differs by more than this [m/s].
SPEED_STEP_MPS = 0.05
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_CONDITION_YAW = 115
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_GENERIC = 0
#: ``--firmware``: the MAV_AUTOPILOT of the mission file (QGroundControl's firmwareType)
FIRMWARES = dict(zip(QGC_FIRMWARES, (12, 3), strict=True))  # PX4 12, ARDUPILOTMEGA 3
#: QGroundControl's AltMode for MAV_FRAME_GLOBAL items (QGroundControlQmlGlobal::AltMode:
#: Mixed 0, Relative 1, Absolute 2)
QGC_ALTITUDE_ABSOLUTE = 2


def parse_origin(text: str | None) -> tuple[float, float, float]:
    """``"LAT,LON,ALT"`` (degrees, degrees, metres) as a tuple; one-line error otherwise."""
    if text is None:
        raise ExportError(
            "--format qgc needs --origin LAT,LON,ALT: the geodetic position of the plan's "
            "world origin (degrees, degrees, metres above mean sea level), or a scenario "
            "with a [site] origin"
        )
    if isinstance(text, tuple | list):
        parts = list(text)
    else:
        parts = str(text).split(",")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except (TypeError, ValueError):
        raise ExportError(
            f"--origin {text!r}: give three numbers LAT,LON,ALT, e.g. 47.397742,8.545594,488"
        ) from None
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0 and np.isfinite(alt)):
        raise ExportError(
            f"--origin {text!r}: latitude must be in (-90, 90), longitude in [-180, 180], "
            "altitude finite"
        )
    return lat, lon, alt


def waypoint_times(t: np.ndarray, p: np.ndarray, spacing_m: float) -> np.ndarray:
    """Indices into ``t`` where the path ``p`` (N, 3) has gone another ``spacing_m`` along
    its length; the first and last samples included.

    Raises
    ------
    ExportError
        The path is longer than :data:`MAX_WAYPOINTS` spacings.
    """
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))))
    if s[-1] / spacing_m > MAX_WAYPOINTS:
        raise ExportError(
            f"--spacing {spacing_m:g} m gives {s[-1] / spacing_m:.3g} waypoints on a "
            f"{s[-1]:.6g} m path, above the limit of {MAX_WAYPOINTS}; use --spacing "
            f"{s[-1] / MAX_WAYPOINTS:.3g} or more"
        )
    marks = np.arange(spacing_m, s[-1], spacing_m)
    idx = np.searchsorted(s, marks)
    return np.unique(np.concatenate(([0], idx, [t.size - 1])))


def _leg_deviation(p: np.ndarray, idx: np.ndarray) -> float:
    """Largest distance of the path samples from the straight legs between waypoints."""
    worst = 0.0
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        seg = p[b] - p[a]
        q = p[a : b + 1] - p[a]
        n2 = float(seg @ seg)
        lam = np.clip(q @ seg / n2, 0.0, 1.0) if n2 > 0 else np.zeros(len(q))
        worst = max(worst, float(np.linalg.norm(q - lam[:, None] * seg, axis=1).max()))
    return worst


def _item(seq: int, command: int, frame: int, params: list) -> dict:
    out = {
        "autoContinue": True,
        "command": command,
        "doJumpId": seq,
        "frame": frame,
        "params": params,
        "type": "SimpleItem",
    }
    if frame == MAV_FRAME_GLOBAL:  # the altitude mode said, not left to QGC's guess
        out |= {"AMSLAltAboveTerrain": None, "Altitude": params[6],
                "AltitudeMode": QGC_ALTITUDE_ABSOLUTE}  # fmt: skip
    return out


def mission(
    t, p, yaw, idx, origin, *, ground=(0.0, 0.0), firmware: str = "px4", home=None, land=None
) -> tuple:
    """The ``.plan`` document of one vehicle and its numbers.

    ``ground``: the terrain height under the start and under the goal in the plan's frame
    [m]. The home is on the ground under the start, the take-off climbs to the start (its
    altitude the start's, not the home's), and a LAND at the goal ends the mission on the
    ground there; ``home`` and ``land`` (x, y, z) [m] put them elsewhere (a plan's own
    take-off and landing points). ``firmware`` "ardupilot": a CONDITION_YAW before each
    waypoint (ArduPilot keeps no waypoint yaw).
    """
    site = Site(*origin)
    lat, lon, alt = site.to_geodetic(p[idx])
    if home is None:
        home = (p[idx[0], 0], p[idx[0], 1], ground[0])
    if land is None:
        land = (p[idx[-1], 0], p[idx[-1], 1], ground[1])
    h_lat, h_lon, h_alt = site.to_geodetic(np.asarray(home, dtype=float))
    g_lat, g_lon, g_alt = site.to_geodetic(np.asarray(land, dtype=float))
    heading = np.degrees(yaw_enu_to_ned(yaw[idx]))
    legs = np.linalg.norm(np.diff(p[idx], axis=0), axis=1)
    speeds = legs / np.diff(t[idx])
    items = [
        _item(
            1,
            MAV_CMD_NAV_TAKEOFF,
            MAV_FRAME_GLOBAL,
            [0, 0, 0, float(heading[0]), float(lat[0]), float(lon[0]), float(alt[0])],
        )
    ]
    commanded = None
    for k in range(1, idx.size):
        v = float(speeds[k - 1])
        if firmware == "ardupilot":
            items.append(
                _item(
                    len(items) + 1,
                    MAV_CMD_CONDITION_YAW,
                    MAV_FRAME_MISSION,
                    [float(heading[k] % 360.0), 0, 0, 0, 0, 0, 0],
                )  # fmt: skip
            )
        if commanded is None or abs(v - commanded) > SPEED_STEP_MPS:
            items.append(
                _item(
                    len(items) + 1,
                    MAV_CMD_DO_CHANGE_SPEED,
                    MAV_FRAME_MISSION,
                    [1, round(v, 3), -1, 0, 0, 0, 0],
                )
            )
            commanded = v
        items.append(
            _item(
                len(items) + 1,
                MAV_CMD_NAV_WAYPOINT,
                MAV_FRAME_GLOBAL,
                [0, 0, 0, float(heading[k]), float(lat[k]), float(lon[k]), float(alt[k])],
            )
        )
    items.append(
        _item(
            len(items) + 1,
            MAV_CMD_NAV_LAND,
            MAV_FRAME_GLOBAL,
            [0, 0, 0, float(heading[-1]), float(g_lat), float(g_lon), float(g_alt)],
        )  # fmt: skip
    )
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": float(np.max(speeds)),
            "firmwareType": FIRMWARES[firmware],
            "globalPlanAltitudeMode": QGC_ALTITUDE_ABSOLUTE,
            "hoverSpeed": float(np.sum(legs) / (t[idx[-1]] - t[idx[0]])),
            "items": items,
            "plannedHomePosition": [float(h_lat), float(h_lon), float(h_alt)],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return doc, {
        "waypoints": int(idx.size),
        "speed_changes": sum(1 for it in items if it["command"] == MAV_CMD_DO_CHANGE_SPEED),
    }


def write_qgc(
    plan, out: Path, *, origin, spacing_m: float = DEFAULT_SPACING_M, firmware: str = "px4"
) -> ExportResult:
    site = plan.scenario.site
    origin = site.origin if origin is None and site is not None else parse_origin(origin)
    if firmware not in FIRMWARES:
        raise ExportError(f"--firmware must be one of {', '.join(FIRMWARES)} (got {firmware!r})")
    lo, hi = SPACING_RANGE_M
    try:
        ok = lo <= float(spacing_m) <= hi  # NaN fails too
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ExportError(f"--spacing must be in [{lo:g}, {hi:g}] m (got {spacing_m!r})")
    spacing_m = float(spacing_m)
    out = check_folder_out(out, "*.plan")
    curves = PlanCurves(plan)
    # the path on a grid fine enough for its length and its legs' deviation; a plan with
    # its own take-off and landing gives the firmware's TAKEOFF and LAND their points and
    # its formation flight the waypoints
    t = curves.grid(2.0 / (plan.t[1] - plan.t[0]))
    s = curves(t)
    check_finite(plan, "positions and headings", s.position, s.yaw)
    t_a, t_b = plan.flight_span
    fly = (t >= t_a - 1e-9) & (t <= t_b + 1e-9)
    docs, metrics = {}, {}
    for i, name in enumerate(plan.vehicle_names):
        p = s.position[i][fly]
        idx = waypoint_times(t[fly], p, spacing_m)
        ends = p[[idx[0], idx[-1]]]
        ground = np.asarray(plan.terrain.height_exact(ends[:, 0], ends[:, 1]), float).ravel()
        home = s.position[i][0] if t_a > t[0] else None
        land = s.position[i][-1] if t_b < t[-1] else None
        doc, info = mission(t[fly], p, s.yaw[i][fly], idx, origin, ground=tuple(ground),
                            firmware=firmware, home=home, land=land)  # fmt: skip
        info["max_leg_deviation_m"] = _leg_deviation(p, idx)
        docs[name], metrics[name] = doc, info
    with staged_folder(out) as stage:
        for name, doc in docs.items():
            write_text(stage / f"{name}.plan", json.dumps(doc, indent=2) + "\n")
    files = [out / f"{name}.plan" for name in docs]
    worst = max(m["max_leg_deviation_m"] for m in metrics.values())
    notes = [
        f"geodetic (WGS-84) from the tangent plane at origin {origin[0]:.7f}, "
        f"{origin[1]:.7f}, {origin[2]:g} m (ENU of the plan = East, North, Up there); "
        f"absolute altitudes; headings in compass (NED) degrees; firmware {firmware}: home on "
        "the ground under the start, take-off to the start, LAND at the goal"
        + ("; a CONDITION_YAW before each waypoint" if firmware == "ardupilot" else ""),
        f"waypoints every {spacing_m:g} m; the planned path leaves the straight legs by "
        f"up to {worst:.3g} m",
        "lost: the plan's clock (no synchronisation between vehicles), the path between "
        "waypoints, accelerations, attitude, thrust and wind compensation",
    ]
    return ExportResult("qgc", files, notes, metrics)
