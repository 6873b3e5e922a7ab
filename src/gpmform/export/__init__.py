"""Exports of a plan to what flight stacks and simulators read.

``export(plan, format, out)`` writes one of :data:`FORMATS` (see ``docs/export.md``):

==============  =========================================================================
``csv``         setpoints at a chosen rate (position, velocity, acceleration, yaw, yaw
                rate, thrust), ENU or NED, one table for all vehicles
``parquet``     the same table as Apache Parquet (needs ``pyarrow``: ``gpmform[export]``)
``crazyswarm``  a piecewise degree-7 polynomial CSV per vehicle (Crazyswarm /
                Crazyflie ``uav_trajectory``), its position deviation stated, cut into
                uploads that fit the trajectory memory, a Crazyswarm2 script that flies
                them and a ``crazyflies.yaml``; optionally scaled into a room
``rosbag2``     one MCAP bag for ROS 2 Humble and Jazzy: poses and ``/tf`` stamped in
                mission time, ``nav_msgs/Path`` and ``trajectory_msgs/
                MultiDOFJointTrajectory`` per vehicle (needs ``rosbags``)
``qgc``         a QGroundControl ``.plan`` mission per vehicle (geodetic, from an origin)
``px4``         PX4 offboard setpoints per vehicle in NED from its own home, and a
                MAVSDK script that streams them to all vehicles on one clock
==============  =========================================================================

Exports read the plan record only (:mod:`gpmform.planfolder`); they never solve.
"""

from __future__ import annotations

from pathlib import Path

from gpmform._choices import EXPORT_FORMATS

from .common import ExportError, ExportResult
from .crazyswarm import DEFAULT_TOLERANCE_M
from .qgc import DEFAULT_SPACING_M

__all__ = ["FORMATS", "ExportError", "ExportResult", "default_out", "export"]

FORMATS = EXPORT_FORMATS

_DEFAULT_NAMES = {
    "csv": "setpoints.csv",
    "parquet": "setpoints.parquet",
    "crazyswarm": "crazyswarm",
    "rosbag2": "rosbag2",
    "qgc": "qgc",
    "px4": "px4",
}


def default_out(plan_dir: str | Path, fmt: str) -> Path:
    """Where ``gpmform export DIR --format FMT`` writes without ``--out``: DIR/export/..."""
    return Path(plan_dir) / "export" / _DEFAULT_NAMES[fmt]


def export(
    plan,
    format: str,
    out: str | Path,
    *,
    rate_hz: float | None = None,
    origin=None,
    frame: str = "enu",
    local_origin: str = "plan",
    firmware: str = "px4",
    spacing_m: float = DEFAULT_SPACING_M,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    arena=None,
) -> ExportResult:
    """Write ``plan`` as ``format`` to ``out``.

    Parameters
    ----------
    plan : gpmform.Plan
    format : {"csv", "parquet", "crazyswarm", "rosbag2", "qgc", "px4"}
    out : str or Path
        A file (csv, parquet) or a folder (crazyswarm, qgc, px4: one file per vehicle and
        more; rosbag2: the bag folder). A folder holding an earlier export of the same
        format is replaced, and a file is overwritten, only once the new export is
        complete: a failed export leaves the earlier one as it was.
    rate_hz : float, optional
        Sample rate of csv, parquet and rosbag2, default the plan's own sample rate; of
        px4, default :data:`~gpmform.export.px4.DEFAULT_RATE_HZ`.
    origin : str or (lat, lon, alt), optional
        The geodetic position of the plan's world origin (required by qgc).
    frame : {"enu", "ned"}
        Axes of csv and parquet.
    local_origin : {"plan", "start"}
        Origin of csv and parquet positions: the plan's world origin, or each vehicle's home
        (the ground under its start, its estimator's origin when armed there).
    firmware : {"px4", "ardupilot"}
        The autopilot of the qgc missions (its firmware type; ArduPilot gets a
        CONDITION_YAW before each waypoint).
    spacing_m : float
        Waypoint spacing along the path (qgc), in :data:`~gpmform.export.qgc.SPACING_RANGE_M`
        and at most :data:`~gpmform.export.qgc.MAX_WAYPOINTS` waypoints per path.
    tolerance_m : float
        Position tolerance of the polynomial fit (crazyswarm), in the exported frame.
    arena : str or (x, y, z), optional
        Room size [m] to scale the plan into (crazyswarm): positions by s, time by sqrt(s);
        refused when the scaled flight breaks the Crazyflie's limits
        (:data:`gpmform.export.crazyflie.LIMITS`) or leaves the room.

    Returns
    -------
    ExportResult

    Raises
    ------
    ExportError
        An unknown format, a bad option, or a missing optional package; one line naming it.
    """
    if format not in FORMATS:
        raise ExportError(f"--format {format!r} is not one of {', '.join(FORMATS)}")
    if plan.status == "failed":  # a failed solve's last iterate is no trajectory to fly
        where = getattr(plan, "path", None) or "the plan"
        raise ExportError(
            f"{where}: the solve failed ({plan.summary.get('solver_status', 'no status')}), "
            "so there is no trajectory to export; fix the scenario and re-run `gpmform plan`"
        )
    out = Path(out)
    if not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    if format == "px4":
        from .px4 import DEFAULT_RATE_HZ as default_rate
    else:
        default_rate = 1.0 / float(plan.t[1] - plan.t[0])  # the plan's own
    rate = default_rate if rate_hz is None else float(rate_hz)
    if not (rate > 0 and rate <= 1000):
        raise ExportError(f"--rate must be in (0, 1000] Hz (got {rate_hz!r})")
    if format == "csv":
        from .setpoints import write_csv

        return write_csv(plan, out, rate_hz=rate, frame=frame, local_origin=local_origin)
    if format == "parquet":
        from .setpoints import write_parquet

        return write_parquet(plan, out, rate_hz=rate, frame=frame, local_origin=local_origin)
    if format == "crazyswarm":
        from .crazyswarm import write_crazyswarm

        return write_crazyswarm(plan, out, tolerance_m=tolerance_m, arena=arena)
    if format == "rosbag2":
        from .rosbag import write_rosbag2

        return write_rosbag2(plan, out, rate_hz=rate)
    if format == "px4":
        from .px4 import write_px4

        return write_px4(plan, out, rate_hz=rate)
    from .qgc import write_qgc

    return write_qgc(plan, out, origin=origin, spacing_m=spacing_m, firmware=firmware)
