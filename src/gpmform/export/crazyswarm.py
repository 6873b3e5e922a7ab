"""Crazyswarm / Crazyflie piecewise polynomial trajectories (``uav_trajectory`` CSV).

One file per vehicle, one row per piece: ``Duration`` [s] then the eight coefficients of
x, y, z [m] and yaw [rad] in ascending powers of the time since the piece's start (the
layout Crazyswarm's ``uav_trajectory.Trajectory.loadcsv`` reads and
``cf.uploadTrajectory`` sends to the firmware's ``poly4d`` pieces).

Fit: each piece is the degree-7 Hermite interpolant of the plan's position, velocity,
acceleration and jerk (and yaw, its rate, acceleration and jerk) at both of its ends, so
position is continuous to the jerk (C3) at every join, and the knots are the plan's own
samples. Pieces start 2 s long and are halved where the polynomial leaves the plan by
more than the tolerance anywhere on the sample grid or between samples; the deviation
reported is the maximum over that grid (twice the plan's sample rate). Frame: the plan's
ENU world frame, yaw from East counter-clockwise (Crazyswarm's convention too).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gpmform._files import write_text

from . import crazyflie as cf
from .common import ExportError, ExportResult, check_finite, check_folder_out, staged_folder
from .curves import PlanCurves

__all__ = ["FitResult", "fit_vehicle", "fit_vehicles", "header", "write_crazyswarm"]

#: Length [s] of the first pieces, before halving where the fit is off.
START_PIECE_S = 2.0
#: Default position tolerance [m] of the fit (the Crazyflie stores float32 coefficients,
#: about 1e-4 m at 1 km from the origin, far below it).
DEFAULT_TOLERANCE_M = 0.005
#: Yaw tolerance [rad] of the fit.
YAW_TOLERANCE_RAD = 0.005


def header() -> str:
    cols = ["Duration"] + [f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)]
    return ",".join(cols)


def _septic(dt: np.ndarray, d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """Coefficients (P, D, 8), ascending powers of local time, of the degree-7 polynomials
    on pieces of lengths ``dt`` (P,) with derivatives 0..3 ``d0`` at the start and ``d1``
    at the end (each (P, 4, D))."""
    fact = np.array([math.factorial(k) for k in range(8)], dtype=float)
    scale = dt[:, None] ** np.arange(4)[None, :]  # T^k, (P, 4)
    b = np.zeros((dt.size, d0.shape[2], 8))
    b[..., 0:4] = np.transpose(d0 * (scale / fact[:4])[..., None], (0, 2, 1))
    # falling factorials n!/(n-k)! for the end conditions on the normalised interval
    ff = np.array([[fact[n] / fact[n - k] if n >= k else 0.0 for n in range(8)] for k in range(4)])
    rhs = np.transpose(d1 * scale[..., None], (0, 2, 1)) - b[..., 0:4] @ ff[:, 0:4].T
    b[..., 4:8] = rhs @ np.linalg.inv(ff[:, 4:8]).T
    return b / dt[:, None, None] ** np.arange(8)


def _polyval(coef: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate coefficients (N, D, 8) at local times tau (N,): (N, D)."""
    out = coef[..., 7]
    for k in range(6, -1, -1):
        out = out * tau[:, None] + coef[..., k]
    return out


class FitResult:
    """One vehicle's fit: knot times (P + 1,), coefficients (P, 4, 8) for x, y, z, yaw,
    and the maximum deviations over the check grid."""

    def __init__(self, knots: np.ndarray, coef: np.ndarray, dev_m: float, dev_yaw: float):
        self.knots, self.coef = knots, coef
        self.max_position_deviation_m = dev_m
        self.max_yaw_deviation_rad = dev_yaw

    @property
    def n_pieces(self) -> int:
        return int(self.coef.shape[0])

    def rows(self) -> np.ndarray:
        """The CSV rows: duration then 32 coefficients, shape (P, 33)."""
        return np.column_stack((np.diff(self.knots), self.coef.reshape(self.n_pieces, 32)))


def fit_vehicles(
    curves: PlanCurves,
    tol_m: float,
    *,
    vehicles: list[int] | None = None,
    start_piece_s: float = START_PIECE_S,
) -> list[FitResult]:
    """Fit ``vehicles`` (default all) of ``curves`` to ``tol_m`` on common knots.

    A piece is halved when any of the vehicles leaves the tolerance on it, so every
    vehicle has the same piece durations: a broadcast ``startTrajectory`` then starts the
    same stretch of mission time on all of them (see the module doc for the fit).
    ``start_piece_s`` [s] is the length of the first pieces in the plan's time.
    """
    idx = list(range(curves.plan.n_vehicles)) if vehicles is None else list(vehicles)
    n_v = len(idx)
    t = np.asarray(curves.plan.t, dtype=float)
    m = t.size
    fine = np.empty(2 * m - 1)
    fine[0::2], fine[1::2] = t, 0.5 * (t[:-1] + t[1:])
    ref = curves(fine)
    yaw_f = np.unwrap(ref.yaw[idx], axis=1)
    want = np.concatenate((ref.position[idx], yaw_f[..., None]), axis=2)  # (V, F, 4)
    jerk = curves.jerk(t)[idx]
    s = curves(t)
    yaw = np.unwrap(s.yaw[idx], axis=1)
    # derivatives 0..3 at every sample, (M, order, V * 4): order x [pos|yaw] per vehicle
    d: np.ndarray = np.empty((m, 4, n_v, 4))
    d[:, 0] = np.moveaxis(np.concatenate((s.position[idx], yaw[..., None]), axis=2), 0, 1)
    vel = np.concatenate((s.velocity[idx], s.yaw_rate[idx][..., None]), axis=2)
    acc = np.concatenate((s.acceleration[idx], s.rates[idx][..., 11:12]), axis=2)
    jrk = np.concatenate((jerk[..., 3:6], jerk[..., 11:12]), axis=2)
    d[:, 1], d[:, 2], d[:, 3] = (np.moveaxis(a, 0, 1) for a in (vel, acc, jrk))
    d = d.reshape(m, 4, 4 * n_v)
    step = max(1, int(round(start_piece_s / (t[1] - t[0]))))
    knots = np.unique(np.append(np.arange(0, m, step), m - 1))
    while True:
        a, b = knots[:-1], knots[1:]
        coef = _septic(t[b] - t[a], d[a], d[b])  # (P, 4V, 8)
        piece = np.clip(
            np.searchsorted(2 * knots, np.arange(fine.size), side="right") - 1, 0, a.size - 1
        )
        got = _polyval(coef[piece], fine - t[a][piece]).reshape(fine.size, n_v, 4)
        err = got - np.moveaxis(want, 0, 1)  # (F, V, 4)
        dev_p = np.linalg.norm(err[..., 0:3], axis=2)  # (F, V)
        dev_y = np.abs(err[..., 3])
        bad_p = np.zeros(a.size)
        bad_y = np.zeros(a.size)
        np.maximum.at(bad_p, piece, dev_p.max(axis=1))
        np.maximum.at(bad_y, piece, dev_y.max(axis=1))
        split = ((bad_p > tol_m) | (bad_y > YAW_TOLERANCE_RAD)) & (b - a > 1)
        if not split.any():
            break
        knots = np.unique(np.concatenate((knots, (a[split] + b[split]) // 2)))
    coef = coef.reshape(a.size, n_v, 4, 8)
    return [
        FitResult(t[knots], coef[:, j], float(dev_p[:, j].max()), float(dev_y[:, j].max()))
        for j in range(n_v)
    ]


def fit_vehicle(curves: PlanCurves, vehicle: int, tol_m: float) -> FitResult:
    """Fit one vehicle of ``curves`` to ``tol_m`` alone (its own knots)."""
    return fit_vehicles(curves, tol_m, vehicles=[vehicle])[0]


def _to_room(coef: np.ndarray, placement) -> np.ndarray:
    """Pieces (..., 4, 8) in plan units and local plan time into the room frame and room
    time: x'(u) = s x(u / tau) + shift for x, y, z and yaw'(u) = yaw(u / tau)."""
    s, tau = placement.scale, placement.time_scale
    out = np.array(coef, dtype=float)
    powers = tau ** -np.arange(8)
    out[..., 0:3, :] *= s * powers
    out[..., 3, :] *= powers
    out[..., 0:3, 0] += np.asarray(placement.shift)
    return out


def _lead(state: np.ndarray, *, into: bool) -> tuple[np.ndarray, float] | None:
    """A degree-7 piece per vehicle from rest to ``state`` (``into``) or from ``state`` to
    rest: (V, 4, 8) and its duration [s], or None when ``state`` is at rest.

    ``state`` (V, 4, 4): vehicle x derivative order 0..3 x (x, y, z, yaw). The rest point
    lies half the duration's worth of the velocity back (or ahead), so the lead flies at
    about half the speed; its duration is :data:`~.crazyflie.LEAD_MIN_S` or longer at
    :data:`~.crazyflie.LEAD_ACCEL_MPS2`.
    """
    speed = float(np.linalg.norm(state[:, 1, 0:3], axis=1).max())
    turn = float(np.abs(state[:, 1, 3]).max())
    if speed <= 0.01 and turn <= 0.01:
        return None
    dur = max(cf.LEAD_MIN_S, 2.0 * speed / cf.LEAD_ACCEL_MPS2)
    rest = np.zeros_like(state)
    rest[:, 0] = state[:, 0] + (-0.5 if into else 0.5) * dur * state[:, 1]
    d0, d1 = (rest, state) if into else (state, rest)
    return _septic(np.full(state.shape[0], dur), d0, d1), dur


def _derivs_at(coef: np.ndarray, tau: float) -> np.ndarray:
    """Derivatives 0..3 of pieces (V, 4, 8) at local time ``tau``: (V, 4 orders, 4)."""
    d = cf.poly_derivs(coef, np.array([tau]), 4)[..., 0]  # (order, V, 4)
    return np.moveaxis(d, 0, 1)


def _csv(rows: np.ndarray) -> str:
    return header() + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n"


#: What a crazyswarm export folder holds (an earlier one is replaced whole).
_MARKERS = ("*.csv", "chunks", "fly.py", "crazyflies.yaml", "schedule.json")


def write_crazyswarm(
    plan, out: Path, *, tolerance_m: float = DEFAULT_TOLERANCE_M, arena=None
) -> ExportResult:
    if not (np.isfinite(tolerance_m) and tolerance_m > 0):
        raise ExportError(f"--tolerance must be a positive length in metres (got {tolerance_m!r})")
    size = None if arena is None else cf.parse_arena(arena)
    out = check_folder_out(out, _MARKERS)
    curves = PlanCurves(plan)
    names = list(plan.vehicle_names)
    n_v = len(names)
    placement = cf.Placement() if size is None else cf.place(plan.states[..., 0:3], size)
    s, tau = placement.scale, placement.time_scale
    # fit in the plan's units so that the room's pieces start 2 s long and keep tolerance_m
    fits = fit_vehicles(curves, tolerance_m / s, start_piece_s=START_PIECE_S / tau)
    durations = tau * np.diff(fits[0].knots)
    coef = _to_room(np.stack([f.coef for f in fits]), placement)  # (V, P, 4, 8)
    dev = np.array([[f.max_position_deviation_m * s, f.max_yaw_deviation_rad] for f in fits])
    check_finite(plan, "polynomial pieces", coef, durations, dev)
    # lead-in from rest and lead-out to rest where the plan starts or ends moving
    lead_in = _lead(_derivs_at(coef[:, 0], 0.0), into=True)
    lead_out = _lead(_derivs_at(coef[:, -1], float(durations[-1])), into=False)
    f_coef, f_dur = [coef], [durations]
    if lead_in is not None:
        f_coef.insert(0, lead_in[0][:, None])
        f_dur.insert(0, np.array([lead_in[1]]))
    if lead_out is not None:
        f_coef.append(lead_out[0][:, None])
        f_dur.append(np.array([lead_out[1]]))
    flight = cf.Flight(
        names,
        np.concatenate(f_coef, axis=1),
        np.concatenate(f_dur),
        0.0 if lead_in is None else lead_in[1],
        placement,
    )
    t0 = float(plan.t[0])
    broken = cf.limit_violations(flight, t0)
    if size is not None and broken:
        raise ExportError(
            f"--arena {cf.fmt_arena(size)}: scaled by {s:.4g} (time by {tau:.4g}) the plan "
            f"breaks the Crazyflie's limits: {broken[0]}; give a larger room or a smaller plan"
        )
    chunks = cf.chunk_schedule(flight.durations, n_v)
    # take-off under the flight's start, landing under its end
    first = _derivs_at(flight.coef[:, 0], 0.0)[:, 0]  # (V, 4)
    last = _derivs_at(flight.coef[:, -1], float(flight.durations[-1]))[:, 0]
    if size is None:
        ground0 = np.asarray(plan.terrain.height(first[:, 0], first[:, 1]), float).ravel()
        ground1 = np.asarray(plan.terrain.height(last[:, 0], last[:, 1]), float).ravel()
        frame = "the plan's ENU frame (x East, y North, z Up) from its origin"
    else:
        ground0 = ground1 = np.zeros(n_v)
        frame = (
            f"the room's, origin at the centre of the floor of a {cf.fmt_arena(size)} m "
            f"arena; the plan scaled by {s:.6g} in position and {tau:.6g} in time"
        )
    initial = np.column_stack((first[:, 0:2], ground0))
    starts = np.concatenate(([0.0], np.cumsum(flight.durations)))
    texts = {}
    for i, name in enumerate(names):
        rows = np.column_stack((durations, coef[i].reshape(-1, 32)))
        texts[f"{name}.csv"] = _csv(rows)
    for k, (a, b) in enumerate(chunks):
        for i, c in enumerate(cf.cf_names(n_v)):
            rows = np.column_stack((flight.durations[a:b], flight.coef[i, a:b].reshape(-1, 32)))
            texts[f"chunks/{c}_{k:03d}.csv"] = _csv(rows)
    name = str(getattr(plan.scenario, "name", "plan"))
    texts["fly.py"] = cf.flight_script(
        name,
        names,
        [(starts[a], starts[b] - starts[a]) for a, b in chunks],
        first,
        last[:, 2],
        ground1,
        ground0,
        # scaled into a room the plan's lowest point is lifted off the floor
        # (crazyflie.place): the script takes off to it and lands from it again
        own_takeoff=size is None and plan.flight_span[0] > float(plan.t[0]),
        own_landing=size is None and plan.flight_span[1] < float(plan.t[-1]),
    )
    texts["crazyflies.yaml"] = cf.crazyflies_yaml(name, names, initial, frame)
    texts["schedule.json"] = cf.schedule_json(flight, chunks, initial)
    with staged_folder(out) as stage:
        (stage / "chunks").mkdir()
        for rel, text in texts.items():
            write_text(stage / rel, text)
    files = [out / rel for rel in texts]  # the vehicles' whole CSVs first
    metrics: dict[str, dict[str, Any]] = {
        n: {
            "pieces": int(durations.size),
            "max_position_deviation_m": float(dev[i, 0]),
            "max_yaw_deviation_rad": float(dev[i, 1]),
        }
        for i, n in enumerate(names)
    }
    most = max(b - a for a, b in chunks)
    metrics["flight"] = {
        "chunks": len(chunks),
        "pieces": int(flight.durations.size),
        "most_pieces_per_upload": most,
        "most_bytes_per_upload": most * cf.PIECE_BYTES,
        "duration_s": float(starts[-1]),
        "lead_in_s": flight.lead_in_s,
        "scale": s,
        "time_scale": tau,
        "limits_broken": broken,
    }
    worst = float(dev[:, 0].max())
    notes = [
        f"frame {frame}; yaw from East, counter-clockwise",
        f"degree-7 pieces continuous to the jerk at joins, common to all vehicles; max "
        f"position deviation {worst * 1000:.2f} mm (tolerance {tolerance_m * 1000:g} mm) on a "
        f"{2 / (plan.t[1] - plan.t[0]):g} Hz grid of the plan",
        f"{durations.size} pieces per vehicle in {len(chunks)} uploads of at most {most} "
        f"({most * cf.PIECE_BYTES} bytes; the Crazyflie's trajectory memory holds "
        f"{cf.TRAJECTORY_MEMORY_BYTES}, two halves of {cf.PIECES_PER_HALF} pieces flown and "
        f"filled in turn): fly.py flies them back to back, {starts[-1]:.1f} s",
        "lost: attitude and thrust (the Crazyflie's controller makes its own from the "
        "polynomial's derivatives)",
    ]
    if lead_in is not None or lead_out is not None:
        notes.append(
            "the plan starts or ends moving: a lead-in piece from rest and a lead-out piece "
            "to rest are added to the uploads"
        )
    if broken:
        notes.append(
            "not a Crazyflie flight as exported: " + "; ".join(broken[:2]) + "; scale it into "
            "a room with --arena X,Y,Z"
        )
    return ExportResult("crazyswarm", files, notes, metrics)
