"""A wind field seen from a replan: the scenario's field shifted in time, plus a correction."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gpmform._backend import is_casadi

__all__ = ["ForecastWind"]


class ForecastWind:
    """``base(t + t_shift, p) + bias``: the wind on a replan's clock (t = 0 at the replan).

    Parameters
    ----------
    base : WindField
        The scenario's wind, on the mission clock.
    t_shift : float or CasADi scalar
        Mission time of the replan [s].
    bias : sequence of 3 floats or CasADi (3, 1)
        Forecast correction added everywhere [m/s], world axes (a steady update of the
        forecast: the measured mean wind minus the planned one, say).
    """

    def __init__(self, base: Any, t_shift: Any = 0.0, bias: Any = (0.0, 0.0, 0.0)) -> None:
        self.base = base
        self.t_shift = t_shift
        self.bias = bias if is_casadi(bias) else np.asarray(bias, dtype=float).reshape(3)
        self.names = tuple(getattr(base, "names", ())) + ("forecast_bias",)

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        v = self.base.velocity_world(t + self.t_shift, p_world)
        if is_casadi(v, self.bias):
            return v + ca.vertcat(self.bias)
        v = np.asarray(v, dtype=float)
        return v + self.bias.reshape((3,) + (1,) * (v.ndim - 1))

    def breakpoints(self) -> tuple[float, ...]:
        """The base field's non-smooth instants after the replan, on the replan's clock."""
        dt = float(self.t_shift)
        return tuple(b - dt for b in self.base.breakpoints() if b > dt)

    def __repr__(self) -> str:
        return f"ForecastWind({self.base!r}, t_shift={self.t_shift}, bias={self.bias})"
