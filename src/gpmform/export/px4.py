"""PX4 offboard: per-vehicle setpoints from each vehicle's home and a MAVSDK script that
streams them.

The folder holds ``NAME.csv`` per vehicle (the rows of :func:`~gpmform.export.setpoints.
setpoint_table` in NED from that vehicle's home, ``local_origin="start"``: the ground
under its start, where PX4's local origin is when it is armed there), ``vehicles.json``
(vehicle -> MAVLink connection URL, the rate, each home in the plan's frame) and
``stream.py``, a script for MAVSDK's Python package (``mavsdk`` >= 4, the native binding)
that flies all vehicles on one clock.

The script per vehicle: connect, wait for the autopilot and its local and home position,
read where it stands in its local frame (added to every row, so the rows are from the
vehicle's own home even when its estimator's origin is elsewhere), arm; a plan that
starts in the air first takes off with ``Action.takeoff`` to the first row's height; then
the first row at rest (zero velocity) is streamed for :data:`PRESTREAM_S` at
:data:`PRESTREAM_HZ` (PX4 accepts offboard only after setpoints at 2 Hz or more), offboard
starts, and every row goes out at its ``timestamp_us`` through
``Offboard.set_position_velocity_acceleration_ned``: position NED and yaw [deg], velocity
NED, acceleration NED. MAVSDK sends that message with the yaw rate ignored (its
``IGNORE_YAW_RATE`` type-mask bit), so the ``yaw_rate`` column is not streamed. At the end
the last point is held at rest for :data:`HOLD_S` and each vehicle lands with
``Action.land``; a plan with its own landing phase ends on the ground, and the script then
only disarms.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gpmform._files import write_text

from .common import ExportResult, check_folder_out, staged_folder
from .setpoints import csv_text, home_points, setpoint_table

__all__ = [
    "DEFAULT_RATE_HZ",
    "HOLD_S",
    "PRESTREAM_HZ",
    "PRESTREAM_S",
    "UDP_PORT_BASE",
    "stream_script",
    "write_px4",
]

#: Setpoint rate [Hz] of the px4 export without ``--rate``.
DEFAULT_RATE_HZ = 50.0
#: PX4 SITL instance i sends its offboard MAVLink link to UDP port 14540 + i
#: (``px4-rc.mavlink``: ``udp_offboard_port_remote``; instances above 9 share 14549).
UDP_PORT_BASE = 14540
#: How long [s] and how often [Hz] the first setpoint goes out before offboard starts:
#: PX4 refuses offboard until it has had setpoints at 2 Hz or more (a 1 s timeout).
PRESTREAM_S = 1.5
PRESTREAM_HZ = 20.0
#: How long [s] the last point is held before landing or disarming.
HOLD_S = 3.0

#: What a px4 export folder holds (an earlier one is replaced whole).
_MARKERS = ("*.csv", "stream.py", "vehicles.json")


def write_px4(plan, out: Path, *, rate_hz: float = DEFAULT_RATE_HZ) -> ExportResult:
    out = check_folder_out(out, _MARKERS)
    names, data = setpoint_table(plan, rate_hz, "ned", "start")
    vehicle_names = list(plan.vehicle_names)
    rows = np.asarray(names)
    own_takeoff = plan.flight_span[0] > float(plan.t[0])
    own_landing = plan.flight_span[1] < float(plan.t[-1])
    urls = {n: f"udpin://0.0.0.0:{UDP_PORT_BASE + i}" for i, n in enumerate(vehicle_names)}
    homes = home_points(plan)
    texts = {}
    for name in vehicle_names:
        mine = rows == name
        texts[f"{name}.csv"] = csv_text(plan, [name] * int(mine.sum()), data[mine])
    plan_name = str(getattr(plan.scenario, "name", "plan"))
    texts["stream.py"] = stream_script(plan_name, urls, own_takeoff, own_landing)
    doc = {
        "plan": plan_name,
        "rate_hz": float(rate_hz),
        "frame": "NED (x North, y East, z Down; yaw from North, clockwise) from each "
        "vehicle's home, the ground under its start",
        "vehicles": urls,
        "homes_enu_m": {n: [float(v) for v in homes[i]] for i, n in enumerate(vehicle_names)},
    }
    texts["vehicles.json"] = json.dumps(doc, indent=1) + "\n"
    with staged_folder(out) as stage:
        for rel, text in texts.items():
            write_text(stage / rel, text)
    t = plan.t
    duration = float(t[-1] - t[0])
    start = "on the ground (its own take-off)" if own_takeoff else "in the air"
    end = "on the ground (its own landing)" if own_landing else "in the air"
    notes = [
        f"frame NED from each vehicle's home (the ground under its start); {rate_hz:g} Hz; "
        "timestamp_us the mission time in µs; one NAME.csv per vehicle",
        f"stream.py (MAVSDK >= 4) flies all vehicles on one clock, {duration:.1f} s: the plan "
        f"starts {start} and ends {end}; "
        + ("it arms and streams from the ground" if own_takeoff else "Action.takeoff first")
        + ("; it disarms at the end" if own_landing else "; Action.land at the end"),
        "connections in vehicles.json (PX4 SITL instance i: udpin://0.0.0.0:"
        f"{UDP_PORT_BASE}+i); spawn vehicle i at its homes_enu_m",
        "lost: yaw rate (MAVSDK's offboard position call ignores it), thrust, attitude and "
        "moments (PX4's controllers make their own)",
    ]
    if len(vehicle_names) > 10:
        notes.append(
            f"{len(vehicle_names)} vehicles: PX4 SITL instances above 9 share UDP port 14549; "
            "give each its own port in vehicles.json"
        )
    metrics = {
        "rows_per_vehicle": int(data.shape[0] // len(vehicle_names)),
        "duration_s": duration,
        "own_takeoff": own_takeoff,
        "own_landing": own_landing,
    }
    return ExportResult("px4", [out / rel for rel in texts], notes, metrics)


def stream_script(
    plan_name: str, urls: dict[str, str], own_takeoff: bool, own_landing: bool
) -> str:
    """The MAVSDK script that flies the folder's CSVs: ``urls`` vehicle -> default
    connection; ``own_takeoff`` / ``own_landing``: the plan starts / ends at rest on the
    ground (its take-off and landing phases)."""
    vehicles = "".join(f"    {json.dumps(n)}: {json.dumps(u)},\n" for n, u in urls.items())
    doc = _DOC.replace("PLAN_NAME", repr(plan_name)).replace("N_VEHICLES", str(len(urls)))
    constants = (
        f"VEHICLES = {{\n{vehicles}}}\n"
        "#: the plan starts at rest on the ground (its take-off) / ends there (its landing)\n"
        f"OWN_TAKEOFF = {own_takeoff!r}\n"
        f"OWN_LANDING = {own_landing!r}\n"
        f"PRESTREAM_S = {PRESTREAM_S!r}\n"
        f"PRESTREAM_HZ = {PRESTREAM_HZ!r}\n"
        f"HOLD_S = {HOLD_S!r}\n"
    )
    return doc + _IMPORTS + constants + _BODY


_DOC = '''#!/usr/bin/env python3
"""Fly the gpmform plan PLAN_NAME on N_VEHICLES PX4 vehicles in offboard mode.

Written by `gpmform export --format px4` (see gpmform's docs/export.md). Needs MAVSDK's
Python package 4 or later, the native binding (pip install "mavsdk>=4"). Start one PX4 per
vehicle, each at its home (vehicles.json "homes_enu_m"; in PX4 SITL instance i sends to
udpin://0.0.0.0:14540+i), then run

    python3 stream.py                                     # the connections in vehicles.json
    python3 stream.py --url leader=udpin://0.0.0.0:14560  # or some of them here

Each NAME.csv holds one vehicle's setpoints: x, y, z north, east, down [m] from its home,
vx, vy, vz [m/s], ax, ay, az [m/s^2], yaw [rad] from North, clockwise, timestamp_us the
mission time [us]. Per vehicle the script connects, waits for the autopilot's local and
home position, reads where the vehicle stands in its local frame (added to every row) and
arms. A plan that starts in the air (OWN_TAKEOFF False) first takes off with
Action.takeoff to the first row's height; one with its own take-off starts on the ground.
Then the first row, at rest, goes out for PRESTREAM_S s at PRESTREAM_HZ (PX4 takes offboard
only after setpoints at 2 Hz or more), offboard starts and every row is sent at its
timestamp, all vehicles on one clock. At the end the last point is held for HOLD_S s and
every vehicle lands with Action.land, or, after the plan's own landing (OWN_LANDING),
disarms.
"""
'''

_IMPORTS = """
import argparse
import csv
import json
import math
import time
from pathlib import Path

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.offboard import AccelerationNed, Offboard, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import Telemetry

HERE = Path(__file__).resolve().parent
#: vehicle -> MAVLink connection, unless vehicles.json or --url says otherwise
"""

_BODY = '''CONNECT_TIMEOUT_S = 30.0
READY_TIMEOUT_S = 60.0
TAKEOFF_TIMEOUT_S = 60.0
LAND_TIMEOUT_S = 120.0
#: how close [m] to the first row's height the take-off must come
TAKEOFF_TOLERANCE_M = 0.3


def read_rows(name):
    """One vehicle's rows: (t [s], (n, e, d) [m], velocity [m/s], acceleration [m/s^2],
    yaw [deg])."""
    rows = []
    with open(HERE / f"{name}.csv", newline="") as f:
        for r in csv.DictReader(f):
            rows.append(
                (
                    int(r["timestamp_us"]) * 1e-6,
                    (float(r["x"]), float(r["y"]), float(r["z"])),
                    (float(r["vx"]), float(r["vy"]), float(r["vz"])),
                    (float(r["ax"]), float(r["ay"]), float(r["az"])),
                    math.degrees(float(r["yaw"])),
                )
            )
    return rows


def setpoint(row, origin=(0.0, 0.0, 0.0), still=False):
    """MAVSDK's position, velocity and acceleration of ``row``, its position shifted by
    ``origin`` (the home in the vehicle's local frame); ``still``: at rest there."""
    _, p, v, a, yaw = row
    if still:
        v = a = (0.0, 0.0, 0.0)
    n, e, d = (p[k] + origin[k] for k in range(3))
    return (
        PositionNedYaw(north_m=n, east_m=e, down_m=d, yaw_deg=yaw),
        VelocityNedYaw(north_m_s=v[0], east_m_s=v[1], down_m_s=v[2], yaw_deg=yaw),
        AccelerationNed(north_m_s2=a[0], east_m_s2=a[1], down_m_s2=a[2]),
    )


class Vehicle:
    def __init__(self, name, url, rows):
        self.name, self.url, self.rows = name, url, rows
        self.origin = (0.0, 0.0, 0.0)
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self.sdk = Mavsdk(config)
        self.system = self.action = self.offboard = self.telemetry = None

    def connect(self):
        result = self.sdk.add_any_connection(self.url)
        if result != ConnectionResult.SUCCESS:
            raise SystemExit(f"{self.name}: cannot open {self.url}: {result.name}")
        self.system = self.sdk.first_autopilot(CONNECT_TIMEOUT_S)
        if self.system is None:
            raise SystemExit(f"{self.name}: no autopilot on {self.url} in {CONNECT_TIMEOUT_S} s")
        self.action = Action(self.system)
        self.offboard = Offboard(self.system)
        self.telemetry = Telemetry(self.system)

    def ready(self):
        h = self.telemetry.health()
        return h.is_local_position_ok and h.is_home_position_ok and h.is_armable

    def down(self):
        return self.telemetry.position_velocity_ned().position.down_m

    def send(self, row, still=False):
        self.offboard.set_position_velocity_acceleration_ned(*setpoint(row, self.origin, still))


def wait_for(what, ok, timeout_s, now, sleep, poll_s=0.2):
    end = now() + timeout_s
    while not ok():
        if now() > end:
            raise SystemExit(f"timed out after {timeout_s} s waiting for {what}")
        sleep(poll_s)


def hold(vehicles, index, seconds, now, sleep):
    """Send row ``index`` of every vehicle at rest at PRESTREAM_HZ for ``seconds``."""
    end = now() + seconds
    while True:
        for v in vehicles:
            v.send(v.rows[index], still=True)
        if now() >= end:
            return
        sleep(1.0 / PRESTREAM_HZ)


def connections(argv):
    """vehicle -> connection: VEHICLES, then the --config file's, then --url."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--config",
        default=str(HERE / "vehicles.json"),
        help="JSON with 'vehicles': name -> connection URL (default: %(default)s)",
    )
    ap.add_argument(
        "--url",
        action="append",
        default=[],
        metavar="NAME=URL",
        help="the connection of one vehicle, e.g. leader=udpin://0.0.0.0:14540",
    )
    args = ap.parse_args(argv)
    urls = dict(VEHICLES)
    config = Path(args.config)
    if config.exists():
        urls.update(json.loads(config.read_text()).get("vehicles", {}))
    for item in args.url:
        name, sep, url = item.partition("=")
        if not sep or name not in VEHICLES:
            ap.error(f"--url {item!r}: give NAME=URL with NAME one of {', '.join(VEHICLES)}")
        urls[name] = url
    return {n: urls[n] for n in VEHICLES}


def main(argv=None, now=time.monotonic, sleep=time.sleep):
    urls = connections(argv)
    vehicles = [Vehicle(n, u, read_rows(n)) for n, u in urls.items()]
    try:
        for v in vehicles:
            v.connect()
            print(f"{v.name}: autopilot on {v.url}")
        for v in vehicles:
            wait_for(f"{v.name}'s local and home position", v.ready, READY_TIMEOUT_S, now, sleep)
            pos = v.telemetry.position_velocity_ned().position
            v.origin = (pos.north_m, pos.east_m, pos.down_m)  # its home in its local frame
            print(f"{v.name}: home at N, E, D = {v.origin} m in its local frame")
        for v in vehicles:
            v.action.arm()
        if not OWN_TAKEOFF:  # the plan starts in the air: climb to its first row first
            for v in vehicles:
                v.action.set_takeoff_altitude(-v.rows[0][1][2])
                v.action.takeoff()
            for v in vehicles:
                top = v.origin[2] + v.rows[0][1][2] + TAKEOFF_TOLERANCE_M
                done = lambda v=v, top=top: v.down() <= top  # noqa: E731
                wait_for(f"{v.name}'s take-off", done, TAKEOFF_TIMEOUT_S, now, sleep)
        hold(vehicles, 0, PRESTREAM_S, now, sleep)
        for v in vehicles:
            v.offboard.start()
        # one clock for all vehicles: every row at its timestamp from the first one
        events = [(r[0], i, r) for i, v in enumerate(vehicles) for r in v.rows]
        events.sort(key=lambda e: (e[0], e[1]))
        t_first, start, late = events[0][0], now(), 0.0
        for t, i, row in events:
            wait = start + (t - t_first) - now()
            if wait > 0:
                sleep(wait)
            else:
                late = max(late, -wait)
            vehicles[i].send(row)
        print(f"flew {events[-1][0] - t_first:.1f} s; at worst a row went out {late:.3f} s late")
        hold(vehicles, -1, HOLD_S, now, sleep)
        if OWN_LANDING:  # on the ground already: stop the motors
            for v in vehicles:
                try:
                    v.action.disarm()
                except ActionError as exc:  # PX4 still thinks it flies: let Land finish it
                    print(f"{v.name}: disarm refused ({exc}); landing")
                    v.action.land()
        else:
            for v in vehicles:
                v.action.land()
            for v in vehicles:
                landed = lambda v=v: not v.telemetry.in_air()  # noqa: E731
                wait_for(f"{v.name}'s landing", landed, LAND_TIMEOUT_S, now, sleep)
        print("done")
    finally:
        for v in vehicles:
            v.sdk.destroy()


if __name__ == "__main__":
    main()
'''
