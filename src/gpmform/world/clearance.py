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

from .obstacles import KeepOut

__all__ = ["checked_state_bounds", "ground_clearance", "obstacle_clearance"]


def obstacle_clearance(
    keepouts: Sequence[KeepOut], px: Any, py: Any, zones: Sequence[Any] = ()
) -> np.ndarray:
    """Horizontal distance outside the nearest keep-out cylinder or no-fly polygon [m]
    (negative inside; inf without any)."""
    px, py = np.asarray(px, float), np.asarray(py, float)
    parts = [np.hypot(px - k.x_m, py - k.y_m) - k.radius_m for k in keepouts]
    parts += [z.clearance(px, py) for z in zones]
    if not parts:
        return np.full(np.broadcast_shapes(px.shape, py.shape), np.inf)
    return np.min(parts, axis=0)


def ground_clearance(terrain: Any, px: Any, py: Any, pz: Any) -> np.ndarray:
    """Height above the terrain's exact surface [m]; -inf where it has no data."""
    h = pz - terrain.height_exact(px, py)
    return np.where(np.isnan(h), -np.inf, h)


def checked_state_bounds(state_bounds: np.ndarray, ceiling_m: float) -> np.ndarray:
    """The (12, 2) bounds every vehicle's states are checked against: the model's, with
    the ceiling on z, and positions free (the leader's NLP box over an elevation model
    keeps its followers inside the data; the ground clearance checks where they are)."""
    sb = np.array(state_bounds, dtype=float, copy=True)
    sb[0:2] = (-np.inf, np.inf)
    sb[2, 1] = min(sb[2, 1], ceiling_m)
    return sb
