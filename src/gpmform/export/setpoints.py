"""Setpoints for offboard control: csv and parquet tables at a chosen rate.

One row per vehicle and time: ``vehicle, t`` [s], position ``x, y, z`` [m], velocity
``vx, vy, vz`` [m/s], acceleration ``ax, ay, az`` [m/s^2], ``yaw`` [rad], ``yaw_rate``
[rad/s], the collective ``thrust`` [N] and ``timestamp_us`` (the mission time in integer
microseconds, as PX4's ``TrajectorySetpoint.timestamp``), in the ENU world frame of the plan
or, with ``frame="ned"``, in NED (x North, y East, z Down; yaw from North, clockwise) as
PX4's ``TrajectorySetpoint`` takes them. Positions are from the plan's world origin, or
with ``local_origin="start"`` from each vehicle's own home: the ground under its start
(where its estimator's local origin is when it is armed there). The parquet file carries
the frame, the origin and the units in its schema metadata.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gpmform._choices import EXPORT_FRAMES, EXPORT_ORIGINS
from gpmform._files import atomic_path, write_text

from .common import ExportError, ExportResult, check_finite, needs
from .curves import PlanCurves
from .frames import enu_to_ned, yaw_enu_to_ned

__all__ = [
    "COLUMNS",
    "FRAMES",
    "ORIGINS",
    "UNITS",
    "csv_text",
    "home_points",
    "setpoint_table",
    "write_csv",
    "write_parquet",
]

COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "yaw_rate", "thrust",
           "timestamp_us")  # fmt: skip
UNITS = ("s", "m", "m", "m", "m/s", "m/s", "m/s", "m/s^2", "m/s^2", "m/s^2", "rad", "rad/s", "N",
         "us")  # fmt: skip
ORIGINS = EXPORT_ORIGINS
#: the axes of the positions: east-north-up (the plan's) or north-east-down
FRAMES = EXPORT_FRAMES
#: appended when the plan has a ``[site]``: WGS 84 position and altitude (the site's datum,
#: mean sea level for SRTM) of each sample
GEO_COLUMNS = ("lat_deg", "lon_deg", "alt_m")
GEO_UNITS = ("deg", "deg", "m")


def columns(plan) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(names, units) of the setpoint columns of ``plan``."""
    if plan.scenario.site is None:
        return COLUMNS, UNITS
    return COLUMNS + GEO_COLUMNS, UNITS + GEO_UNITS


def home_points(plan) -> np.ndarray:
    """Each vehicle's home in the plan's ENU frame, (V, 3): the ground under its start."""
    start = np.asarray(plan.states[:, 0, 0:3], dtype=float)
    ground = np.asarray(plan.terrain.height_exact(start[:, 0], start[:, 1]), float).ravel()
    return np.column_stack((start[:, 0:2], ground))


def setpoint_table(
    plan, rate_hz: float, frame: str = "enu", local_origin: str = "plan"
) -> tuple[list[str], np.ndarray]:
    """Vehicle names (one per row) and the numeric columns of :func:`columns`, shape
    (V N, 14), or (V N, 17) with a site's latitude, longitude and altitude."""
    if frame not in FRAMES:
        raise ExportError(f"--frame must be 'enu' or 'ned' (got {frame!r})")
    if local_origin not in ORIGINS:
        raise ExportError(f"--local-origin must be 'plan' or 'start' (got {local_origin!r})")
    curves = PlanCurves(plan)
    t = curves.grid(rate_hz)
    s = curves(t)
    p, v, a, yaw, yr = s.position, s.velocity, s.acceleration, s.yaw, s.yaw_rate
    geo = ()
    if plan.scenario.site is not None:
        geo = tuple(g[..., None] for g in plan.scenario.site.to_geodetic(p))
    if local_origin == "start":
        p = p - home_points(plan)[:, None, :]
    if frame == "ned":
        p, v, a = enu_to_ned(p), enu_to_ned(v), enu_to_ned(a)
        yaw, yr = yaw_enu_to_ned(yaw), -yr
    n_v = plan.n_vehicles
    tt = np.broadcast_to(t, (n_v, t.size))[..., None]
    us = np.round(tt * 1e6)  # whole microseconds, exact in a float below 2^53
    parts = (tt, p, v, a, yaw[..., None], yr[..., None], s.thrust[..., None], us, *geo)
    block = np.concatenate(parts, 2)
    check_finite(plan, "setpoints", block)
    names = [n for n in plan.vehicle_names for _ in range(t.size)]
    return names, block.reshape(-1, block.shape[2])


def _notes(frame: str, rate_hz: float, local_origin: str = "plan") -> list[str]:
    axes = (
        "ENU (x East, y North, z Up; yaw from East, counter-clockwise)"
        if frame == "enu"
        else "NED (x North, y East, z Down; yaw from North, clockwise)"
    )
    where = (
        "the plan's world origin"
        if local_origin == "plan"
        else "each vehicle's home (the ground under its start)"
    )
    return [
        f"frame {axes}, origin {where}; {rate_hz:g} Hz; timestamp_us the mission time in µs"
        "; with a site, lat_deg, lon_deg, alt_m (WGS 84, altitude in the site's datum) last",
        "lost: attitude and the individual moments (the controller of the vehicle makes its "
        "own); thrust is the planner's collective U1 in its own model",
    ]


def csv_text(plan, names: list[str], data: np.ndarray) -> str:
    """The CSV of rows ``names``, ``data`` of :func:`setpoint_table` (or a subset of them):
    a header ``vehicle`` and :func:`columns`, one line per row."""
    cols, _ = columns(plan)
    lines = [",".join(("vehicle", *cols))]
    fmt = {"timestamp_us": "%d", "lat_deg": "%.9f", "lon_deg": "%.9f"}  # 0.1 mm in degrees
    row = ",".join(fmt.get(c, "%.10g") for c in cols)
    lines.extend(f"{n}," + row % tuple(r) for n, r in zip(names, data.tolist(), strict=True))
    return "\n".join(lines) + "\n"


def write_csv(
    plan, out: Path, *, rate_hz: float, frame: str = "enu", local_origin: str = "plan"
) -> ExportResult:
    names, data = setpoint_table(plan, rate_hz, frame, local_origin)
    write_text(out, csv_text(plan, names, data))
    notes = _notes(frame, rate_hz, local_origin)
    return ExportResult("csv", [out], notes, {"rows": len(names)})


def write_parquet(
    plan, out: Path, *, rate_hz: float, frame: str = "enu", local_origin: str = "plan"
) -> ExportResult:
    pa = needs("pyarrow", "export", "--format parquet")
    pq = needs("pyarrow.parquet", "export", "--format parquet")
    names, data = setpoint_table(plan, rate_hz, frame, local_origin)
    names_c, units = columns(plan)
    cols = {"vehicle": pa.array(names, type=pa.string())}
    for j, c in enumerate(names_c):
        kind = pa.int64() if c == "timestamp_us" else pa.float64()
        values = data[:, j].astype(np.int64) if c == "timestamp_us" else data[:, j]
        cols[c] = pa.array(np.ascontiguousarray(values), type=kind)
    meta = {
        "gpmform.frame": frame.upper(),
        "gpmform.origin": local_origin,
        "gpmform.units": ",".join(f"{c}={u}" for c, u in zip(names_c, units, strict=True)),
        "gpmform.rate_hz": f"{rate_hz:g}",
        "gpmform.scenario": plan.scenario.name,
        **(
            {"gpmform.site": ",".join(map(repr, plan.scenario.site.origin))}
            if plan.scenario.site is not None
            else {}
        ),  # fmt: skip
    }
    table = pa.table(cols).replace_schema_metadata(meta)
    with atomic_path(Path(out)) as tmp:
        pq.write_table(table, str(tmp))
    notes = _notes(frame, rate_hz, local_origin)
    return ExportResult("parquet", [Path(out)], notes, {"rows": len(names)})
