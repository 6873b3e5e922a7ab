"""An independent checker of a plan folder written by ``gpmform plan SCENARIO --out DIR``.

It reads ``scenario.toml``, ``summary.json`` and ``trajectory.csv`` and re-derives every
quantity it checks from the documentation (``docs/scenario.md``, ``docs/model.md``): the
defaults of a partial scenario, the terrain z = z1 + z2, the keep-out cylinders derived from
the peaks, the formation slots and frames, the reference heading. It does **not** import
gpmform (not even indirectly): only the standard library and NumPy, so a mistake in the
planner's own verification cannot hide the same mistake here.

Where the documentation does not pin a definition down, the source was read and the
definition re-implemented here; each such place carries a comment "docs/... does not say
...; from the definition ...".

API::

    check_plan_folder(folder, *, tol=None, require_verified=True) -> list[str]

every violation as one line ``"<check>: <vehicle>: <what> at t = ... s (<n> of <M>
samples)"``; an empty list means the plan passes. Command line::

    python tests/corpus/csvcheck.py FOLDER... [--allow-unverified]

prints the violations (or ``FOLDER: ok``) and exits 1 if any folder has one.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["COLUMNS", "DEFAULT_TOL", "check_plan_folder", "keepouts", "main", "terrain_exact"]

#: the columns of trajectory.csv, in order (docs/quickstart.md; units: SI, angles in rad)
COLUMNS = (
    "vehicle",
    "t",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "phi",
    "theta",
    "psi",
    "phi_dot",
    "theta_dot",
    "psi_dot",
    "U1",
    "U2",
    "U3",
    "U4",
    "omega1",
    "omega2",
    "omega3",
    "omega4",
)
_COL = {c: i - 1 for i, c in enumerate(COLUMNS)}  # index in the numeric block (no vehicle)

#: half a unit in the 10th significant digit: trajectory.csv writes ``%.10g`` numbers
#: (src/gpmform/planfolder.py; docs/quickstart.md does not give the precision), so a value
#: v is read back within 5e-10 |v|
CSV_ROUNDING = 5e-10

# ---------------------------------------------------------------------- tolerances
#: The tolerances of each check. ``None`` entries are taken from the scenario's
#: [verification] table (the verification's own thresholds); the rest are stated here.
DEFAULT_TOL: dict[str, float | None] = {
    # state and control bounds (speed, angles in rad, rates in rad/s, U1..U4, the ceiling
    # in m, rotor thrust in N): the verification's verification.max_bound_violation
    # (default 1e-3 SI); the CSV's rounding (5e-10 relative) is far below it
    "bound": None,
    # clearances (terrain, keep-outs) and separation [m]: the verification compares these
    # with their thresholds exactly; this absorbs the CSV's rounding of the positions
    # (5e-10 relative: 6e-7 m at 1200 m), plus 4 roundings of the largest coordinate
    "clearance": 1e-6,
    # per-axis formation error [m]: verification.max_formation_error_m (default 0.1),
    # plus the clearance tolerance above for the rounding of the two positions
    "formation": None,
    # distance of the end from the goal [m]: verification.max_terminal_error_m (0.05),
    # plus the clearance tolerance above
    "terminal": None,
    # finite differences: the base is verification.max_dynamics_residual (default 0.05,
    # m/s and rad/s): the verification allows the derivative of the position polynomial to
    # differ from the velocity state by that much (its kinematic rows)
    "fd_base": None,
    # ... plus this many times the central difference's truncation error h^2/6 |x'''|,
    # |x'''| estimated from the second difference of the rate column at the sample (and
    # its neighbours). 2, not 1: where the plan's acceleration jumps at a mesh boundary
    # within +-h the true error is h|da|/4 while the estimate gives h|da|/6
    "fd_factor": 2.0,
    # time grid [s]: uniform steps, the start at 0, the end at mission.duration_s
    "time": 1e-6,
    # the rotor speeds against the inverse mixer of U1..U4 [N of rotor thrust, k_T w^2]
    "mixer": 1e-6,
}


# ---------------------------------------------------------------------- defaults
# docs/scenario.md (every key optional; these are its defaults, the seed's Table 1 and 2)
_MISSION = {
    "duration_s": 350.0,
    "start_m": [20.0, 20.0, 2.0],
    "start_velocity_mps": [2.0, 0.0, 0.0],
    "start_attitude_deg": [60.0, 0.0, 0.0],
    "start_rates_degps": [0.0, 0.0, 0.0],
    "goal_m": [1200.0, 1200.0, 2.0],
    "goal_hover": True,
    "takeoff": False,
    "landing": False,
}
#: docs/scenario.md, mission.takeoff / landing: a phase's default length is
#: max(5 s, 3 max(h, d) / limits.velocity_mps) for a climb or descent of h and d across
GROUND_PHASE_MIN_S, GROUND_PHASE_SLACK = 5.0, 3.0
_FORMATION = {
    "shape": "triangle",
    "rows": [1, 2, 3],
    "n_vehicles": 6,
    "spacing_m": 8.0,
    "offsets_m": None,
    "heading_deg": "track",
    "frame": "world",
    "min_separation_m": 3.0,
    "scale_min": 1.0,
}
_LIMITS = {
    "velocity_mps": 5.0,
    "roll_deg": 180.0,
    "pitch_deg": 60.0,
    "yaw_deg": 60.0,
    "rate_radps": 1.7,
    "u1_N": [0.0, 12.03],
    "u2_Nm": 0.67,
    "u3_Nm": 0.67,
    "u4_Nm": 0.2,
    "ceiling_m": 10.0,
    "ground_clearance_m": 0.5,
    "safety_distance_m": 2.0,
}
_VEHICLE = {"arm_m": 0.075, "k_thrust": 1.105e-5, "k_torque": 1.779e-7}
_BASE = {
    **{k: 1.0 for k in "abcdefg"},
    "length_scale_m": 100.0,
    "amplitude_m": 0.25,
    "smooth_eps": 1e-3,
}
_VERIFICATION = {
    "samples_per_second": 20.0,
    "max_dynamics_residual": 0.05,
    "max_bound_violation": 1e-3,
    "max_formation_error_m": 0.1,
    "max_terminal_error_m": 0.05,
}

#: the vee and echelon arms are swept this far back (docs/scenario.md, formation.shape)
_ARM_SWEEP_DEG = 45.0


def _section(d: Mapping[str, Any], name: str, defaults: Mapping[str, Any]) -> dict[str, Any]:
    table = d.get(name, {})
    if not isinstance(table, Mapping):
        raise ValueError(f"[{name}] is not a table")
    return {**defaults, **table}


# ---------------------------------------------------------------------- terrain
def _base_inner(x: np.ndarray, y: np.ndarray, b: Mapping[str, float], eps_r: float) -> np.ndarray:
    """u of docs/model.md section 3: sin(y' + a) + b sin(x') + c cos(d r') + e cos(y')
    + f sin(g r'), x' = x/L, y' = y/L, r' = sqrt(x'^2 + y'^2 + eps_r^2)."""
    xs, ys = x / b["length_scale_m"], y / b["length_scale_m"]
    r = np.sqrt(xs * xs + ys * ys + eps_r**2)
    return (
        np.sin(ys + b["a"])
        + b["b"] * np.sin(xs)
        + b["c"] * np.cos(b["d"] * r)
        + b["e"] * np.cos(ys)
        + b["f"] * np.sin(b["g"] * r)
    )


def _base_exact(x: np.ndarray, y: np.ndarray, b: Mapping[str, float]) -> np.ndarray:
    """The seed's z1 = A |u| with the bare radius (docs/model.md: the verification's)."""
    return b["amplitude_m"] * np.abs(_base_inner(x, y, b, 0.0))


def _base_smooth(x: np.ndarray, y: np.ndarray, b: Mapping[str, float]) -> np.ndarray:
    """The optimiser's z1 = A sqrt(u^2 + eps^2), r' smoothed by eps too."""
    eps = b["smooth_eps"]
    u = _base_inner(x, y, b, eps)
    return b["amplitude_m"] * np.sqrt(u * u + eps**2)


def _peak(x: np.ndarray, y: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """h exp(-((x - x_i)/sx)^2 - ((y - y_i)/sy)^2) (docs/scenario.md, [terrain])."""
    qx = (x - p["x_m"]) / p["sigma_x_m"]
    qy = (y - p["y_m"]) / p["sigma_y_m"]
    return p["height_m"] * np.exp(-(qx * qx) - qy * qy)


def _terrain_tables(scenario: Mapping[str, Any]) -> tuple[dict[str, float], list[dict]]:
    terrain = scenario.get("terrain", {})
    base = {**_BASE, **terrain.get("base", {})}
    peaks = [dict(p) for p in terrain.get("peaks", [])]
    return base, peaks


def terrain_exact(scenario: Mapping[str, Any], x: Any, y: Any) -> np.ndarray:
    """z1 + z2 with the exact |.| [m]: the surface the verification measures clearance
    from (docs/model.md, "Verification": "clearances use the *exact* terrain |.|")."""
    base, peaks = _terrain_tables(scenario)
    x, y = np.asarray(x, float), np.asarray(y, float)
    z = _base_exact(x, y, base)
    for p in peaks:
        z = z + _peak(x, y, p)
    return z


@dataclass(frozen=True)
class KeepOutCylinder:
    x_m: float
    y_m: float
    radius_m: float
    peak_index: int


def keepouts(scenario: Mapping[str, Any]) -> list[KeepOutCylinder]:
    """The keep-out cylinders of the scenario's peaks (docs/model.md section 3).

    The scenario schema has no explicit keep-out list (docs/scenario.md: "computed, not
    written in the file"; [terrain] takes only ``base`` and ``peaks``), so these are all.
    """
    base, peaks = _terrain_tables(scenario)
    h_c = float(_section(scenario, "limits", _LIMITS)["ceiling_m"])
    s = 1.0 + abs(base["b"]) + abs(base["c"]) + abs(base["e"]) + abs(base["f"])
    bound = base["amplitude_m"] * math.sqrt(s * s + base["smooth_eps"] ** 2)
    if not h_c > bound:
        raise ValueError(f"limits.ceiling_m = {h_c:g} does not exceed the base bound {bound:g}")
    out = []
    for i, pk in enumerate(peaks):
        s_max = max(pk["sigma_x_m"], pk["sigma_y_m"])
        r_ell = 0.0
        if pk["height_m"] > h_c - bound:
            r_ell = s_max * math.sqrt(math.log(pk["height_m"] / (h_c - bound)))
        r_search = max(3 * r_ell, r_ell + 3 * s_max)
        # docs/model.md says "a polar grid (240 x 180) around each peak out to
        # max(3R_ell, R_ell + 3 sigma_max)" but not its layout; from the definition
        # (Terrain.keepouts): 240 radii from 0 to that radius, both included (the "radial
        # step" is r_search / 239), and 180 angles 2 pi k / 180
        r = np.linspace(0.0, r_search, 240)
        th = np.linspace(0.0, 2 * math.pi, 180, endpoint=False)
        rr, tt = np.meshgrid(r, th)
        xs, ys = pk["x_m"] + rr * np.cos(tt), pk["y_m"] + rr * np.sin(tt)
        contrib = np.stack([_peak(xs, ys, q) for q in peaks])
        z2 = contrib.sum(axis=0)
        # docs/model.md says "the exact surface is also sampled"; from the definition a
        # point counts as above the ceiling where the exact or the smooth surface reaches it
        # (the larger of the two, >=)
        z = np.maximum(_base_exact(xs, ys, base), _base_smooth(xs, ys, base)) + z2
        above = (z >= h_c) & (np.argmax(contrib, axis=0) == i)
        r_num = float(rr[above].max()) + r[1] if np.any(above) else 0.0
        radius = max(r_ell, r_num)
        if radius > 0.0:
            out.append(KeepOutCylinder(pk["x_m"], pk["y_m"], radius, i))
    return out


# ---------------------------------------------------------------------- formation
def _slots(fm: Mapping[str, Any]) -> np.ndarray:
    """The slots r_i (x forward, y left, z up) of every vehicle, the leader's (0) first.

    docs/scenario.md names the shapes (triangle rows with the leader at the apex and every
    neighbour pair spacing_m apart; line abreast with the leader in the middle; column in
    file; vee with two arms and echelon with one arm to the right, swept 45 deg back,
    spacing_m along the arm; diamond of 4) but not which follower takes which slot, nor the
    diamond's geometry. From the definition (formation_slots): a triangle row of n holds
    y = (j - (n - 1)/2) spacing for j = 0..n-1 (right to left), rows spacing sqrt(3)/2
    apart; line and vee followers alternate left then right, j = 1, 1, 2, 2, ...; the
    diamond is the leader, two wings at (-h, +-s/2) (left first) and a tail at (-2h, 0),
    h = s sqrt(3)/2.
    """
    s = float(fm["spacing_m"])
    shape = fm["shape"]
    if shape == "triangle":
        out = []
        for r, n in enumerate(fm["rows"]):
            back = r * s * math.sqrt(3.0) / 2.0
            out.extend((-back, (j - (n - 1) / 2.0) * s, 0.0) for j in range(n))
        return np.array(out, dtype=float)
    if shape == "offsets":
        return np.vstack([np.zeros(3), np.asarray(fm["offsets_m"], float).reshape(-1, 3)])
    if shape == "diamond":
        h = s * math.sqrt(3.0) / 2.0
        return np.array([(0, 0, 0), (-h, s / 2, 0), (-h, -s / 2, 0), (-2 * h, 0, 0)], float)
    sweep = math.radians(_ARM_SWEEP_DEG)
    out = [(0.0, 0.0, 0.0)]
    for k in range(1, int(fm["n_vehicles"])):
        j = (k + 1) // 2
        side = 1.0 if k % 2 else -1.0
        if shape == "line":
            out.append((0.0, side * j * s, 0.0))
        elif shape == "column":
            out.append((-k * s, 0.0, 0.0))
        elif shape == "vee":
            out.append((-j * s * math.cos(sweep), side * j * s * math.sin(sweep), 0.0))
        elif shape == "echelon":
            out.append((-k * s * math.cos(sweep), -k * s * math.sin(sweep), 0.0))
        else:
            raise ValueError(f"unknown formation.shape {shape!r}")
    return np.array(out, dtype=float)


def _reference_heading(mission: Mapping[str, Any], fm: Mapping[str, Any]) -> float:
    """chi_ref [rad]: formation.heading_deg, or "track" = the start -> goal bearing."""
    if fm["heading_deg"] == "track":
        d = np.subtract(mission["goal_m"], mission["start_m"])
        return math.atan2(d[1], d[0])
    return math.radians(float(fm["heading_deg"]))


def _rotate(chi: Any, r: np.ndarray) -> np.ndarray:
    """R_z(chi) r for chi of shape (M,) (or a float) and one slot r: shape (M, 3)."""
    c, s = np.cos(chi), np.sin(chi)
    return np.stack(
        np.broadcast_arrays(c * r[0] - s * r[1], s * r[0] + c * r[1], r[2] + 0.0 * c), axis=-1
    )


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    w = np.mod(a + math.pi, 2 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


# ---------------------------------------------------------------------- reading
def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """(vehicle names in file order, data (V, M, 21) without the vehicle column)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != COLUMNS:
            raise ValueError(f"header is {header!r}, expected {','.join(COLUMNS)}")
        blocks: dict[str, list[list[float]]] = {}
        order: list[str] = []
        last = None
        for n, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(COLUMNS):
                raise ValueError(f"line {n} has {len(row)} fields, expected {len(COLUMNS)}")
            name = row[0]
            if name != last:
                if name in blocks:
                    raise ValueError(f"line {n}: vehicle {name!r} has a second block of rows")
                blocks[name] = []
                order.append(name)
                last = name
            try:
                blocks[name].append([float(v) for v in row[1:]])
            except ValueError as exc:
                raise ValueError(f"line {n}: {exc}") from None
    if not order:
        raise ValueError("no rows")
    sizes = {len(b) for b in blocks.values()}
    if len(sizes) != 1:
        counts = ", ".join(f"{k} {len(v)}" for k, v in blocks.items())
        raise ValueError(f"the vehicles have different numbers of rows ({counts})")
    return order, np.array([blocks[k] for k in order], dtype=float)


def _vehicle_count(fm: Mapping[str, Any]) -> int:
    if fm["shape"] == "triangle":
        return int(sum(fm["rows"]))
    if fm["shape"] == "offsets":
        return len(fm["offsets_m"] or ()) + 1
    if fm["shape"] == "diamond":
        return 4
    return int(fm["n_vehicles"])


# ---------------------------------------------------------------------- reporting
class _Report:
    def __init__(self, names: list[str], t: np.ndarray, lines: list[str]) -> None:
        self.names, self.t, self.lines = names, t, lines

    def add(self, line: str) -> None:
        self.lines.append(line)

    def worst(
        self, check: str, who: str, excess: np.ndarray, describe: Any, idx: np.ndarray | None = None
    ) -> None:
        """One line for the samples where ``excess`` > 0 (NaN counts as a violation):
        ``describe(k)`` words the worst sample k. ``idx`` maps positions to samples."""
        excess = np.asarray(excess, float)
        bad = ~(excess <= 0.0)
        if not np.any(bad):
            return
        pos = int(np.argmax(np.where(np.isnan(excess), np.inf, excess)))
        k = int(pos if idx is None else idx[pos])
        n, m = int(bad.sum()), excess.size
        self.add(f"{check}: {who}: {describe(k)} at t = {self.t[k]:.3f} s ({n} of {m} samples)")


def _g(v: float) -> str:
    return f"{v:.6g}"


# ---------------------------------------------------------------------- the checks
def check_plan_folder(
    folder: str | Path, *, tol: Mapping[str, float] | None = None, require_verified: bool = True
) -> list[str]:
    """Every violation found in the plan folder, as one line each (empty list: it passes).

    Parameters
    ----------
    folder : path
        A folder written by ``gpmform plan SCENARIO --out DIR``: ``scenario.toml``,
        ``summary.json`` and ``trajectory.csv`` are read.
    tol : mapping, optional
        Overrides of :data:`DEFAULT_TOL` by key (``bound``, ``clearance``, ``formation``,
        ``terminal``, ``fd_base``, ``fd_factor``, ``time``, ``mixer``); the others keep
        their defaults (from the scenario's [verification] table where ``None``).
    require_verified : bool
        Also require ``summary.json`` ``status == "verified"``.
    """
    folder = Path(folder)
    unknown = set(tol or {}) - set(DEFAULT_TOL)
    if unknown:
        raise ValueError(f"unknown tolerance keys {sorted(unknown)}; use {sorted(DEFAULT_TOL)}")
    try:
        scenario = tomllib.loads((folder / "scenario.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return [f"scenario: cannot read {folder / 'scenario.toml'}: {exc}"]
    lines: list[str] = []
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        summary = None
        lines.append(f"summary: cannot read {folder / 'summary.json'}: {exc}")
    if require_verified and summary is not None and summary.get("status") != "verified":
        lines.append(f"status: summary.json status is {summary.get('status')!r}, not 'verified'")
    try:
        names, data = _read_csv(folder / "trajectory.csv")
    except (OSError, UnicodeDecodeError, ValueError, StopIteration) as exc:
        return [*lines, f"csv: cannot read {folder / 'trajectory.csv'}: {exc}"]
    try:
        _check(scenario, summary, names, data, dict(tol or {}), lines)
    except (KeyError, TypeError, ValueError) as exc:  # a scenario this checker cannot read
        lines.append(f"scenario: cannot check further: {type(exc).__name__}: {exc}")
    return lines


def _check(
    scenario: dict[str, Any],
    summary: dict[str, Any] | None,
    names: list[str],
    data: np.ndarray,
    tol_over: dict[str, float],
    lines: list[str],
) -> None:
    """Every check; the violations are appended to ``lines``."""
    mission = _section(scenario, "mission", _MISSION)
    fm = _section(scenario, "formation", _FORMATION)
    lim = _section(scenario, "limits", _LIMITS)
    veh = _section(scenario, "vehicle", _VEHICLE)
    ver = _section(scenario, "verification", _VERIFICATION)
    tol = {
        **DEFAULT_TOL,
        "bound": float(ver["max_bound_violation"]),
        "formation": float(ver["max_formation_error_m"]),
        "terminal": float(ver["max_terminal_error_m"]),
        "fd_base": float(ver["max_dynamics_residual"]),
        **tol_over,
    }
    t = data[0, :, _COL["t"]]
    rep = _Report(names, t, lines)
    n_v, m = data.shape[0], data.shape[1]

    # -- the CSV's shape: the vehicles of the formation, one time grid
    slots = _slots(fm)
    expected = ["leader"] + [f"follower{i}" for i in range(1, _vehicle_count(fm))]
    if names != expected:
        rep.add(f"csv: vehicles are {names}, expected {expected} (formation.shape)")
        return
    if summary is not None and summary.get("vehicles", names) != names:
        rep.add(f"csv: vehicles {names} differ from summary.json's {summary.get('vehicles')}")
    bad = ~np.isfinite(data)
    if np.any(bad):
        for i, name in enumerate(names):
            rows, cols = np.nonzero(bad[i])
            if rows.size:
                col = COLUMNS[cols[0] + 1]
                rep.add(
                    f"csv: {name}: {rows.size} non-finite values (first: {col} at row {rows[0]})"
                )
        return
    if m < 3:
        rep.add(f"time: only {m} samples per vehicle")
        return
    pos = np.stack([data[..., _COL[c]] for c in ("x", "y", "z")], axis=-1)  # (V, M, 3)
    t_a, t_b = _flight_span(rep, scenario, mission, lim, t, pos)
    _check_time(rep, data, mission, ver, tol["time"], (t_a - t[0]) + (t[-1] - t_b))
    scale_pos = float(np.abs(pos).max(initial=1.0))
    clear_tol = tol["clearance"] + 4 * CSV_ROUNDING * scale_pos
    b = tol["bound"]

    # -- state and control bounds (docs/scenario.md, [limits])
    v_max = float(lim["velocity_mps"])
    for i, name in enumerate(names):
        for c in ("vx", "vy", "vz"):
            val = data[i, :, _COL[c]]
            rep.worst(
                "speed",
                name,
                np.abs(val) - v_max - b,
                lambda k, c=c, val=val: (
                    f"|{c}| = {_g(abs(val[k]))} m/s > limits.velocity_mps "
                    f"= {_g(v_max)} (tol {_g(b)})"
                ),
            )
    chi_ref = _reference_heading(mission, fm)
    yaw_ref = chi_ref if fm["frame"] == "heading" else 0.0
    for i, name in enumerate(names):
        for c, key in (("phi", "roll_deg"), ("theta", "pitch_deg")):
            val, lim_rad = data[i, :, _COL[c]], math.radians(float(lim[key]))
            rep.worst(
                c.replace("phi", "roll").replace("theta", "pitch"),
                name,
                np.abs(val) - lim_rad - b,
                lambda k, c=c, val=val, key=key: (
                    f"|{c}| = {_g(math.degrees(abs(val[k])))} deg "
                    f"> limits.{key} = {_g(lim[key])} (tol {_g(b)} rad)"
                ),
            )
        # yaw: absolute in the world frame, about chi_ref in the heading frame
        # (docs/model.md section 5). The yaw state is continuous and may leave (-180, 180],
        # so its difference to the reference is wrapped. (The planner's verification
        # compares the raw yaw with [chi_ref - yaw_deg, chi_ref + yaw_deg], unwrapped:
        # whatever it passes passes here.)
        dpsi = _wrap(data[i, :, _COL["psi"]] - yaw_ref)
        y_lim = math.radians(float(lim["yaw_deg"]))
        lo, hi = -y_lim, y_lim
        given = mission["start_attitude_deg"][2]
        if fm["frame"] == "heading" and isinstance(given, int | float):
            # a start yaw outside the band widens it to the start (docs/scenario.md)
            d0 = _wrap(math.radians(float(given)) - chi_ref)
            lo, hi = min(lo, d0), max(hi, d0)
        about = f" about chi_ref = {_g(math.degrees(chi_ref))} deg" if yaw_ref else ""
        rep.worst(
            "yaw",
            name,
            np.maximum(dpsi - hi, lo - dpsi) - b,
            lambda k, dpsi=dpsi, about=about: (
                f"|psi{' - chi_ref' if about else ''}| = "
                f"{_g(math.degrees(abs(dpsi[k])))} deg{about} > limits.yaw_deg = "
                f"{_g(lim['yaw_deg'])} (tol {_g(b)} rad)"
            ),
        )
        for c in ("phi_dot", "theta_dot", "psi_dot"):
            val, r_max = data[i, :, _COL[c]], float(lim["rate_radps"])
            rep.worst(
                "rate",
                name,
                np.abs(val) - r_max - b,
                lambda k, c=c, val=val, r_max=r_max: (
                    f"|{c}| = {_g(abs(val[k]))} rad/s > "
                    f"limits.rate_radps = {_g(r_max)} (tol {_g(b)})"
                ),
            )
        u1 = data[i, :, _COL["U1"]]
        lo, hi = (float(v) for v in lim["u1_N"])
        rep.worst(
            "U1",
            name,
            np.maximum(lo - u1, u1 - hi) - b,
            lambda k, u1=u1, lo=lo, hi=hi: (
                f"U1 = {_g(u1[k])} N outside limits.u1_N = [{_g(lo)}, {_g(hi)}] (tol {_g(b)})"
            ),
        )
        for c, key in (("U2", "u2_Nm"), ("U3", "u3_Nm"), ("U4", "u4_Nm")):
            val, u_max = data[i, :, _COL[c]], float(lim[key])
            rep.worst(
                c,
                name,
                np.abs(val) - u_max - b,
                lambda k, c=c, val=val, key=key, u_max=u_max: (
                    f"|{c}| = {_g(abs(val[k]))} N m > limits.{key} = {_g(u_max)} (tol {_g(b)})"
                ),
            )
        _check_rotors(rep, name, data[i], veh, b, tol["mixer"])

    # -- the world: ceiling, terrain, keep-outs
    h_max = float(lim["ceiling_m"])
    clearance = float(lim["ground_clearance_m"])
    r_s = float(lim["safety_distance_m"])
    cylinders = keepouts(scenario)
    # docs/scenario.md: the formation flight keeps limits.ground_clearance_m, a take-off or
    # landing only the ground (0 m)
    need = np.where((t >= t_a - 1e-9) & (t <= t_b + 1e-9), clearance, 0.0)
    for i, name in enumerate(names):
        z = pos[i, :, 2]
        rep.worst(
            "ceiling",
            name,
            z - h_max - b,
            lambda k, z=z: f"z = {_g(z[k])} m > limits.ceiling_m = {_g(h_max)} (tol {_g(b)})",
        )
        ground = z - terrain_exact(scenario, pos[i, :, 0], pos[i, :, 1])
        rep.worst(
            "terrain",
            name,
            need - clear_tol - ground,
            lambda k, ground=ground, i=i: (
                f"height above the terrain = {_g(ground[k])} m < "
                + (
                    f"limits.ground_clearance_m = {_g(clearance)}"
                    if need[k] == clearance
                    else "the ground (0 m in a take-off or landing)"
                )
                + f" (tol {_g(clear_tol)}) at "
                f"({_g(pos[i, k, 0])}, {_g(pos[i, k, 1])}) m"
            ),
        )
        for ko in cylinders:
            d = np.hypot(pos[i, :, 0] - ko.x_m, pos[i, :, 1] - ko.y_m) - ko.radius_m
            rep.worst(
                "keepout",
                name,
                r_s - clear_tol - d,
                lambda k, d=d, ko=ko: (
                    f"{_g(d[k])} m from keep-out terrain.peaks"
                    f"[{ko.peak_index}] (axis ({_g(ko.x_m)}, {_g(ko.y_m)}) m, radius "
                    f"{_g(ko.radius_m)} m) < limits.safety_distance_m = {_g(r_s)} "
                    f"(tol {_g(clear_tol)})"
                ),
            )

    # -- separation of every pair
    d_min = float(fm["min_separation_m"])
    for a in range(n_v - 1):
        for c in range(a + 1, n_v):
            d = np.linalg.norm(pos[a] - pos[c], axis=-1)
            rep.worst(
                "separation",
                f"{names[a]}-{names[c]}",
                d_min - clear_tol - d,
                lambda k, d=d: (
                    f"distance = {_g(d[k])} m < formation.min_separation_m = "
                    f"{_g(d_min)} (tol {_g(clear_tol)})"
                ),
            )

    # -- the formation, the start and the goal
    psi_l = data[0, :, _COL["psi"]]
    _check_formation(rep, names, pos, psi_l, slots, fm, chi_ref, tol["formation"], b, clear_tol)
    if mission["takeoff"] is False:
        _check_start(rep, data[0], mission, b)
    else:
        _check_at(rep, "start", data, pos, t, t_a, mission["start_m"], tol["terminal"])
    _check_goal(
        rep, names, data, pos, psi_l, slots, fm, mission, chi_ref, tol["terminal"], b, clear_tol,
        t_b,
    )  # fmt: skip
    for key, k in (("takeoff", 0), ("landing", -1)):
        if mission[key] is not False:
            _check_on_ground(rep, key, scenario, data, pos, k, b, clear_tol)

    # -- finite differences
    _check_differences(rep, names, data, t, tol, scale_pos)


def _check_time(
    rep: _Report,
    data: np.ndarray,
    mission: Mapping[str, Any],
    ver: Mapping[str, Any],
    tol: float,
    ground_s: float = 0.0,
) -> None:
    t = data[0, :, _COL["t"]]
    for i, name in enumerate(rep.names[1:], start=1):
        dt = np.abs(data[i, :, _COL["t"]] - t)
        rep.worst("time", name, dt - tol, lambda k: "time column differs from the leader's")
    h = np.diff(t)
    h_mean = (t[-1] - t[0]) / (t.size - 1)
    if abs(t[0]) > tol:
        rep.add(f"time: the first sample is at t = {_g(t[0])} s, not 0")
    rep.worst(
        "time",
        "grid",
        np.abs(h - h_mean) - tol,
        lambda k: f"step {_g(h[k])} s differs from the mean step {_g(h_mean)} s",
    )
    sps = float(ver["samples_per_second"])
    # docs/scenario.md: sampled at verification.samples_per_second; from the definition the
    # grid has ceil(T sps) + 1 samples over [0, T], so a step of at most 1/sps
    if h_mean > 1.0 / sps + tol:
        rep.add(f"time: step {_g(h_mean)} s is coarser than verification.samples_per_second {sps}")
    dur = mission["duration_s"]
    if isinstance(dur, Mapping):  # a free flight time: the optimiser's T in [min, max]
        lo, hi = float(dur["min"]), float(dur["max"])
        if not lo - tol <= t[-1] <= hi + tol:
            rep.add(f"time: the flight ends at {_g(t[-1])} s, outside mission.duration_s {dur}")
    elif abs(t[-1] - float(dur) - ground_s) > tol:
        rep.add(
            f"time: the plan ends at {_g(t[-1])} s, not mission.duration_s = {_g(dur)} plus "
            f"the take-off and landing ({_g(ground_s)} s)"
        )


def _check_rotors(
    rep: _Report, name: str, d: np.ndarray, veh: Mapping[str, Any], b: float, tol_mix: float
) -> None:
    """Rotor thrusts k_T w_i^2 >= 0 from the inverse mixer (docs/model.md section 1, the
    verification's "rotor thrust >= 0"), and the CSV's omega columns against them."""
    kt, kd, arm = float(veh["k_thrust"]), float(veh["k_torque"]), float(veh["arm_m"])
    c = kd / kt
    u1, u2, u3, u4 = (d[:, _COL[f"U{j}"]] for j in range(1, 5))
    thrust = np.stack(
        (
            u1 / 4 - u4 / (4 * c) - u2 / (2 * arm),
            u1 / 4 + u4 / (4 * c) + u3 / (2 * arm),
            u1 / 4 - u4 / (4 * c) + u2 / (2 * arm),
            u1 / 4 + u4 / (4 * c) - u3 / (2 * arm),
        )
    )  # (4, M) [N]
    low = thrust.min(axis=0)
    rep.worst(
        "rotor",
        name,
        -low - b,
        lambda k: f"a rotor needs thrust {_g(low[k])} N < 0 (inverse mixer of U1..U4; tol {_g(b)})",
    )
    # docs/quickstart.md lists omega1..4 without saying how a negative w^2 is written; from
    # the definition (planning.py) omega = sqrt(max(w^2, 0)); compared as thrust k_T w^2
    omega = np.stack([d[:, _COL[f"omega{j}"]] for j in range(1, 5)])
    mismatch = np.abs(kt * omega**2 - np.maximum(thrust, 0.0)).max(axis=0)
    limit = tol_mix + 1e-8 * np.abs(u1)
    rep.worst(
        "mixer",
        name,
        mismatch - limit,
        lambda k: (
            f"omega1..4 differ from the inverse mixer of U1..U4 by {_g(mismatch[k])} N "
            f"of rotor thrust (tol {_g(limit[k])})"
        ),
    )


def _check_formation(
    rep: _Report,
    names: list[str],
    pos: np.ndarray,
    psi_l: np.ndarray,
    slots: np.ndarray,
    fm: Mapping[str, Any],
    chi_ref: float,
    tol_form: float,
    b: float,
    rounding: float,
) -> None:
    """Per-axis formation error (docs/model.md, "Verification"): world frame
    p_i - p_L - R_z(chi_ref) r_i; heading frame R_z(psi_L)^T (p_i - p_L) - s r_i."""
    if len(names) < 2:
        return
    heading = fm["frame"] == "heading"
    rel = pos[1:] - pos[0:1]  # (V-1, M, 3)
    if heading:
        c, s = np.cos(psi_l), np.sin(psi_l)
        local = np.stack(
            (c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]),
            axis=-1,
        )
    else:
        local = rel  # compared in world axes with the slots turned by chi_ref
    r = slots[1:]
    if not heading:
        r = np.stack([_rotate(chi_ref, ri) for ri in r])  # (V-1, 3): R_z(chi_ref) r_i
    scale = np.ones(pos.shape[1])
    s_min = float(fm["scale_min"])
    if heading and s_min < 1.0:
        # docs/model.md, "Reconfiguration": p_i = p_L + s R_z(psi_L) r_i with s(t) in
        # [scale_min, 1]; s is not in trajectory.csv, so it is estimated at every sample
        # by least squares over the followers, s = sum r_i . local_i / sum |r_i|^2
        # (a formation error measured from this s is at most the one from the true s in
        # the 2-norm over the followers, so this check is a little looser per axis)
        scale = np.einsum("vmk,vk->m", local, r) / float(np.sum(r * r))
        rep.worst(
            "formation",
            "scale",
            np.maximum(s_min - scale, scale - 1.0) - b,
            lambda k: (
                f"estimated formation scale s = {_g(scale[k])} outside "
                f"[formation.scale_min = {_g(s_min)}, 1] (tol {_g(b)})"
            ),
        )
    err = local - scale[None, :, None] * r[:, None, :]
    axes = ("forward", "left", "up") if heading else ("x", "y", "z")
    for j, name in enumerate(names[1:]):
        e = np.abs(err[j]).max(axis=-1)
        worst_axis = np.argmax(np.abs(err[j]), axis=-1)
        rep.worst(
            "formation",
            name,
            e - tol_form - rounding,
            lambda k, e=e, wa=worst_axis: (
                f"formation error {_g(e[k])} m along "
                f"{axes[wa[k]]} > verification.max_formation_error_m = {_g(tol_form)}"
            ),
        )


def _check_start(rep: _Report, lead: np.ndarray, mission: Mapping[str, Any], b: float) -> None:
    """The leader's first sample is mission's start state (the NLP fixes it)."""

    def numbers(v: Any, factor: float = 1.0) -> list[float]:
        # docs/scenario.md: three numbers each; anything else is not checked here
        return [float(x) * factor if isinstance(x, int | float) else math.nan for x in v]

    deg = math.pi / 180.0
    want = np.array(
        numbers(mission["start_m"])
        + numbers(mission["start_velocity_mps"])
        + numbers(mission["start_attitude_deg"], deg)
        + numbers(mission["start_rates_degps"], deg)
    )
    got = lead[0, 1:13]
    cols = COLUMNS[2:14]
    diff = np.abs(got - want)
    diff[8] = abs(_wrap(got[8] - want[8]))  # the yaw, as in the yaw bound: modulo a turn
    for j in np.nonzero(diff > b)[0]:  # NaN (not a number in the scenario) is skipped
        rep.add(
            f"start: leader: {cols[j]} = {_g(got[j])} at t = 0, the scenario's start is "
            f"{_g(want[j])} (mission.start_*; SI units, angles in rad; tol {_g(b)})"
        )


#: a derived follower's roll and pitch rate at the goal [rad/s] (docs/scenario.md,
#: mission.goal_hover)
FOLLOWER_RATE_TOL = 0.01


def _check_goal(
    rep: _Report,
    names: list[str],
    data: np.ndarray,
    pos: np.ndarray,
    psi_l: np.ndarray,
    slots: np.ndarray,
    fm: Mapping[str, Any],
    mission: Mapping[str, Any],
    chi_ref: float,
    tol_term: float,
    b: float,
    rounding: float,
    t_b: float | None = None,
) -> None:
    """Terminal error: the leader from mission.goal_m, each follower from its slot at the
    leader's final yaw (heading frame, full scale) or at chi_ref (world frame), at the
    formation flight's end ``t_b`` (before a landing: linear between the samples)."""
    t = data[0, :, _COL["t"]]
    t_b = float(t[-1]) if t_b is None else t_b
    at = [np.array([np.interp(t_b, t, pos[i, :, j]) for j in range(3)]) for i in range(len(names))]
    goal = np.asarray(mission["goal_m"], float)
    chi = float(np.interp(t_b, t, psi_l)) if fm["frame"] == "heading" else chi_ref
    lim = tol_term + rounding
    for i, name in enumerate(names):
        want = goal + _rotate(chi, slots[i])
        err = float(np.linalg.norm(at[i] - want))
        if not err <= lim:
            what = "mission.goal_m" if i == 0 else "its slot at the goal"
            rep.add(
                f"goal: {name}: ends at {np.round(at[i], 4).tolist()}, {_g(err)} m from "
                f"{what} {np.round(want, 4).tolist()} > verification.max_terminal_error_m = "
                f"{_g(tol_term)}"
            )
    if not mission["goal_hover"] or mission["landing"] is not False:
        return
    # goal_hover: at rest, level, zero rates (yaw free) -- the leader's state; the
    # followers' velocity and yaw rate. A heading-frame follower's roll and pitch and their
    # rates are derived from its own wind (docs/model.md, "Exact followers"): level and
    # still up to that wind's tilt and its change at the last instant, FOLLOWER_RATE_TOL
    derived = fm["frame"] == "heading"
    for i, name in enumerate(names):
        cols = ["vx", "vy", "vz", "phi_dot", "theta_dot", "psi_dot"]
        if i == 0:
            cols += ["phi", "theta"]
        for c in cols:
            v = data[i, -1, _COL[c]]
            tol = FOLLOWER_RATE_TOL if (derived and i > 0 and c in ("phi_dot", "theta_dot")) else b
            if abs(v) > tol:
                rep.add(
                    f"goal: {name}: {c} = {_g(v)} at the end; mission.goal_hover asks for 0 "
                    f"(tol {_g(tol)})"
                )


def _ground_phase_s(spec: Any, climb_m: float, v_max: float, across_m: float) -> float:
    """A take-off's or landing's length (docs/scenario.md): its duration_s, or the default."""
    if isinstance(spec, Mapping) and "duration_s" in spec:
        return float(spec["duration_s"])
    reach = max(abs(climb_m), abs(across_m))
    return max(GROUND_PHASE_MIN_S, GROUND_PHASE_SLACK * reach / v_max)


def _flight_span(
    rep: _Report,
    scenario: Mapping[str, Any],
    mission: Mapping[str, Any],
    lim: Mapping[str, Any],
    t: np.ndarray,
    pos: np.ndarray,
) -> tuple[float, float]:
    """[t_a, t_b] of the formation flight: after the take-off, before the landing, each as
    long as docs/scenario.md says (the climb from the leader's first height to start_m[2],
    the descent from goal_m[2] to its last)."""
    v = float(lim["velocity_mps"])
    t_a, t_b = float(t[0]), float(t[-1])
    for key, k, end in (("takeoff", 0, "start_m"), ("landing", -1, "goal_m")):
        if mission[key] is False:
            continue
        climb = mission[end][2] - pos[0, k, 2]
        across = math.hypot(mission[end][0] - pos[0, k, 0], mission[end][1] - pos[0, k, 1])
        span = _ground_phase_s(mission[key], climb, v, across)
        if k == 0:
            t_a += span
        else:
            t_b -= span
    if not t_a < t_b:
        rep.add(f"time: no formation flight between the take-off and the landing ({t_a}, {t_b})")
    return t_a, t_b


def _check_at(
    rep: _Report,
    what: str,
    data: np.ndarray,
    pos: np.ndarray,
    t: np.ndarray,
    t_at: float,
    want: Any,
    tol: float,
) -> None:
    """The leader at ``want`` [m] at ``t_at`` (linear between the samples)."""
    got = np.array([np.interp(t_at, t, pos[0, :, j]) for j in range(3)])
    err = float(np.linalg.norm(got - np.asarray(want, float)))
    if not err <= tol:
        rep.add(
            f"{what}: leader: at {np.round(got, 4).tolist()} at t = {_g(t_at)} s (the formation "
            f"flight's {what}), {_g(err)} m from mission.{what}_m {list(want)} (tol {_g(tol)})"
        )


def _check_on_ground(
    rep: _Report,
    key: str,
    scenario: Mapping[str, Any],
    data: np.ndarray,
    pos: np.ndarray,
    k: int,
    b: float,
    rounding: float,
) -> None:
    """A take-off's first sample / a landing's last: every vehicle at rest (velocity,
    roll, pitch and their rates 0) and the lowest one on the ground (docs/scenario.md:
    on the terrain, within verification.max_terminal_error_m)."""
    when = "first" if k == 0 else "last"
    for i, name in enumerate(rep.names):
        cols = ["vx", "vy", "vz", "phi_dot", "theta_dot", "psi_dot"]
        if i == 0:
            cols += ["phi", "theta"]
        for c in cols:
            v = data[i, k, _COL[c]]
            if abs(v) > b:
                rep.add(f"{key}: {name}: {c} = {_g(v)} at the {when} sample, not at rest")
    ground = pos[:, k, 2] - terrain_exact(scenario, pos[:, k, 0], pos[:, k, 1])
    low = float(np.min(ground))
    ver = _section(scenario, "verification", _VERIFICATION)
    if not -b - rounding <= low <= float(ver["max_terminal_error_m"]) + rounding:
        rep.add(
            f"{key}: the lowest vehicle is {_g(low)} m above the terrain at the {when} sample, "
            "not on the ground"
        )


def _check_differences(
    rep: _Report,
    names: list[str],
    data: np.ndarray,
    t: np.ndarray,
    tol: Mapping[str, float],
    scale_pos: float,
) -> None:
    """Central differences of x, y, z and phi, theta, psi against their rate columns at
    every interior sample.

    The central difference (q[k+1] - q[k-1]) / 2h differs from q'(t_k) by h^2/6 |q'''|
    (Taylor); q''' is estimated from the rate column as (r[k+1] - 2 r[k] + r[k-1]) / h^2,
    its largest magnitude at k-1, k, k+1, and from q as (q[k+2] - 2 q[k+1] + 2 q[k-1] -
    q[k-2]) / 2h^3, the smaller of the two. Allowed: fd_base (the verification's
    max_dynamics_residual: the position polynomial's derivative may differ from the
    velocity state by that much) + fd_factor h^2/6 |q'''| + the CSV's rounding of q over 2h.
    """
    h = (t[-1] - t[0]) / (t.size - 1)
    pairs = (
        ("x", "vx", "m/s"),
        ("y", "vy", "m/s"),
        ("z", "vz", "m/s"),
        ("phi", "phi_dot", "rad/s"),
        ("theta", "theta_dot", "rad/s"),
        ("psi", "psi_dot", "rad/s"),
    )
    idx = np.arange(1, t.size - 1)
    for i, name in enumerate(names):
        for q_name, r_name, unit in pairs:
            q, r = data[i, :, _COL[q_name]], data[i, :, _COL[r_name]]
            dq = q[2:] - q[:-2]
            if q_name in ("phi", "theta", "psi"):
                dq = _wrap(dq)
            fd = dq / (t[2:] - t[:-2])
            third = np.abs(r[2:] - 2 * r[1:-1] + r[:-2]) / h**2
            third = np.maximum(third, np.maximum(np.r_[third[1:], 0.0], np.r_[0.0, third[:-1]]))
            # the same from the quantity's own 5-point third difference (where it exists),
            # and the smaller of the two: a glitch in one column does not widen its own
            # tolerance through the other (both see a smooth flight's q''' alike)
            own = np.full(third.shape, np.inf)
            own[1:-1] = np.abs(q[4:] - 2 * q[3:-1] + 2 * q[1:-3] - q[:-4]) / (2 * h**3)
            third = np.minimum(third, own)
            rounding = 2 * CSV_ROUNDING * (scale_pos if unit == "m/s" else 10.0) / (2 * h)
            limit = tol["fd_base"] + tol["fd_factor"] * h**2 / 6 * third + rounding
            err = np.abs(fd - r[1:-1])
            rep.worst(
                "finite-difference",
                name,
                err - limit,
                lambda k, fd=fd, r=r, lim=limit, q_name=q_name, r_name=r_name, unit=unit: (
                    f"central difference d{q_name}/dt = {_g(fd[k - 1])} {unit} vs {r_name} = "
                    f"{_g(r[k])} (|diff| {_g(abs(fd[k - 1] - r[k]))} > tol {_g(lim[k - 1])})"
                ),
                idx=idx,
            )


# ---------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", metavar="FOLDER", help="plan folders to check")
    ap.add_argument(
        "--allow-unverified",
        action="store_true",
        help="do not require summary.json status 'verified'",
    )
    args = ap.parse_args(argv)
    failed = False
    for f in args.folders:
        found = check_plan_folder(f, require_verified=not args.allow_unverified)
        if found:
            failed = True
            for line in found:
                print(f"{f}: {line}")
        else:
            print(f"{f}: ok")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
