"""Formation geometry: the slots of the leader-follower formation.

A **slot** r_i is the position of vehicle i relative to the leader in the formation frame
(x forward along the formation heading chi, y to the left, z up); the leader's slot is 0.
Vehicle i flies at ``p_i = p_L + R_z(chi) r_i``. In the ``world`` frame chi is the constant
reference heading, so the formation translates; in the ``heading`` frame chi is the
leader's yaw and the formation turns with it (``docs/model.md``, section 5).

The **offsets** of the seed, ``offset_i = p_L - p_i = -R_z(chi_ref) r_i``, are the world
vectors at the reference heading; the ``world`` frame uses them as before.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "triangle_offsets",
    "triangle_slots",
    "formation_slots",
    "slots_to_offsets",
    "vehicle_names",
    "extreme_slots",
]

#: Sweep of the vee and echelon arms behind the leader, from the heading [deg]
ARM_SWEEP_DEG = 45.0


def triangle_slots(rows: Sequence[int], spacing_m: float) -> np.ndarray:
    """Slots of an equilateral-triangle formation with the leader at the apex.

    Row r (r = 0 is the leader's) holds ``rows[r]`` vehicles spaced ``spacing_m`` apart
    across the heading, ``r * spacing_m * sqrt(3) / 2`` behind the apex. With rows
    (1, 2, 3) every neighbour pair is ``spacing_m`` apart (an equilateral lattice).

    Returns
    -------
    slots : ndarray, shape (n_vehicles, 3)
        (forward, left, up) of every vehicle relative to the leader, the leader first [m].
    """
    if not rows or rows[0] != 1:
        raise ValueError("formation rows must start with 1 (the leader)")
    out = []
    for r, n in enumerate(rows):
        back = r * spacing_m * math.sqrt(3.0) / 2.0
        for j in range(n):
            out.append((-back, (j - (n - 1) / 2.0) * spacing_m, 0.0))
    return np.array(out)


def formation_slots(
    shape: str,
    *,
    spacing_m: float,
    rows: Sequence[int] = (1, 2, 3),
    n_vehicles: int = 6,
    offsets_m: Sequence[Sequence[float]] = (),
) -> np.ndarray:
    """Slots of a named shape (formation frame: x forward, y left, z up), leader first.

    * ``triangle``: :func:`triangle_slots` of ``rows``;
    * ``line``: abreast, the leader in the middle (followers alternate left and right,
      ``spacing_m`` apart);
    * ``column``: in file behind the leader, ``spacing_m`` apart;
    * ``vee``: two arms swept :data:`ARM_SWEEP_DEG` behind the leader, followers
      alternating left and right, ``spacing_m`` apart along each arm;
    * ``echelon``: one arm (to the right), ``spacing_m`` apart along it;
    * ``diamond``: four vehicles, sides ``spacing_m``: the leader ahead, two wings, a tail;
    * ``offsets``: the leader and then ``offsets_m`` as given.
    """
    s = spacing_m
    if shape == "triangle":
        return triangle_slots(rows, s)
    if shape == "offsets":
        return np.vstack([np.zeros(3), np.asarray(offsets_m, dtype=float).reshape(-1, 3)])
    n = n_vehicles
    sweep = math.radians(ARM_SWEEP_DEG)
    out = [(0.0, 0.0, 0.0)]
    for k in range(1, n):
        j = (k + 1) // 2  # 1, 1, 2, 2, ...
        side = 1.0 if k % 2 else -1.0  # left first
        if shape == "line":
            out.append((0.0, side * j * s, 0.0))
        elif shape == "column":
            out.append((-k * s, 0.0, 0.0))
        elif shape == "vee":
            out.append((-j * s * math.cos(sweep), side * j * s * math.sin(sweep), 0.0))
        elif shape == "echelon":
            out.append((-k * s * math.cos(sweep), -k * s * math.sin(sweep), 0.0))
        elif shape == "diamond":
            h = s * math.sqrt(3.0) / 2.0
            out = [(0.0, 0.0, 0.0), (-h, s / 2, 0.0), (-h, -s / 2, 0.0), (-2 * h, 0.0, 0.0)]
            break
        else:
            raise ValueError(f"unknown formation shape {shape!r}")
    return np.array(out[:n] if shape != "diamond" else out)


def slots_to_offsets(slots: np.ndarray, heading_deg: float) -> np.ndarray:
    """The seed's offsets ``p_L - p_i`` in world axes at the heading ``heading_deg``."""
    h = math.radians(heading_deg)
    fwd = np.array([math.cos(h), math.sin(h), 0.0])
    left = np.array([-math.sin(h), math.cos(h), 0.0])
    out = []
    for s in np.asarray(slots, dtype=float):
        rel = s[0] * fwd + s[1] * left  # the follower's position relative to the leader
        rel[2] += s[2]
        out.append(-rel)
    return np.array(out)


def triangle_offsets(rows: Sequence[int], spacing_m: float, heading_deg: float) -> np.ndarray:
    """Offsets ``p_L - p_i`` (world axes) of the triangle with its apex along ``heading_deg``.

    Returns
    -------
    offsets : ndarray, shape (n_vehicles, 3)
        ``p_L - p_i`` for every vehicle, the leader first (zeros) [m].
    """
    return slots_to_offsets(triangle_slots(rows, spacing_m), heading_deg)


def vehicle_names(n_vehicles: int) -> list[str]:
    """``["leader", "follower1", ...]``."""
    return ["leader"] + [f"follower{i}" for i in range(1, n_vehicles)]


def extreme_slots(slots: np.ndarray) -> list[int]:
    """Indices of the slots that are vertices of the convex hull of all slots in (x, y).

    A quantity affine in the slot (a follower's velocity v_L + chi' e_z x R r, per axis)
    takes its extremes over the formation at these slots, so bounding it there bounds it
    for every vehicle. Collinear slots: the two ends of the line; coincident: the first.
    """
    from scipy.spatial import ConvexHull, QhullError

    xy = np.unique(np.asarray(slots, dtype=float)[:, :2], axis=0, return_index=True)
    pts, first = xy
    if len(pts) <= 2:
        return sorted(int(i) for i in first)
    try:
        hull = ConvexHull(pts)
    except QhullError:  # collinear: the ends along the line's direction
        centred = pts - pts.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        proj = centred @ axis
        return sorted({int(first[np.argmin(proj)]), int(first[np.argmax(proj)])})
    return sorted(int(first[v]) for v in hull.vertices)
