"""Keep-out cylinders and clearance functions (CasADi and NumPy)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from gpmform._backend import ops_for, shown

__all__ = ["KeepOut", "horizontal_clearance", "horizontal_clearance_sq"]


@dataclass(frozen=True)
class KeepOut:
    """A vertical cylinder (x_n, y_n, R_n) the flight path must stay out of.

    Parameters
    ----------
    x_m, y_m : float
        Axis position [m].
    radius_m : float
        Radius R_n [m], > 0.
    peak_index : int or None
        Index of the terrain peak it came from, if any.
    label : str
        Where it came from, for messages (default: the peak, ``terrain.peaks[i]``).
    """

    x_m: float
    y_m: float
    radius_m: float
    peak_index: int | None = None
    label: str = ""

    @property
    def source(self) -> str:
        """What made it, as a scenario key: ``terrain.peaks[i]``, the label, or "a peak"."""
        if self.label:
            return self.label
        return f"terrain.peaks[{self.peak_index}]" if self.peak_index is not None else "a peak"

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "radius_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"KeepOut.{name} must be a finite number (got {shown(v)})")
        if not self.radius_m > 0:
            raise ValueError(f"KeepOut.radius_m must be > 0 (got {shown(self.radius_m)})")


def axis_distance_sq(x: Any, y: Any, keepout: KeepOut) -> Any:
    """dx^2 + dy^2 [m^2]: the squared horizontal distance to the cylinder's axis, the one
    definition every keep-out row and check derives from (CasADi or NumPy)."""
    dx, dy = x - keepout.x_m, y - keepout.y_m
    return dx * dx + dy * dy


def horizontal_clearance(x: Any, y: Any, keepout: KeepOut, *, smooth_m: float = 1e-3) -> Any:
    """Smooth horizontal distance to the cylinder wall [m]; >= 0 means outside.

    sqrt(dx^2 + dy^2 + eps^2) - eps - R with eps = ``smooth_m``: C-infinity everywhere
    (also on the axis), never larger than the exact sqrt(dx^2 + dy^2) - R, and within eps
    of it. ``smooth_m = 0`` gives the exact form (not differentiable on the axis).

    Parameters
    ----------
    x, y : float, ndarray or CasADi
        Position [m].
    keepout : KeepOut
    """
    op = ops_for(x, y)
    return op.sqrt(axis_distance_sq(x, y, keepout) + smooth_m**2) - smooth_m - keepout.radius_m


def horizontal_clearance_sq(x: Any, y: Any, keepout: KeepOut) -> Any:
    """Polynomial form dx^2 + dy^2 - R^2 [m^2]; >= 0 exactly when outside the cylinder."""
    return axis_distance_sq(x, y, keepout) - keepout.radius_m**2
