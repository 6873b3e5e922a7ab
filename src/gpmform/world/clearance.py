"""Clearances against the raw world data, as the verification and the closed loop judge them.

The NLP flies over smooth models (the terrain's spline or smoothed |.|, a soft minimum over
keep-outs and no-fly polygons); these functions measure a trajectory against the data
itself: the exact keep-out cylinders, the polygons (shapely's distances) and the terrain's
``height_exact`` (an elevation model's raster). A
position where the terrain has no data counts as inside the ground: it is never clear.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .obstacles import KeepOut, horizontal_clearance

__all__ = [
    "checked_state_bounds",
    "ground_clearance",
    "height_above",
    "min_separation",
    "obstacle_clearance",
    "separation_sq",
]


def height_above(height: Any, px: Any, py: Any, pz: Any) -> Any:
    """pz - height(px, py) [m]: the height above a surface ``height`` (the terrain's smooth
    ``height`` in the NLP, its data ``height_exact`` in the checks); CasADi or NumPy."""
    return pz - height(px, py)


def separation_sq(a: Any, b: Any) -> Any:
    """|a - b|^2 [m^2] of two positions given as (x, y, z) components (CasADi or NumPy):
    the joint formulation's separation rows and the checks' distances."""
    return sum((a[k] - b[k]) ** 2 for k in range(3))


def min_separation(positions: np.ndarray) -> float:
    """The least distance between any two of ``positions`` (V, M, 3) at any sample [m]
    (inf for one vehicle)."""
    pos = np.asarray(positions, dtype=float)
    best = float("inf")
    for a in range(pos.shape[0] - 1):
        d2 = separation_sq(np.moveaxis(pos[a + 1 :], -1, 0), np.moveaxis(pos[a], -1, 0))
        best = min(best, float(np.sqrt(np.min(d2))))
    return best


def obstacle_clearance(
    keepouts: Sequence[KeepOut], px: Any, py: Any, zones: Sequence[Any] = ()
) -> np.ndarray:
    """Horizontal distance outside the nearest keep-out cylinder or no-fly polygon [m]
    (negative inside; inf without any)."""
    px, py = np.asarray(px, float), np.asarray(py, float)
    parts = [horizontal_clearance(px, py, k, smooth_m=0.0) for k in keepouts]
    parts += [z.clearance(px, py) for z in zones]
    if not parts:
        return np.full(np.broadcast_shapes(px.shape, py.shape), np.inf)
    return np.min(parts, axis=0)


def ground_clearance(terrain: Any, px: Any, py: Any, pz: Any) -> np.ndarray:
    """Height above the terrain's exact surface [m]; -inf where it has no data."""
    h = height_above(terrain.height_exact, px, py, pz)
    return np.where(np.isnan(h), -np.inf, h)


def checked_state_bounds(state_bounds: np.ndarray, ceiling_m: float) -> np.ndarray:
    """The (12, 2) bounds every vehicle's states are checked against: the model's, with
    the ceiling on z, and positions free (the leader's NLP box over an elevation model
    keeps its followers inside the data; the ground clearance checks where they are)."""
    sb = np.array(state_bounds, dtype=float, copy=True)
    sb[0:2] = (-np.inf, np.inf)
    sb[2, 1] = min(sb[2, 1], ceiling_m)
    return sb
