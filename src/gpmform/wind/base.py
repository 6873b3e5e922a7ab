"""The wind-field protocol and helpers shared by the components."""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from gpmform._backend import casadi_like, is_casadi

__all__ = ["WindField", "direction_world", "wind_at", "wind_function", "wind_rate"]


@runtime_checkable
class WindField(Protocol):
    """A wind model: air velocity in world axes at a time and a position.

    Implementations accept CasADi symbols (``t`` scalar, ``p_world`` 3x1) and NumPy values
    (``t`` float or shape (N,); ``p_world`` shape (3,) or (3, N)).
    """

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes: shape (3,) / (3, N) for NumPy, 3x1 for CasADi."""
        ...

    def breakpoints(self) -> tuple[float, ...]:
        """Instants [s] where the wind is not smooth in time (empty if smooth)."""
        ...


def direction_world(azimuth_deg: float, elevation_deg: float) -> tuple[float, float, float]:
    """Unit vector the air moves TOWARD, world axes.

    ``azimuth_deg`` is measured from +x toward +y (counter-clockwise seen from above);
    ``elevation_deg`` is positive upward. Not the meteorological "wind from" convention.
    """
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


def along(direction: tuple[float, float, float], s: Any, t: Any, p_world: Any) -> Any:
    """Scalar profile ``s`` times a fixed direction, shaped like the inputs."""
    if is_casadi(s, t, p_world):
        out = ca.vertcat(*(s * d for d in direction))
        if isinstance(out, ca.DM) and is_casadi(t, p_world):
            out = casadi_like(out, t, p_world)
        return out
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(s.shape, np.shape(t), np.shape(p_world)[1:])
    s = np.broadcast_to(s, shape)
    return np.stack([s * d for d in direction])


def wind_function(field: WindField, name: str = "wind") -> ca.Function:
    """``field.velocity_world`` as a :class:`casadi.Function` ``(t, p[3]) -> v[3]``."""
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 3)
    v = field.velocity_world(t, p)
    return ca.Function(name, [t, p], [ca.vertcat(v)], ["t", "p_world"], ["v_world"])


def wind_at(field: WindField, t: Any, positions: Any) -> np.ndarray:
    """The wind [m/s] each vehicle meets along its path, NumPy.

    Parameters
    ----------
    field : WindField
    t : ndarray, shape (M,)
        Times [s].
    positions : ndarray, shape (V, M, 3)
        Every vehicle's position [m] at those times, world axes.

    Returns
    -------
    ndarray, shape (V, M, 3)
    """
    p = np.asarray(positions, dtype=float)
    t = np.broadcast_to(np.asarray(t, dtype=float), p.shape[:2])
    v = np.asarray(field.velocity_world(t, np.moveaxis(p, 2, 0)), dtype=float)
    return np.moveaxis(np.broadcast_to(v, (3, *p.shape[:2])), 0, 2)


def wind_rate(field: WindField, t: Any, p_world: Any, v_world: Any) -> Any:
    """Rate of change of the wind seen by a vehicle moving with velocity ``v_world``.

    dV/dt = dV/dt|_p + (dV/dp) v, by algorithmic differentiation of the field. Works for
    numeric (``t`` float, ``p``, ``v`` shape (3,)) and CasADi inputs; returns shape (3,)
    for NumPy input, a 3x1 CasADi value otherwise.
    """
    ts = ca.SX.sym("t")
    ps = ca.SX.sym("p", 3)
    vs = ca.SX.sym("v", 3)
    w = ca.vertcat(field.velocity_world(ts, ps))
    rate = ca.jacobian(w, ts) + ca.jtimes(w, ps, vs)
    f = ca.Function("wind_rate", [ts, ps, vs], [rate])
    out = f(t, p_world, v_world)
    if is_casadi(t, p_world, v_world):
        return out
    return np.asarray(out, dtype=float).ravel()
