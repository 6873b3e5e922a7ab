"""A seeded corpus of random valid missions, as users plan them (CI and benchmarks/corpus.py).

``mission(seed, index)`` is one scenario as a TOML-ready dict; the same (seed, index) gives
the same scenario on every machine. The missions span what a user can ask for: 2-8
vehicles in every shape, both formation frames, any heading (all four quadrants and across
+-180 deg), 30-200 s, 0-4 peaks (below the ceiling, flown over, or above it, keep-outs),
mixed winds, reconfiguration with a gap to pass, and now and then SQP, the joint
formulation, the electrical objective or a free flight time.

They are built feasible: start and goal clear of every peak by the formation's radius, the
mean speed at most 3.2 m/s against the 5 m/s per-axis limit, peaks that leave a way round
(or, for a reconfiguring formation, a gap it can pass contracted), winds well inside what
the thrust and tilt limits hold. Nothing here imports gpmform: the corpus does not depend
on the planner it tests.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["SHAPES", "mission", "corpus", "describe"]

SHAPES = ("triangle", "line", "column", "vee", "echelon", "diamond", "offsets")


def _round(v: float, nd: int = 2) -> float:
    return float(round(float(v), nd))


def _formation(rng: np.random.Generator) -> dict[str, Any]:
    shape = SHAPES[int(rng.integers(len(SHAPES)))]
    spacing = _round(rng.uniform(4.0, 12.0), 1)
    f: dict[str, Any] = {"shape": shape, "spacing_m": spacing}
    if shape == "triangle":
        f["rows"] = [[1, 1], [1, 2], [1, 2, 3], [1, 3], [1, 2, 2]][int(rng.integers(5))]
    elif shape == "diamond":
        pass
    elif shape == "offsets":
        n_f = int(rng.integers(1, 8))
        pts: list[list[float]] = []
        while len(pts) < n_f:  # slots at least 4 m from each other and from the leader
            p = [_round(rng.uniform(-15, 5), 1), _round(rng.uniform(-12, 12), 1), 0.0]
            if all(math.dist(p, q) >= 4.0 for q in [[0.0, 0.0, 0.0], *pts]):
                pts.append(p)
        f["offsets_m"] = pts
    else:
        f["n_vehicles"] = int(rng.integers(2, 9))
    return f


def _radius(f: dict[str, Any]) -> float:
    """An upper bound of the formation's radius about the leader [m]."""
    s = f["spacing_m"]
    if f["shape"] == "offsets":
        return max(math.hypot(p[0], p[1]) for p in f["offsets_m"])
    if f["shape"] == "triangle":
        rows = f["rows"]
        return s * math.hypot(len(rows) - 1, max(rows) / 2.0)
    if f["shape"] == "diamond":
        return s * 1.5
    n = f["n_vehicles"]
    return s * (n if f["shape"] in ("column", "echelon") else n / 2.0 + 1.0)


def _closest(f: dict[str, Any]) -> float:
    """The least distance between two slots (the leader's included) [m]."""
    if f["shape"] != "offsets":
        return f["spacing_m"]
    pts = [[0.0, 0.0, 0.0], *f["offsets_m"]]
    return min(math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1 :])


def _wind(rng: np.random.Generator, duration: float) -> dict[str, Any]:
    parts: dict[str, Any] = {}
    kinds = [k for k in ("steady", "gust", "ramp", "random") if rng.random() < 0.5]
    for k in kinds:
        az = _round(rng.uniform(-180, 180), 1)
        if k == "steady":
            parts[k] = {"speed_mps": _round(rng.uniform(0.5, 3.5)), "azimuth_deg": az}
        elif k == "gust":
            t0 = _round(rng.uniform(0.1, 0.7) * duration, 1)
            parts[k] = {
                "v_max_mps": _round(rng.uniform(1.0, 4.0)),
                "t_start_s": t0,
                "duration_s": _round(rng.uniform(0.05, 0.25) * duration, 1),
                "azimuth_deg": az,
            }
        elif k == "ramp":
            t0 = _round(rng.uniform(0.1, 0.5) * duration, 1)
            parts[k] = {
                "v_max_mps": _round(rng.uniform(1.0, 3.0)),
                "t_start_s": t0,
                "t_end_s": _round(t0 + rng.uniform(0.1, 0.3) * duration, 1),
                "azimuth_deg": az,
            }
        else:
            parts[k] = {
                "v_max_mps": _round(rng.uniform(1.0, 3.0)),
                "seed": int(rng.integers(10_000)),
                "n_modes": 16,
                "f_max_hz": 0.1,
                "azimuth_deg": az,
            }
    if len(parts) > 1:
        w = rng.dirichlet(np.ones(len(parts)))
        w = np.round(w, 2)
        w[-1] = round(1.0 - float(np.sum(w[:-1])), 2)
        if np.all(w > 0):
            parts["weights"] = {k: float(x) for k, x in zip(parts, w, strict=True)}
        else:  # a zero weight: keep the first component only
            first = next(iter(parts))
            parts = {first: parts[first]}
    return parts


def _peaks(rng, start, goal, clear_m, ceiling, count):
    """``count`` peaks near the route, each clear of start and goal by ``clear_m`` plus
    its keep-out or terrain footprint; tall ones (keep-outs) at most two, off the line."""
    d = goal - start
    length = float(np.linalg.norm(d))
    along, across = d / length, np.array([-d[1], d[0]]) / length
    peaks = []
    for _ in range(50 * count):
        if len(peaks) == count:
            break
        tall = rng.random() < 0.4 and sum(p["height_m"] > ceiling for p in peaks) < 2
        sigma = _round(rng.uniform(8.0, 0.08 * length + 10.0), 1)
        height = _round(rng.uniform(ceiling + 10, 60) if tall else rng.uniform(1.0, 0.5 * ceiling))
        s = rng.uniform(0.25, 0.75) * length
        off = rng.uniform(-0.35, 0.35) * length
        c = start + s * along + off * across
        # the footprint: where the peak is above the lowest flight level (about 1.5 m)
        foot = sigma * math.sqrt(max(math.log(max(height, 1.01) / 1.0), 0.0)) + 2.0
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < foot + clear_m + 10:
            continue
        if any(np.linalg.norm(c - [p["x_m"], p["y_m"]]) < 1.2 * foot + 30 for p in peaks):
            continue
        peaks.append(
            {
                "x_m": _round(c[0]),
                "y_m": _round(c[1]),
                "height_m": height,
                "sigma_x_m": sigma,
                "sigma_y_m": _round(sigma * rng.uniform(0.7, 1.3), 1),
            }
        )
    return peaks


def _gap(rng, start, goal, f, ceiling):
    """Two keep-out peaks across the route's middle, the gap between their keep-outs
    about 0.8 of the formation's width: a reconfiguring formation contracts to pass."""
    d = goal - start
    length = float(np.linalg.norm(d))
    along, across = d / length, np.array([-d[1], d[0]]) / length
    mid = start + 0.5 * length * along
    sigma, height = 10.0, 60.0
    # the keep-out radius of a peak is where it crosses the ceiling
    r_keep = sigma * math.sqrt(math.log(height / ceiling))
    width = 2.0 * _radius(f)
    half = 0.5 * max(0.8 * width, 6.0) + r_keep + 2.0  # + limits.safety_distance_m
    out = []
    for sgn in (-1.0, 1.0):
        c = mid + sgn * half * across
        out.append(
            {
                "x_m": _round(c[0]),
                "y_m": _round(c[1]),
                "height_m": height,
                "sigma_x_m": sigma,
                "sigma_y_m": sigma,
            }  # fmt: skip
        )
    return out


def mission(seed: int, index: int) -> dict[str, Any]:
    """Scenario ``index`` of corpus ``seed`` (a dict for ``tomli_w``)."""
    rng = np.random.default_rng([seed, index])
    frame = "heading" if rng.random() < 0.6 else "world"
    f = _formation(rng)
    f["frame"] = frame
    reconf = frame == "heading" and rng.random() < 0.35
    duration = _round(rng.uniform(30.0, 200.0), 0)
    speed = rng.uniform(1.2, 3.2)
    heading = rng.uniform(-math.pi, math.pi)
    length = speed * duration
    start = np.round(rng.uniform(-400, 400, 2), 1)
    goal = np.round(start + length * np.array([math.cos(heading), math.sin(heading)]), 1)
    ceiling = _round(rng.uniform(8.0, 14.0), 1)
    z0, z1 = _round(rng.uniform(2.0, 0.5 * ceiling), 1), _round(rng.uniform(2.0, 0.5 * ceiling), 1)
    track = math.degrees(math.atan2(*(goal - start)[::-1]))
    clear = _radius(f) + 2.0
    n_peaks = int(rng.integers(0, 5))
    if reconf:
        # contracted, the closest slots stay 3.5 m apart (formation.min_separation_m = 3)
        f["scale_min"] = _round(max(rng.uniform(0.4, 0.8), 3.5 / _closest(f)))
        peaks = _gap(rng, start, goal, f, ceiling) if rng.random() < 0.5 else []
        peaks += _peaks(rng, start, goal, clear, ceiling, max(0, n_peaks - 2))
        peaks = [p for p in peaks if p["height_m"] < ceiling] + [
            p for p in peaks if p["height_m"] >= ceiling
        ][:2]
    else:
        peaks = _peaks(rng, start, goal, clear, ceiling, n_peaks)
    if frame == "heading":
        if rng.random() < 0.5:  # as the seed template sets them; else the defaults
            f["align_after_s"] = _round(min(20.0, 0.2 * duration), 0)
            f["yaw_accel_weight"] = 1e5
        yaw = _round(track, 1)
    else:
        yaw = 0.0
    scn: dict[str, Any] = {
        "name": f"corpus-{seed}-{index}",
        "description": "a random valid mission of the corpus",
        "mission": {
            "duration_s": duration,
            "start_m": [float(start[0]), float(start[1]), z0],
            "start_velocity_mps": [0.0, 0.0, 0.0],
            "start_attitude_deg": [0.0, 0.0, yaw],
            "goal_m": [float(goal[0]), float(goal[1]), z1],
        },
        "formation": f,
        "limits": {"ceiling_m": ceiling},
        "terrain": {"base": {"length_scale_m": 100.0, "amplitude_m": 0.2}, "peaks": peaks},
        "solver": {"segments": max(8, int(round(duration / 8.0))), "order": 6},
    }
    wind = _wind(rng, duration)
    if wind:
        scn["wind"] = wind
    r = rng.random()
    solver = scn["solver"]
    if r < 0.08:
        solver["name"] = "sqp"
    elif r < 0.14:
        solver["formulation"] = "joint"
    elif r < 0.22:
        solver["objective"] = "electrical"
    elif r < 0.28 and not reconf:
        lo = max(_round(duration * 0.8, 0), math.ceil(length / 4.0))
        scn["mission"]["duration_s"] = {"min": lo, "max": _round(duration * 1.25, 0)}
    if not peaks:
        del scn["terrain"]["peaks"]
    return scn


def corpus(seed: int, count: int) -> list[dict[str, Any]]:
    """Missions 0 .. count-1 of corpus ``seed``."""
    return [mission(seed, i) for i in range(count)]


def describe(scn: dict[str, Any]) -> dict[str, Any]:
    """The case's class: frame, reconfiguring or not, shape, size, solver, formulation."""
    f = scn["formation"]
    s = scn["solver"]
    return {
        "frame": f["frame"],
        "reconfiguring": f.get("scale_min", 1.0) < 1.0,
        "shape": f["shape"],
        "solver": s.get("name", "ipopt"),
        "formulation": s.get("formulation", "transformed"),
        "free_time": isinstance(scn["mission"]["duration_s"], dict),
    }
