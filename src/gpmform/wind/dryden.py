"""Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797 low altitude), for simulation only.

The three turbulence channels (longitudinal u along ``azimuth_deg``, lateral v horizontal
and perpendicular to it, vertical w) are white noise from a seeded
:class:`numpy.random.Generator` passed through the Dryden forming filters

    H_u(s) = K_u / (1 + tau_u s),
    H_v(s) = K_v (1 + sqrt(3) tau_v s) / (1 + tau_v s)^2,   (and the same form for w)

with tau = L / V (Taylor's frozen-turbulence hypothesis at airspeed V), discretised by the
exact sampling of the continuous process at step ``dt_s`` (an ARMA recursion run by
``scipy.signal.lfilter``, see :func:`_arma`): the samples have exactly the Dryden
autocovariance, hence the MIL intensity as their stationary standard deviation; a burn-in
of 20 time constants is discarded so the record starts stationary. The record is generated once, at
construction, on the grid 0, dt, ..., duration; :meth:`DrydenTurbulence.velocity_world`
interpolates it linearly in time and ignores position (every vehicle sees the same gusts).
Not smooth, not symbolic: never put it inside the optimiser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import linalg, signal

from gpmform._backend import check_real, is_casadi, shown

from .base import direction_world

__all__ = ["DrydenTurbulence", "low_altitude_intensities", "low_altitude_scales"]

_FT = 0.3048  # m per ft


def _h_ft(altitude_m: float) -> float:
    # the low-altitude model holds for 10 ft <= h <= 1000 ft; clamp outside that band
    return min(max(altitude_m / _FT, 10.0), 1000.0)


def low_altitude_scales(altitude_m: float) -> tuple[float, float, float]:
    """Turbulence scale lengths (L_u, L_v, L_w) [m] at ``altitude_m``.

    MIL-F-8785C low altitude (h in ft): L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2.
    (MIL-HDBK-1797 writes the same spectra with 2 L_v and 2 L_w; the filters are equal.)
    h is clamped to [10, 1000] ft.
    """
    h = _h_ft(altitude_m)
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2
    return (l_uv * _FT, l_uv * _FT, h * _FT)


def low_altitude_intensities(w20_mps: float, altitude_m: float) -> tuple[float, float, float]:
    """Turbulence intensities (sigma_u, sigma_v, sigma_w) [m/s].

    sigma_w = 0.1 W20 and sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    W20 the wind speed at 20 ft (light 15 kt = 7.7 m/s, moderate 30 kt, severe 45 kt).
    """
    h = _h_ft(altitude_m)
    sw = 0.1 * w20_mps
    suv = sw / (0.177 + 0.000823 * h) ** 0.4
    return (suv, suv, sw)


def _arma(kind: str, tau: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ARMA recursion of the Dryden process sampled every ``dt`` (unit variance).

    The continuous forming filter is written in state space (A, B, C); its stationary
    covariance P solves A P + P A^T + B B^T = 0 and the sampled process has autocovariance
    R_k = C expm(A dt)^k P C^T. Sampling an order-n linear system gives an ARMA(n, n-1)
    process whose AR polynomial is the characteristic polynomial of expm(A dt); the MA part
    follows from the autocovariances of the AR-filtered sequence (spectral factorisation).
    """
    if kind == "u":
        num, den = [1.0], [tau, 1.0]
    else:
        num, den = [math.sqrt(3.0) * tau, 1.0], [tau * tau, 2.0 * tau, 1.0]
    a_c, b_c, c_c, _ = signal.tf2ss(num, den)
    p_cov = linalg.solve_continuous_lyapunov(a_c, -b_c @ b_c.T)
    phi = linalg.expm(a_c * dt)
    n = a_c.shape[0]
    r = []
    m = p_cov
    for _ in range(2 * n + 1):
        r.append(float((c_c @ m @ c_c.T)[0, 0]))
        m = phi @ m
    ar = np.real(np.poly(phi))  # [1, a1, ..., an]

    def cov(k: int) -> float:
        return r[abs(k)]

    # autocovariances of z_k = sum_i ar_i y_{k-i}, an MA(n-1) sequence
    rz = [
        sum(ar[i] * ar[j] * cov(lag + i - j) for i in range(n + 1) for j in range(n + 1))
        for lag in range(n)
    ]
    if n == 1:
        ma = np.array([math.sqrt(rz[0])])
    else:  # MA(1): rz0 = s^2 (1 + b^2), rz1 = s^2 b, |b| < 1
        rho = rz[1] / rz[0]
        b = 0.0 if rho == 0 else (1.0 - math.sqrt(1.0 - 4.0 * rho * rho)) / (2.0 * rho)
        s2 = rz[0] / (1.0 + b * b)
        ma = math.sqrt(s2) * np.array([1.0, b])
    return ma / math.sqrt(r[0]), ar


@dataclass(frozen=True)
class DrydenTurbulence:
    """Seeded Dryden turbulence record (simulation only; see the module docstring).

    Parameters
    ----------
    w20_mps : float
        Wind speed at 20 ft [m/s] that sets the intensities (default 7.7: light).
    altitude_m : float
        Flight height above ground [m] that sets scales and intensities.
    airspeed_mps : float
        Airspeed V [m/s] of the frozen-turbulence time scaling, > 0.
    duration_s : float
        Length of the record [s], > 0.
    dt_s : float
        Time step of the record [s], > 0 and well below the shortest tau = L / V.
    seed : int or numpy.random.Generator
        Randomness; the same seed gives the same record.
    azimuth_deg : float
        Direction of the longitudinal channel [deg] (usually the mean wind or track).
    """

    w20_mps: float = 7.7
    altitude_m: float = 5.0
    airspeed_mps: float = 5.0
    duration_s: float = 400.0
    dt_s: float = 0.05
    seed: Any = 0
    azimuth_deg: float = 0.0
    _record: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_real("DrydenTurbulence", "w20_mps", self.w20_mps, ">=0")
        check_real("DrydenTurbulence", "altitude_m", self.altitude_m, ">0")
        check_real("DrydenTurbulence", "airspeed_mps", self.airspeed_mps, ">0")
        check_real("DrydenTurbulence", "duration_s", self.duration_s, ">0")
        check_real("DrydenTurbulence", "dt_s", self.dt_s, ">0")
        check_real("DrydenTurbulence", "azimuth_deg", self.azimuth_deg)
        rng = seeded_rng("DrydenTurbulence", self.seed)
        scales = low_altitude_scales(self.altitude_m)
        sig = low_altitude_intensities(self.w20_mps, self.altitude_m)
        n = int(math.ceil(self.duration_s / self.dt_s)) + 1
        channels = []
        for kind, length, sigma in zip("uvw", scales, sig, strict=True):
            tau = length / self.airspeed_mps
            b, a = _arma(kind, tau, self.dt_s)
            burn = int(20 * tau / self.dt_s) + 1
            noise = rng.standard_normal(n + burn)
            channels.append(sigma * signal.lfilter(b, a, noise)[burn:])
        u, v, w = channels
        du = direction_world(self.azimuth_deg, 0.0)
        dv = direction_world(self.azimuth_deg + 90.0, 0.0)
        rec = np.stack([u * du[0] + v * dv[0], u * du[1] + v * dv[1], w])
        object.__setattr__(self, "_record", rec)

    @property
    def times_s(self) -> np.ndarray:
        """Record time grid [s], shape (M,)."""
        return np.arange(self._record.shape[1]) * self.dt_s

    @property
    def record_world(self) -> np.ndarray:
        """Turbulence velocities on :attr:`times_s`, world axes [m/s], shape (3, M)."""
        return self._record.copy()

    @property
    def intensities_mps(self) -> tuple[float, float, float]:
        """Target (sigma_u, sigma_v, sigma_w) [m/s]."""
        return low_altitude_intensities(self.w20_mps, self.altitude_m)

    @property
    def scales_m(self) -> tuple[float, float, float]:
        """(L_u, L_v, L_w) [m]."""
        return low_altitude_scales(self.altitude_m)

    def velocity_world(self, t: Any, p_world: Any) -> np.ndarray:
        """Turbulence velocity [m/s], world axes, linear in time between record samples.

        Parameters
        ----------
        t : float or ndarray, shape (N,)
            Time [s] in [0, duration_s].
        p_world : ndarray, shape (3,) or (3, N)
            Ignored (every point sees the same record).

        Returns
        -------
        ndarray, shape (3,) or (3, N)
        """
        if is_casadi(t, p_world):
            raise TypeError(
                "DrydenTurbulence is simulation-only (numeric, not smooth); use RandomWind "
                "inside the optimiser"
            )
        t_arr = np.asarray(t, dtype=float)
        t_max = self.times_s[-1]
        if np.any(t_arr < 0) or np.any(t_arr > t_max + 1e-9):
            raise ValueError(
                f"DrydenTurbulence evaluated at t outside [0, {t_max}] s; build it with a "
                "longer duration_s"
            )
        grid = self.times_s
        return np.stack([np.interp(t_arr, grid, self._record[i]) for i in range(3)])

    def breakpoints(self) -> tuple[float, ...]:
        """Not smooth anywhere; no breakpoints are listed (do not plan through it)."""
        return ()


def seeded_rng(where: str, seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{where}.seed must be a non-negative integer (got {shown(seed)})")
    return np.random.default_rng(int(seed))
