"""Every vehicle's planned motion at any time: the reference the exports sample and fit.

The leader (or, for a joint plan, every vehicle) comes from the solved phase's own
polynomials (:meth:`gpmform.ocp.PhaseSolution.interpolate`), so positions, velocities and
the state derivatives (accelerations, attitude accelerations) are the planner's. A
transformed plan's phase is the leader's only; a follower is the leader plus its
difference from the leader on the sample grid, interpolated by a cubic spline (for a
translating formation that difference is constant, so followers are as exact as the
leader). A plan without a phase (built with ``Plan.from_trajectory``) is splined whole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = ["PlanCurves", "Samples"]

#: Half-width [s] of the central difference that gives the jerk from the acceleration
#: (a GPM state's derivative jumps slightly at segment ends; a sample-wide difference
#: keeps such a jump from looking like a spike).
JERK_STEP_S = 0.05


@dataclass
class Samples:
    """The plan at times ``t`` (N,), for V vehicles (ENU world frame, SI units).

    Attributes
    ----------
    t : ndarray, shape (N,)
    states : ndarray, shape (V, N, 12)
    controls : ndarray, shape (V, N, 4)
    rates : ndarray, shape (V, N, 12)
        Time derivatives of the states (so ``rates[..., 3:6]`` is the acceleration).
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    rates: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.states[..., 0:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.states[..., 3:6]

    @property
    def acceleration(self) -> np.ndarray:
        return self.rates[..., 3:6]

    @property
    def yaw(self) -> np.ndarray:
        return self.states[..., 8]

    @property
    def yaw_rate(self) -> np.ndarray:
        return self.states[..., 11]

    @property
    def thrust(self) -> np.ndarray:
        return self.controls[..., 0]


class PlanCurves:
    """Evaluate a :class:`gpmform.Plan` at arbitrary times in [t0, tf]."""

    def __init__(self, plan) -> None:
        self.plan = plan
        self.t0, self.tf = float(plan.t[0]), float(plan.t[-1])
        n_v = plan.n_vehicles
        ps = plan.phase
        nx = None if ps is None else ps.x_points.shape[1]
        self._phase = ps
        if nx == 12 * n_v and n_v > 1:
            self.mode = "phase"
        elif nx == 12:
            self.mode = "leader"
        else:
            self.mode = "spline"
        if self.mode == "leader":
            ds = plan.states - plan.states[0:1]
            du = plan.controls - plan.controls[0:1]
        else:
            ds, du = plan.states, plan.controls
        axis = 1
        self._ds = CubicSpline(plan.t, ds, axis=axis)
        self._du = CubicSpline(plan.t, du, axis=axis)
        self._dds = self._ds.derivative()

    def __call__(self, t: np.ndarray) -> Samples:
        """The plan at times ``t`` (clipped to [t0, tf])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t0, self.tf)
        n_v = self.plan.n_vehicles
        if self.mode == "spline":
            return Samples(t, self._ds(t), self._du(t), self._dds(t))
        x, u, xd = self._phase.interpolate(t, derivative=True)
        if self.mode == "phase":
            states = np.stack([x[:, 12 * i : 12 * i + 12] for i in range(n_v)])
            controls = np.stack([u[:, 4 * i : 4 * i + 4] for i in range(n_v)])
            rates = np.stack([xd[:, 12 * i : 12 * i + 12] for i in range(n_v)])
            return Samples(t, states, controls, rates)
        states = x[None] + self._ds(t)
        controls = u[None] + self._du(t)
        rates = xd[None] + self._dds(t)
        return Samples(t, states, controls, rates)

    def jerk(self, t: np.ndarray) -> np.ndarray:
        """Time derivative of the state rates (jerk in [..., 3:6]), shape (V, N, 12)."""
        h = JERK_STEP_S
        t = np.asarray(t, dtype=float)
        lo = np.clip(t - h, self.t0, self.tf)
        hi = np.clip(t + h, self.t0, self.tf)
        a_lo, a_hi = self(lo).rates, self(hi).rates
        return (a_hi - a_lo) / (hi - lo)[None, :, None]

    def grid(self, rate_hz: float) -> np.ndarray:
        """Times from t0 to tf at ``rate_hz`` (tf included)."""
        n = int(np.floor((self.tf - self.t0) * rate_hz + 1e-9))
        t = self.t0 + np.arange(n + 1) / rate_hz
        if self.tf - t[-1] > 1e-9:
            t = np.append(t, self.tf)
        return t
