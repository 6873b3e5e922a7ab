"""An obstacle-aware initial guess: the shortest path around inflated keep-out disks.

The leader must keep every vehicle of the formation clear of every obstacle, so each
obstacle becomes, for the leader, a disk around the obstacle shifted by each follower's
offset. For the guess those shifted disks are merged into one enclosing disk per obstacle,
inflated by the safety distance and a margin. The shortest path from start to goal around
the disks (a visibility graph over points on the disk boundaries, solved by Dijkstra) picks
the homotopy class deliberately, is timed with acceleration and deceleration ramps, climbs
to a cruise altitude below the ceiling, and gets the attitude and thrust that produce its
acceleration (hover thrust in straight flight).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["Disk", "GuessPath", "TerrainFollow", "shortest_path", "timed_guess"]


@dataclass(frozen=True)
class Disk:
    """A keep-out disk for the leader's path [m]."""

    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True)
class GuessPath:
    """The polyline of the shortest path and its length [m]."""

    points: np.ndarray  # (n, 2)
    length_m: float


def _blocked(a: np.ndarray, b: np.ndarray, disks: list[Disk]) -> np.ndarray:
    """For segments a[i] -> b[i] (shape (n, 2)), whether any disk cuts them."""
    out = np.zeros(a.shape[0], dtype=bool)
    ab = b - a
    len2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    for d in disks:
        c = np.array([d.x_m, d.y_m])
        s = np.clip(np.einsum("ij,ij->i", c - a, ab) / len2, 0.0, 1.0)
        closest = a + s[:, None] * ab
        out |= np.einsum("ij,ij->i", closest - c, closest - c) < d.radius_m**2 * (1 - 1e-9)
    return out


def _blocked_by_polygons(a: np.ndarray, b: np.ndarray, polygons: list[Any]) -> np.ndarray:
    """For segments a[i] -> b[i], whether any polygon's interior cuts them (shapely)."""
    import shapely

    out = np.zeros(a.shape[0], dtype=bool)
    if not polygons:
        return out
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    for poly in polygons:
        out |= shapely.length(shapely.intersection(lines, poly)) > 1e-6
    return out


def shortest_path(
    start: np.ndarray,
    goal: np.ndarray,
    disks: list[Disk],
    points_per_disk: int = 48,
    polygons: Sequence[Any] = (),
) -> GuessPath:
    """Shortest polyline from ``start`` to ``goal`` (each (2,)) that stays outside ``disks``
    and the interiors of ``polygons`` (shapely polygons; their vertices are graph nodes).

    Raises
    ------
    ValueError
        If start or goal lies inside a disk, or the disks wall off the goal.
    """
    start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
    for name, p in (("start", start), ("goal", goal)):
        for d in disks:
            if math.hypot(p[0] - d.x_m, p[1] - d.y_m) < d.radius_m:
                raise ValueError(
                    f"the {name} ({p[0]:.1f}, {p[1]:.1f}) m lies inside the keep-out disk "
                    f"around ({d.x_m:.1f}, {d.y_m:.1f}) m of radius {d.radius_m:.1f} m"
                )
    if polygons:
        import shapely

        for name, p in (("start", start), ("goal", goal)):
            for poly in polygons:
                if shapely.contains_xy(poly, p[0], p[1]):
                    raise ValueError(
                        f"the {name} ({p[0]:.1f}, {p[1]:.1f}) m lies inside a no-fly zone"
                    )
    ang = np.linspace(0.0, 2.0 * np.pi, points_per_disk, endpoint=False)
    pts = [start, goal]
    for poly in polygons:  # nodes just outside each vertex: the edges between them are free
        ring = np.asarray(poly.buffer(1e-3, join_style="mitre").exterior.coords)[:-1]
        inside = np.zeros(len(ring), dtype=bool)
        for e in disks:
            inside |= np.hypot(ring[:, 0] - e.x_m, ring[:, 1] - e.y_m) < e.radius_m
        pts.extend(ring[~inside])
    for d in disks:
        r = d.radius_m / math.cos(math.pi / points_per_disk) * 1.001  # polygon outside circle
        ring = np.column_stack((d.x_m + r * np.cos(ang), d.y_m + r * np.sin(ang)))
        inside = np.zeros(len(ring), dtype=bool)
        for e in disks:
            inside |= np.hypot(ring[:, 0] - e.x_m, ring[:, 1] - e.y_m) < e.radius_m
        pts.extend(ring[~inside])
    p = np.array(pts)
    n = len(p)
    ii, jj = np.triu_indices(n, k=1)
    free = ~_blocked(p[ii], p[jj], disks)
    free[free] = ~_blocked_by_polygons(p[ii[free]], p[jj[free]], list(polygons))
    ii, jj = ii[free], jj[free]
    w = np.hypot(*(p[ii] - p[jj]).T)
    graph = csr_matrix(
        (np.concatenate((w, w)), (np.concatenate((ii, jj)), np.concatenate((jj, ii)))), shape=(n, n)
    )
    dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        raise ValueError("no path from start to goal around the keep-out disks and zones")
    route = [1]
    while route[-1] != 0:
        route.append(int(pred[route[-1]]))
    route.reverse()
    return GuessPath(p[route], float(dist[1]))


def straight_guess(
    t0: float,
    tf: float,
    a: Any,
    b: Any,
    yaw: tuple[float, float],
    mass_kg: float,
    gravity: float,
    samples: int = 101,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A rest-to-rest line from ``a`` to ``b`` [m] over [t0, tf] (a take-off's climb or a
    landing's descent): the smoothstep 3 s^2 - 2 s^3 in time, level attitude, the yaw
    blended from ``yaw[0]`` to ``yaw[1]`` alike, the thrust m (g + a_z).

    Returns t (samples,), x (samples, 12), u (samples, 4) as :func:`timed_guess`.
    """
    T = tf - t0
    t = np.linspace(t0, tf, samples)
    s = (t - t0) / T
    sig, dsig, ddsig = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / T, (6 - 12 * s) / T**2
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    x = np.zeros((samples, 12))
    x[:, 0:3] = np.asarray(a, dtype=float) + sig[:, None] * d
    x[:, 3:6] = dsig[:, None] * d
    x[:, 8] = yaw[0] + sig * (yaw[1] - yaw[0])
    x[:, 11] = dsig * (yaw[1] - yaw[0])
    u = np.zeros((samples, 4))
    u[:, 0] = mass_kg * (gravity + ddsig * d[2])
    return t, x, u


def timed_guess(
    path: GuessPath,
    duration_s: float,
    z_start_m: float,
    z_goal_m: float,
    z_cruise_m: float,
    mass_kg: float,
    gravity: float,
    ramp_s: float = 20.0,
    samples: int = 2001,
    track_yaw: float | None = None,
    follow: TerrainFollow | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time the path and derive the full 12-state and 4-control guess.

    With ``track_yaw`` (the start yaw, rad) the yaw turns from it to the direction of the
    horizontal velocity over the first ``ramp_s`` (and holds that direction's first and
    last well-defined values where the guess is nearly at rest), as the ``heading``
    formation frame asks; otherwise the yaw is 0.

    Returns
    -------
    t : ndarray, shape (samples,)
    x : ndarray, shape (samples, 12)
    u : ndarray, shape (samples, 4)
    """
    t = np.linspace(0.0, duration_s, samples)
    ramp = min(ramp_s, duration_s / 4)
    v_top = path.length_m / (duration_s - ramp)  # trapezoid: ramps of `ramp` at both ends
    s = np.where(
        t < ramp,
        0.5 * v_top * t**2 / ramp,
        np.where(
            t > duration_s - ramp,
            path.length_m - 0.5 * v_top * (duration_s - t) ** 2 / ramp,
            0.5 * v_top * ramp + v_top * (t - ramp),
        ),
    )
    seg = np.hypot(*np.diff(path.points, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    xy = np.column_stack([np.interp(s, cum, path.points[:, k]) for k in range(2)])
    dt = t[1] - t[0]
    xy = gaussian_filter1d(xy, sigma=3.0 / dt, axis=0, mode="nearest")
    climb = min(40.0, duration_s / 4)

    def smoothstep(q: np.ndarray) -> np.ndarray:
        q = np.clip(q, 0.0, 1.0)
        return q * q * (3 - 2 * q)

    if follow is None:
        z = (
            z_start_m
            + (z_cruise_m - z_start_m) * smoothstep(t / climb)
            + (z_goal_m - z_cruise_m) * smoothstep((t - (duration_s - climb)) / climb)
        )
    else:
        cruise = follow.profile(xy, dt)
        z = (
            cruise
            + (z_start_m - cruise[0]) * (1.0 - smoothstep(t / climb))
            + (z_goal_m - cruise[-1]) * smoothstep((t - (duration_s - climb)) / climb)
        )
    pos = np.column_stack((xy, z))
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    force = mass_kg * (acc + np.array([0.0, 0.0, gravity]))
    u1 = np.linalg.norm(force, axis=1)
    n = force / u1[:, None]
    if track_yaw is None:
        psi = np.zeros_like(t)
    else:
        track = _track_yaw(vel)
        track += 2 * np.pi * np.round((track_yaw - track[0]) / (2 * np.pi))
        psi = track_yaw + (track - track_yaw) * smoothstep(t / ramp)
    c, s_ = np.cos(psi), np.sin(psi)
    n_fwd = c * n[:, 0] + s_ * n[:, 1]  # thrust axis in the heading frame
    n_left = -s_ * n[:, 0] + c * n[:, 1]
    phi = np.arcsin(np.clip(-n_left, -1, 1))
    theta = np.arctan2(n_fwd, n[:, 2])
    att = np.column_stack((phi, theta, psi))
    rates = np.gradient(att, dt, axis=0)
    x = np.column_stack((pos, vel, att, rates))
    u = np.column_stack((u1, np.zeros((samples, 3))))
    return t, x, u


@dataclass(frozen=True)
class TerrainFollow:
    """A guess height that follows the ground: ``above_m`` over the highest ground within
    ``radius_m`` of the leader (the formation's footprint; ``lift_m`` more for followers
    below the leader), at most ``top_m``; the ground's maximum over ``window_s`` is taken
    before smoothing, so smoothing does not cut into a ridge."""

    height: Callable[[np.ndarray, np.ndarray], np.ndarray]
    radius_m: float
    above_m: float
    top_m: float
    lift_m: float = 0.0
    window_s: float = 10.0

    def profile(self, xy: np.ndarray, dt: float) -> np.ndarray:
        ang = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
        ring = [(0.0, 0.0)] + [(self.radius_m * np.cos(a), self.radius_m * np.sin(a)) for a in ang]
        g = np.max([self.height(xy[:, 0] + dx, xy[:, 1] + dy) for dx, dy in ring], axis=0)
        g = maximum_filter1d(g, size=max(1, int(self.window_s / dt)), mode="nearest")
        g = gaussian_filter1d(g, sigma=0.2 * self.window_s / dt, mode="nearest")
        return np.minimum(g + self.above_m + self.lift_m, self.top_m)


def _track_yaw(vel: np.ndarray, min_speed_mps: float = 0.2) -> np.ndarray:
    """Unwrapped direction of the horizontal velocity; held where the speed is below
    ``min_speed_mps`` (the ends of the guess, at rest)."""
    speed = np.hypot(vel[:, 0], vel[:, 1])
    ok = speed > min_speed_mps
    if not np.any(ok):
        return np.zeros(vel.shape[0])
    idx = np.flatnonzero(ok)
    ang = np.unwrap(np.arctan2(vel[idx, 1], vel[idx, 0]))
    return np.interp(np.arange(vel.shape[0]), idx, ang)


def guess_function(
    t: np.ndarray, x: np.ndarray, u: np.ndarray
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Linear interpolation of sampled guess arrays, as ``f(t) -> (x, u)``."""

    def f(tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xq = np.column_stack([np.interp(tq, t, x[:, j]) for j in range(x.shape[1])])
        uq = np.column_stack([np.interp(tq, t, u[:, j]) for j in range(u.shape[1])])
        return xq, uq

    return f
