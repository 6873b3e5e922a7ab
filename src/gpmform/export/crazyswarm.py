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

import numpy as np

from gpmform._files import write_text

from .common import ExportError, ExportResult, check_finite, check_folder_out, staged_folder
from .curves import PlanCurves

__all__ = ["FitResult", "fit_vehicle", "header", "write_crazyswarm"]

#: Length [s] of the first pieces, before halving where the fit is off.
START_PIECE_S = 2.0
#: Default position tolerance [m] of the fit (the Crazyflie stores float32 coefficients,
#: about 1e-4 m at 1 km from the origin, far below it).
DEFAULT_TOLERANCE_M = 0.005
#: Yaw tolerance [rad] of the fit.
YAW_TOLERANCE_RAD = 0.005
#: Firmware trajectory memory of a Crazyflie 2.x: 4096 bytes, 132 per uncompressed piece.
CRAZYFLIE_MAX_PIECES = 31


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


def fit_vehicle(curves: PlanCurves, vehicle: int, tol_m: float) -> FitResult:
    """Fit one vehicle of ``curves`` to ``tol_m`` (see the module doc)."""
    t = np.asarray(curves.plan.t, dtype=float)
    m = t.size
    fine = np.empty(2 * m - 1)
    fine[0::2], fine[1::2] = t, 0.5 * (t[:-1] + t[1:])
    ref = curves(fine)
    want = np.column_stack((ref.position[vehicle], np.unwrap(ref.yaw[vehicle])))  # (F, 4)
    jerk = curves.jerk(t)[vehicle]
    s = curves(t)
    yaw = np.unwrap(s.yaw[vehicle])
    # derivatives 0..3 at every sample, (M, 4, 4): [pos|yaw] x order
    d = np.empty((m, 4, 4))
    d[:, 0] = np.column_stack((s.position[vehicle], yaw))
    d[:, 1] = np.column_stack((s.velocity[vehicle], s.yaw_rate[vehicle]))
    d[:, 2] = np.column_stack((s.acceleration[vehicle], s.rates[vehicle, :, 11]))
    d[:, 3] = np.column_stack((jerk[:, 3:6], jerk[:, 11]))
    step = max(1, int(round(START_PIECE_S / (t[1] - t[0]))))
    knots = np.unique(np.append(np.arange(0, m, step), m - 1))
    while True:
        a, b = knots[:-1], knots[1:]
        coef = _septic(t[b] - t[a], d[a], d[b])
        piece = np.clip(
            np.searchsorted(2 * knots, np.arange(fine.size), side="right") - 1, 0, a.size - 1
        )
        got = _polyval(coef[piece], fine - t[a][piece])
        dev_p = np.linalg.norm(got[:, 0:3] - want[:, 0:3], axis=1)
        dev_y = np.abs(got[:, 3] - want[:, 3])
        bad_p = np.zeros(a.size)
        bad_y = np.zeros(a.size)
        np.maximum.at(bad_p, piece, dev_p)
        np.maximum.at(bad_y, piece, dev_y)
        split = ((bad_p > tol_m) | (bad_y > YAW_TOLERANCE_RAD)) & (b - a > 1)
        if not split.any():
            break
        knots = np.unique(np.concatenate((knots, (a[split] + b[split]) // 2)))
    return FitResult(t[knots], coef, float(dev_p.max()), float(dev_y.max()))


def write_crazyswarm(plan, out: Path, *, tolerance_m: float = DEFAULT_TOLERANCE_M) -> ExportResult:
    if not (np.isfinite(tolerance_m) and tolerance_m > 0):
        raise ExportError(f"--tolerance must be a positive length in metres (got {tolerance_m!r})")
    out = check_folder_out(out, "*.csv")
    curves = PlanCurves(plan)
    texts, metrics = {}, {}
    for i, name in enumerate(plan.vehicle_names):
        fit = fit_vehicle(curves, i, tolerance_m)
        rows = fit.rows()
        dev = (fit.max_position_deviation_m, fit.max_yaw_deviation_rad)
        check_finite(plan, f"polynomial pieces of {name}", rows, np.array(dev))
        texts[name] = (
            header() + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n"
        )
        metrics[name] = {
            "pieces": fit.n_pieces,
            "max_position_deviation_m": fit.max_position_deviation_m,
            "max_yaw_deviation_rad": fit.max_yaw_deviation_rad,
        }
    with staged_folder(out) as stage:
        for name, text in texts.items():
            write_text(stage / f"{name}.csv", text)
    files = [out / f"{name}.csv" for name in texts]
    worst = max(v["max_position_deviation_m"] for v in metrics.values())
    most = max(v["pieces"] for v in metrics.values())
    notes = [
        "frame ENU of the plan (x East, y North, z Up; yaw from East, counter-clockwise), "
        "origin the plan's world origin",
        f"degree-7 pieces continuous to the jerk at joins; max position deviation "
        f"{worst * 1000:.2f} mm (tolerance {tolerance_m * 1000:g} mm) on a "
        f"{2 / (plan.t[1] - plan.t[0]):g} Hz grid",
        "lost: attitude and thrust (the Crazyflie's controller makes its own from the "
        "polynomial's derivatives)",
    ]
    if most > CRAZYFLIE_MAX_PIECES:
        notes.append(
            f"{most} pieces: more than the {CRAZYFLIE_MAX_PIECES} that fit a Crazyflie 2.x's "
            "4 KB trajectory memory uncompressed; upload in parts or use a looser --tolerance"
        )
    return ExportResult("crazyswarm", files, notes, metrics)
