"""Flying a plan's polynomials on Crazyflies with Crazyswarm2.

The firmware's high-level commander (crazyflie-firmware
``src/modules/src/crtp_commander_high_level.c``) keeps every uploaded trajectory in one
4096-byte memory; an uncompressed piece is a ``struct poly4d`` (``pptraj.h``: 4 x 8 float
coefficients and a float duration, 132 bytes), so 31 pieces fit in all. A trajectory id
(0..9) is defined by its offset in that memory and its piece count; crazyflie_cpp's
``uploadTrajectory(id, pieceOffset, pieces)`` writes the pieces at ``pieceOffset * 132``
in 24-byte memory-write packets and then defines the id. Neither the firmware nor the
upload refuses pieces beyond the memory, so this module sizes every upload itself.

Double buffering: the memory is used as two halves of :data:`PIECES_PER_HALF` pieces,
trajectory ids :data:`TRAJECTORY_IDS`. The mission's pieces are cut into chunks of at most
that many; chunks 0 and 1 are uploaded before take-off, and while chunk k (k >= 1) flies
from one half, chunk k + 1 is uploaded into the other, idle half. A chunk is a run of
whole pieces, each a polynomial in its own local time, so no piece is refit at a chunk
boundary (the pieces join continuously to the jerk there as everywhere). The fit's knots
are common to all vehicles, so one broadcast ``startTrajectory`` starts the same stretch
of mission on every vehicle. ``startTrajectory(..., relative=False)``: Crazyswarm2's
default ``relative=True`` shifts a trajectory to the current setpoint, which would add each
chunk's start error to the next.

Arena (``--arena X,Y,Z``): positions scale by s and time by sqrt(s) (Froude scaling): the
velocities scale by sqrt(s) and the accelerations are unchanged, so under the same gravity
every instant needs the same thrust direction and thrust-to-weight ratio as planned (the
manoeuvre is dynamically similar; angular rates grow by 1 / sqrt(s)). s is the largest
scale, at most 1, that fits the plan's bounding box into the room less
:data:`WALL_MARGIN_M` at the walls and ceiling, with the lowest planned point
:data:`MIN_HEIGHT_M` above the floor (a uniform scale of a kilometre plan would put its
cruise a few millimetres above the floor, so the ground of the plan is not the floor).
The room frame is the motion-capture frame with its origin at the centre of the floor: x in
[-X/2, X/2], y in [-Y/2, Y/2], z in [0, Z].
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np

from .common import ExportError

__all__ = [
    "LIMITS",
    "MAX_PIECES",
    "PIECE_BYTES",
    "PIECES_PER_HALF",
    "TRAJECTORY_IDS",
    "TRAJECTORY_MEMORY_BYTES",
    "Flight",
    "Placement",
    "chunk_schedule",
    "crazyflies_yaml",
    "cf_names",
    "flight_script",
    "fmt_arena",
    "limit_violations",
    "parse_arena",
    "place",
    "poly_derivs",
    "schedule_json",
    "upload_seconds",
]

#: The high-level commander's trajectory memory [bytes] (``TRAJECTORY_MEMORY_SIZE``).
TRAJECTORY_MEMORY_BYTES = 4096
#: One uncompressed ``struct poly4d``: 4 x 8 float coefficients and a float duration.
PIECE_BYTES = (4 * 8 + 1) * 4
#: Pieces the memory holds in all (31).
MAX_PIECES = TRAJECTORY_MEMORY_BYTES // PIECE_BYTES
#: Pieces of each half of the double buffer (two halves: 3960 of the 4096 bytes).
PIECES_PER_HALF = MAX_PIECES // 2
#: The trajectory ids of the two halves (the firmware has ids 0..9).
TRAJECTORY_IDS = (1, 2)
#: Data bytes per memory-write packet of crazyflie_cpp's ``uploadTrajectory``.
WRITE_PACKET_BYTES = 24
#: Assumed upload link: memory-write packets per second through one Crazyradio, shared
#: by all vehicles on it (an assumption, well below a radio's ~1000 packets/s, for the
#: acknowledged writes, motion-capture poses and logging that share the link).
LINK_PACKETS_PER_S = 100.0
#: Slack [s] an upload must leave before the chunk it fills is needed.
UPLOAD_MARGIN_S = 1.0


#: Crazyflie 2.x limits the flight is checked against (firmware defaults in
#: ``platform_defaults_cf2.h`` for the PID controller that crazyflies.yaml selects:
#: ``PID_POS_VEL_{X,Y,Z}_MAX`` 1 m/s per axis, ``PID_VEL_{ROLL,PITCH}_MAX`` 20 degrees,
#: here on the combined tilt; the thrust-to-weight band and the separation are a
#: conservative indoor envelope (a Crazyflie 2.1 with markers lifts about 1.9 times its
#: weight; it is 92 mm across)).
class CrazyflieLimits(TypedDict):
    """The limits of :data:`LIMITS`, each in its key's unit."""

    speed_per_axis_mps: float
    tilt_deg: float
    thrust_to_weight: tuple[float, float]
    separation_m: float


LIMITS: CrazyflieLimits = {
    "speed_per_axis_mps": 1.0,
    "tilt_deg": 20.0,
    "thrust_to_weight": (0.5, 1.5),
    "separation_m": 0.3,
}
#: Distance [m] the scaled plan keeps from the walls and the ceiling.
WALL_MARGIN_M = 0.25
#: Height [m] of the scaled plan's lowest point above the floor.
MIN_HEIGHT_M = 0.3
#: Take-off climb and landing descent rate [m/s].
CLIMB_RATE_MPS = 0.3
#: Height [m] the landing ends at (the firmware then stops; a few cm above the floor).
LAND_HEIGHT_M = 0.04
#: Duration [s] of the go-to from the take-off point to the first chunk's start.
GOTO_S = 2.0
#: Hover [s] after take-off, after the go-to and before landing.
HOLD_S = 1.0
#: Shortest lead-in / lead-out piece [s], and the mean acceleration [m/s^2] that sets a
#: longer one (from rest to a moving start, from a moving end to rest).
LEAD_MIN_S = 2.0
LEAD_ACCEL_MPS2 = 1.0

_G = 9.81


def upload_seconds(n_pieces: int, n_vehicles: int) -> float:
    """Time [s] to upload ``n_pieces`` to each of ``n_vehicles`` at the assumed link rate
    (their memory writes and one define-trajectory packet each)."""
    packets = math.ceil(n_pieces * PIECE_BYTES / WRITE_PACKET_BYTES) + 1
    return n_vehicles * packets / LINK_PACKETS_PER_S


def chunk_schedule(durations: np.ndarray, n_vehicles: int) -> list[tuple[int, int]]:
    """Cut pieces of ``durations`` [s] into uploads ``[(first, end), ...]`` (end excluded).

    Each chunk has at most :data:`PIECES_PER_HALF` pieces; from the third on, a chunk has
    no more pieces than upload while the chunk before it flies, with
    :data:`UPLOAD_MARGIN_S` to spare (chunks 0 and 1 are uploaded before take-off).
    """
    durations = np.asarray(durations, dtype=float)
    chunks: list[tuple[int, int]] = []
    a = 0
    while a < durations.size:
        n = min(PIECES_PER_HALF, durations.size - a)
        if len(chunks) >= 2:
            p, q = chunks[-1]
            budget = float(durations[p:q].sum()) - UPLOAD_MARGIN_S
            while n > 0 and upload_seconds(n, n_vehicles) > budget:
                n -= 1
            if n == 0:
                t = float(durations[:p].sum())
                raise ExportError(
                    f"--tolerance: the {q - p} pieces from flight time {t:.2f} s last "
                    f"{budget + UPLOAD_MARGIN_S:.2f} s, too short to upload the next piece "
                    f"to {n_vehicles} Crazyflies in time at {LINK_PACKETS_PER_S:g} "
                    "packets/s; a looser --tolerance gives longer pieces"
                )
        chunks.append((a, a + n))
        a += n
    return chunks


def parse_arena(arena) -> tuple[float, float, float]:
    """``"X,Y,Z"`` or a 3-sequence: the room's size [m], or an :class:`ExportError`."""
    try:
        parts = arena.split(",") if isinstance(arena, str) else list(arena)
        size = tuple(float(v) for v in parts)
    except (TypeError, ValueError):
        size = ()
    if len(size) != 3 or not all(np.isfinite(v) and v > 0 for v in size):
        raise ExportError(
            f"--arena must be the room's X,Y,Z size in metres, three positive numbers "
            f"(got {arena!r})"
        )
    x, y, z = size
    return x, y, z


@dataclass(frozen=True)
class Placement:
    """Where the plan flies: room position ``scale * p + shift`` [m] at room time
    ``time_scale * (t - t0)`` [s]; ``arena`` the room's size (None: the plan's own frame)."""

    scale: float = 1.0
    time_scale: float = 1.0
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arena: tuple[float, float, float] | None = None


def place(positions: np.ndarray, arena: tuple[float, float, float]) -> Placement:
    """The placement of planned ``positions`` (..., 3) in a room of size ``arena``."""
    pts = np.asarray(positions, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    room = np.asarray(arena, dtype=float)
    avail = room - np.array([2 * WALL_MARGIN_M, 2 * WALL_MARGIN_M, WALL_MARGIN_M + MIN_HEIGHT_M])
    if np.any(avail <= 0):
        raise ExportError(
            f"--arena {fmt_arena(arena)}: no room left inside {WALL_MARGIN_M:g} m of the "
            f"walls and ceiling and {MIN_HEIGHT_M:g} m above the floor; give a larger room"
        )
    ext = hi - lo
    ratios = [a / e for a, e in zip(avail, ext, strict=True) if e > 1e-9]
    s = min([1.0, *ratios])
    shift = np.array([-s * (lo[0] + hi[0]) / 2, -s * (lo[1] + hi[1]) / 2, MIN_HEIGHT_M - s * lo[2]])
    sx, sy, sz = (float(v) for v in shift)
    ax, ay, az = arena
    return Placement(s, math.sqrt(s), (sx, sy, sz), (ax, ay, az))


def fmt_arena(arena) -> str:
    return ",".join(f"{v:g}" for v in arena)


def poly_derivs(coef: np.ndarray, tau: np.ndarray, orders: int) -> np.ndarray:
    """Derivatives 0..orders-1 of the polynomials ``coef`` (..., K) in ascending powers at
    local times ``tau`` (T,): shape (orders, ..., T)."""
    c = np.asarray(coef, dtype=float)
    out = []
    for _ in range(orders):
        val = np.zeros((*c.shape[:-1], tau.size))
        for k in range(c.shape[-1] - 1, -1, -1):
            val = val * tau + c[..., k : k + 1]
        out.append(val)
        c = c[..., 1:] * np.arange(1, c.shape[-1])
    return np.stack(out)


@dataclass
class Flight:
    """What the Crazyflies fly: per vehicle the pieces (V, P, 4, 8) of x, y, z, yaw in the
    room frame with their common durations (P,) [s], the lead-in before the plan's start
    [s] and the placement. Flight time 0 is the start of the first piece."""

    names: list[str]
    coef: np.ndarray
    durations: np.ndarray
    lead_in_s: float
    placement: Placement

    def sample(self, per_piece: int = 8):
        """Flight times (T,), positions, velocities, accelerations (3, V, T, 3) on a grid of
        ``per_piece`` intervals per piece (both ends of every piece included)."""
        starts = np.concatenate(([0.0], np.cumsum(self.durations)))
        frac = np.linspace(0.0, 1.0, per_piece + 1)
        ts, vals = [], []
        for p, dur in enumerate(self.durations):
            tau = frac * dur
            d = poly_derivs(self.coef[:, p, 0:3], tau, 3)  # (3, V, 3, T)
            vals.append(np.moveaxis(d, -1, 2))  # (3, V, T, 3)
            ts.append(starts[p] + tau)
        return np.concatenate(ts), np.concatenate(vals, axis=2)


def limit_violations(flight: Flight, plan_t0: float) -> list[str]:
    """Sentences naming each Crazyflie limit (:data:`LIMITS`, the arena's box) the flight
    breaks, the worst instance of each; empty when it keeps them all."""
    t, (pos, vel, acc) = flight.sample()
    pl = flight.placement

    def when(i: int | np.integer[Any]) -> str:
        plan_t = plan_t0 + (t[i] - flight.lead_in_s) / pl.time_scale
        return f"at flight time {t[i]:.2f} s (plan t = {plan_t:.1f} s)"

    out = []
    vmax = LIMITS["speed_per_axis_mps"]
    speed = np.abs(vel).max(axis=2)  # (V, T)
    j, i = np.unravel_index(np.argmax(speed), speed.shape)
    if speed[j, i] > vmax:
        out.append(
            f"{flight.names[j]} flies {speed[j, i]:.2f} m/s along an axis {when(i)} "
            f"(at most {vmax:g} m/s)"
        )
    thrust = acc + np.array([0.0, 0.0, _G])
    tilt = np.degrees(np.arctan2(np.linalg.norm(thrust[..., 0:2], axis=2), thrust[..., 2]))
    j, i = np.unravel_index(np.argmax(tilt), tilt.shape)
    if tilt[j, i] > LIMITS["tilt_deg"]:
        out.append(
            f"{flight.names[j]} needs {tilt[j, i]:.1f} degrees of tilt {when(i)} "
            f"(at most {LIMITS['tilt_deg']:g})"
        )
    ratio = np.linalg.norm(thrust, axis=2) / _G
    lo, hi = LIMITS["thrust_to_weight"]
    bad = np.maximum(lo - ratio, ratio - hi)
    j, i = np.unravel_index(np.argmax(bad), bad.shape)
    if bad[j, i] > 0:
        out.append(
            f"{flight.names[j]} needs {ratio[j, i]:.2f} times its weight in thrust {when(i)} "
            f"(between {lo:g} and {hi:g})"
        )
    n_v = pos.shape[0]
    if n_v > 1:
        gaps = np.linalg.norm(pos[:, None] - pos[None, :], axis=3)  # (V, V, T)
        gaps[np.arange(n_v), np.arange(n_v)] = np.inf
        a, b, i = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[a, b, i] < LIMITS["separation_m"]:
            out.append(
                f"{flight.names[a]} and {flight.names[b]} come within {gaps[a, b, i]:.2f} m "
                f"of each other {when(i)} (at least {LIMITS['separation_m']:g} m)"
            )
    if pl.arena is not None:
        half = np.array([pl.arena[0] / 2, pl.arena[1] / 2])
        out_xy = np.abs(pos[..., 0:2]) - half
        out_z = np.maximum(-pos[..., 2], pos[..., 2] - pl.arena[2])
        worst = np.maximum(out_xy.max(axis=2), out_z)
        j, i = np.unravel_index(np.argmax(worst), worst.shape)
        if worst[j, i] > 0:
            out.append(
                f"{flight.names[j]} leaves the room by {worst[j, i]:.2f} m {when(i)} "
                f"at ({pos[j, i, 0]:.2f}, {pos[j, i, 1]:.2f}, {pos[j, i, 2]:.2f}) m"
            )
    return out


def cf_names(n: int) -> list[str]:
    """Crazyswarm2 names of the vehicles, in the plan's order: cf1, cf2, ..."""
    return [f"cf{i + 1}" for i in range(n)]


def _f(x: float) -> str:
    """A float YAML 1.1 and Python both read as a float (a point, no exponent)."""
    return f"{float(x):.6f}"


def crazyflies_yaml(plan_name: str, names: list[str], initial: np.ndarray, frame: str) -> str:
    """Crazyswarm2's ``crazyflies.yaml`` (fileversion 2) for the vehicles ``names`` (plan
    names, in order) standing at ``initial`` (V, 3) [m]."""
    lines = [
        f"# Crazyswarm2 configuration for the gpmform plan {plan_name!r}",
        "# (gpmform export --format crazyswarm; see docs/export.md).",
        f"# Frame: {frame}.",
        "# Place each Crazyflie on the floor at its initial_position [m] and set its uri to",
        "# that Crazyflie's radio address: the uris below are placeholders, Crazyswarm's",
        "# convention radio://0/80/2M/E7E7E7E7<id in hex> with ids 1, 2, ...",
        "fileversion: 2",
        "robots:",
    ]
    for i, (cf, name) in enumerate(zip(cf_names(len(names)), names, strict=True)):
        x, y, z = initial[i]
        lines += [
            f"  {cf}:  # {name}",
            "    enabled: true",
            f"    uri: radio://0/80/2M/E7E7E7E7{i + 1:02X}",
            f"    initial_position: [{_f(x)}, {_f(y)}, {_f(z)}]",
            "    type: cf21",
        ]
    lines += [
        "robot_types:",
        "  cf21:",
        "    motion_capture:",
        '      tracking: "librigidbodytracker"',
        "      marker: default_single_marker",
        "      dynamics: default",
        "    big_quad: false",
        "    battery:",
        "      voltage_warning: 3.8  # V",
        "      voltage_critical: 3.7  # V",
        "all:",
        "  firmware_logging:",
        "    enabled: true",
        "    default_topics:",
        "      pose:",
        "        frequency: 10  # Hz",
        "      status:",
        "        frequency: 1  # Hz",
        "  firmware_params:",
        "    commander:",
        "      enHighLevel: 1",
        "    stabilizer:",
        "      estimator: 2  # Kalman",
        "      controller: 1  # PID: the limits the export checks are its defaults",
        "    locSrv:",
        "      extPosStdDev: 0.001",
        "      extQuatStdDev: 0.05",
        "  broadcasts:",
        "    num_repeats: 15",
        "    delay_between_repeats_ms: 1",
    ]
    return "\n".join(lines) + "\n"


def flight_script(
    plan_name: str,
    names: list[str],
    chunks: list[tuple[float, float]],
    start: np.ndarray,
    end_heights: np.ndarray,
    ground: np.ndarray,
    ground_start: np.ndarray,
    *,
    own_takeoff: bool = False,
    own_landing: bool = False,
) -> str:
    """The crazyflie_py script that flies the chunks: ``chunks`` [(start, duration)] [s] in
    flight time, ``start`` (V, 4) the first chunk's x, y, z [m], yaw [rad] per vehicle,
    ``end_heights`` (V,) [m] where the last chunk ends, ``ground`` (V,) [m] the floor's
    height under that end and ``ground_start`` (V,) [m] under the take-off.
    ``own_takeoff`` / ``own_landing``: the plan climbs from the floor / descends to it
    itself (its take-off and landing phases), so the script neither takes off and goes to
    the start nor lands from the air; after a plan's own landing it only stops the motors
    (``land`` to the floor it is on)."""
    cfs = cf_names(len(names))
    vehicles = ",\n".join(f"    {c!r}: {n!r}" for c, n in zip(cfs, names, strict=True))
    starts = ",\n".join(
        f"    {c!r}: ({_f(s[0])}, {_f(s[1])}, {_f(s[2])}, {_f(s[3])})"
        for c, s in zip(cfs, start, strict=True)
    )
    chunk_rows = ",\n".join(f"    ({_f(a)}, {_f(d)})" for a, d in chunks)
    lands = ",\n".join(
        f"    {c!r}: {_f(g + LAND_HEIGHT_M)}" for c, g in zip(cfs, ground, strict=True)
    )
    takeoff_s = max(2.0, float(np.max(start[:, 2] - ground_start)) / CLIMB_RATE_MPS)
    land_s = max(2.0, float(np.max(end_heights - ground)) / CLIMB_RATE_MPS)
    return f'''#!/usr/bin/env python3
"""Fly the gpmform plan {plan_name!r} on {len(names)} Crazyflies with Crazyswarm2.

Written by `gpmform export --format crazyswarm` (see gpmform's docs/export.md). Start the
Crazyswarm2 server with this folder's crazyflies.yaml (each uri set to the Crazyflie placed
at its initial_position), then run this script:

    ros2 launch crazyflie launch.py crazyflies_yaml_file:=$PWD/crazyflies.yaml
    python3 fly.py

The vehicles take off, go to the start, fly the uploads back to back in absolute
coordinates (the next one uploaded into the idle half of the trajectory memory while the
current one flies) and land; a plan with its own take-off and landing (OWN_TAKEOFF,
OWN_LANDING) starts its first upload on the floor and ends its last one there.
"""

from pathlib import Path

from crazyflie_py import Crazyswarm
from crazyflie_py.uav_trajectory import Trajectory

HERE = Path(__file__).resolve().parent
#: Crazyflie (crazyflies.yaml) -> planned vehicle.
VEHICLES = {{
{vehicles},
}}
#: Trajectory id of each half of the 4 KB trajectory memory, and its first piece.
TRAJECTORY_IDS = {TRAJECTORY_IDS!r}
PIECES_PER_HALF = {PIECES_PER_HALF}
#: (start, duration) [s] of each upload in flight time, back to back.
CHUNKS = [
{chunk_rows},
]
#: Where each Crazyflie's first upload starts: x, y, z [m], yaw [rad].
START = {{
{starts},
}}
#: Height [m] each Crazyflie lands at: {LAND_HEIGHT_M:g} m above the floor under its end.
LAND_HEIGHT = {{
{lands},
}}
#: The plan's own take-off (the first upload starts on the floor) and landing (the last
#: ends on it): no high-level take-off, go-to or landing from the air then.
OWN_TAKEOFF = {own_takeoff!r}
OWN_LANDING = {own_landing!r}
TAKEOFF_S = {takeoff_s:.3f}
GOTO_S = {GOTO_S:.3f}
HOLD_S = {HOLD_S:.3f}
LAND_S = {land_s:.3f}


def load(cf_name, k):
    traj = Trajectory()
    traj.loadcsv(HERE / "chunks" / f"{{cf_name}}_{{k:03d}}.csv")
    return traj


def upload(cfs, k):
    """Upload chunk k into its half of every Crazyflie's memory (returns when done)."""
    half = k % 2
    for name, cf in cfs.items():
        cf.uploadTrajectory(TRAJECTORY_IDS[half], half * PIECES_PER_HALF, load(name, k))


def wait_until(time_helper, t):
    time_helper.sleep(max(0.0, t - time_helper.time()))


def main():
    swarm = Crazyswarm()
    time_helper = swarm.timeHelper
    allcfs = swarm.allcfs
    cfs = {{name: allcfs.crazyfliesByName[name] for name in VEHICLES}}
    upload(cfs, 0)
    if len(CHUNKS) > 1:
        upload(cfs, 1)
    if not OWN_TAKEOFF:
        for name, cf in cfs.items():
            cf.takeoff(targetHeight=START[name][2], duration=TAKEOFF_S)
        time_helper.sleep(TAKEOFF_S + HOLD_S)
        for name, cf in cfs.items():
            cf.goTo(list(START[name][0:3]), START[name][3], GOTO_S)
        time_helper.sleep(GOTO_S + HOLD_S)
    t_start = time_helper.time()
    for k, (_, duration) in enumerate(CHUNKS):
        wait_until(time_helper, t_start)
        # absolute coordinates: the default relative=True would shift every upload to the
        # current setpoint, adding each chunk's start error to the next
        allcfs.startTrajectory(TRAJECTORY_IDS[k % 2], timescale=1.0, relative=False)
        t_end = time_helper.time() + duration
        if 1 <= k < len(CHUNKS) - 1:
            upload(cfs, k + 1)  # into the half chunk k - 1 flew from
            late = time_helper.time() - t_end
            if late > 0:
                print(f"upload {{k + 1}} finished {{late:.2f}} s late; the Crazyflies hover")
        t_start = max(t_end, time_helper.time())
    wait_until(time_helper, t_start + HOLD_S)
    for name, cf in cfs.items():
        cf.land(targetHeight=LAND_HEIGHT[name], duration=HOLD_S if OWN_LANDING else LAND_S)
    time_helper.sleep((HOLD_S if OWN_LANDING else LAND_S) + HOLD_S)


if __name__ == "__main__":
    main()
'''


def schedule_json(flight: Flight, chunks: list[tuple[int, int]], initial: np.ndarray) -> str:
    """The upload schedule as JSON: memory layout, chunk times, placement, vehicles."""
    starts = np.concatenate(([0.0], np.cumsum(flight.durations)))
    pl = flight.placement
    rows = []
    for k, (a, b) in enumerate(chunks):
        n = b - a
        rows.append(
            {
                "chunk": k,
                "start_s": float(starts[a]),
                "duration_s": float(starts[b] - starts[a]),
                "pieces": n,
                "trajectory_id": TRAJECTORY_IDS[k % 2],
                "piece_offset": (k % 2) * PIECES_PER_HALF,
                "bytes": n * PIECE_BYTES,
                "upload_s": upload_seconds(n, len(flight.names)),
            }
        )
    doc = {
        "memory_bytes": TRAJECTORY_MEMORY_BYTES,
        "piece_bytes": PIECE_BYTES,
        "pieces_per_half": PIECES_PER_HALF,
        "link_packets_per_s": LINK_PACKETS_PER_S,
        "scale": pl.scale,
        "time_scale": pl.time_scale,
        "shift_m": list(pl.shift),
        "arena_m": None if pl.arena is None else list(pl.arena),
        "lead_in_s": flight.lead_in_s,
        "vehicles": {
            cf: {"plan_name": n, "initial_position_m": [float(v) for v in initial[i]]}
            for i, (cf, n) in enumerate(zip(cf_names(len(flight.names)), flight.names, strict=True))
        },
        "chunks": rows,
    }
    return json.dumps(doc, indent=1) + "\n"
