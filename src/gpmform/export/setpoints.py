"""Setpoints for offboard control: csv and parquet tables at a chosen rate.

One row per vehicle and time: ``vehicle, t`` [s], position ``x, y, z`` [m], velocity
``vx, vy, vz`` [m/s], acceleration ``ax, ay, az`` [m/s^2], ``yaw`` [rad], ``yaw_rate``
[rad/s] and the collective ``thrust`` [N], in the ENU world frame of the plan or, with
``frame="ned"``, in NED (x North, y East, z Down; yaw from North, clockwise) as PX4's
``TrajectorySetpoint`` takes them. The parquet file carries the frame and the units in
its schema metadata.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gpmform._files import atomic_path, write_text

from .common import ExportError, ExportResult, check_finite, needs
from .curves import PlanCurves
from .frames import enu_to_ned, yaw_enu_to_ned

__all__ = ["COLUMNS", "UNITS", "setpoint_table", "write_csv", "write_parquet"]

COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "yaw_rate", "thrust")
UNITS = ("s", "m", "m", "m", "m/s", "m/s", "m/s", "m/s^2", "m/s^2", "m/s^2", "rad", "rad/s", "N")


def setpoint_table(plan, rate_hz: float, frame: str = "enu") -> tuple[list[str], np.ndarray]:
    """Vehicle names (one per row) and the numeric columns :data:`COLUMNS`, shape (V N, 13)."""
    if frame not in ("enu", "ned"):
        raise ExportError(f"--frame must be 'enu' or 'ned' (got {frame!r})")
    curves = PlanCurves(plan)
    t = curves.grid(rate_hz)
    s = curves(t)
    p, v, a, yaw, yr = s.position, s.velocity, s.acceleration, s.yaw, s.yaw_rate
    if frame == "ned":
        p, v, a = enu_to_ned(p), enu_to_ned(v), enu_to_ned(a)
        yaw, yr = yaw_enu_to_ned(yaw), -yr
    n_v = plan.n_vehicles
    tt = np.broadcast_to(t, (n_v, t.size))[..., None]
    block = np.concatenate((tt, p, v, a, yaw[..., None], yr[..., None], s.thrust[..., None]), 2)
    check_finite(plan, "setpoints", block)
    names = [n for n in plan.vehicle_names for _ in range(t.size)]
    return names, block.reshape(-1, len(COLUMNS))


def _notes(frame: str, rate_hz: float) -> list[str]:
    axes = (
        "ENU (x East, y North, z Up; yaw from East, counter-clockwise)"
        if frame == "enu"
        else "NED (x North, y East, z Down; yaw from North, clockwise)"
    )
    return [
        f"frame {axes}, origin the plan's world origin; {rate_hz:g} Hz",
        "lost: attitude and the individual moments (the controller of the vehicle makes its "
        "own); thrust is the planner's collective U1 in its own model",
    ]


def write_csv(plan, out: Path, *, rate_hz: float, frame: str = "enu") -> ExportResult:
    names, data = setpoint_table(plan, rate_hz, frame)
    lines = [",".join(("vehicle", *COLUMNS))]
    row = ",".join(["%.10g"] * len(COLUMNS))
    lines.extend(f"{n}," + row % tuple(r) for n, r in zip(names, data.tolist(), strict=True))
    write_text(out, "\n".join(lines) + "\n")
    return ExportResult("csv", [out], _notes(frame, rate_hz), {"rows": len(names)})


def write_parquet(plan, out: Path, *, rate_hz: float, frame: str = "enu") -> ExportResult:
    pa = needs("pyarrow", "export", "--format parquet")
    pq = needs("pyarrow.parquet", "export", "--format parquet")
    names, data = setpoint_table(plan, rate_hz, frame)
    cols = {"vehicle": pa.array(names, type=pa.string())}
    for j, c in enumerate(COLUMNS):
        cols[c] = pa.array(np.ascontiguousarray(data[:, j]), type=pa.float64())
    meta = {
        "gpmform.frame": frame.upper(),
        "gpmform.units": ",".join(f"{c}={u}" for c, u in zip(COLUMNS, UNITS, strict=True)),
        "gpmform.rate_hz": f"{rate_hz:g}",
        "gpmform.scenario": plan.scenario.name,
    }
    table = pa.table(cols).replace_schema_metadata(meta)
    with atomic_path(Path(out)) as tmp:
        pq.write_table(table, str(tmp))
    return ExportResult("parquet", [Path(out)], _notes(frame, rate_hz), {"rows": len(names)})
