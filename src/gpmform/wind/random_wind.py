"""Random ("noisy") wind, the seed's V_ron: a seeded, smooth sum of cosines.

    V(t) = sum_k a_k cos(w_k t + phi_k),   k = 1..n_modes,

along a fixed direction. The band [2 pi f_min, 2 pi f_max] (rad/s) is split into
``n_modes`` log-spaced bins; w_k is drawn uniformly inside bin k and phi_k uniformly in
[0, 2 pi), both from a seeded generator. The amplitudes follow the target one-sided
spectrum S(w) (von Karman or Dryden longitudinal, turned into time by Taylor's hypothesis
at ``mean_speed_mps``): a_k = sqrt(2 P_k), P_k = c * integral of S over bin k, with c chosen
so that the mean square sum(a_k^2) / 2 is exactly sigma^2. The process is C-infinity in t
and usable inside the optimiser.

Amplitude: the seed gives a maximum V_rmax (4.1 m/s). We read it as a ``peak_factor``-sigma
value: sigma = V_rmax / peak_factor (default 3, so sigma = 1.367 m/s); with many modes V is
close to Gaussian and |V| exceeds V_rmax about 0.3 % of the time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy import integrate

from gpmform._backend import check_real, is_casadi, shown

from .base import along, direction_world
from .dryden import low_altitude_scales, seeded_rng

__all__ = ["RandomWind", "spectrum_one_sided"]

_SPECTRA = ("von_karman", "dryden")
#: most cosines of one random wind (the scenario limit, docs/scenario.md "Limits")
MAX_MODES = 1000


def spectrum_one_sided(
    omega: Any, sigma_mps: float, length_m: float, speed_mps: float, kind: str = "von_karman"
) -> Any:
    """One-sided temporal PSD of longitudinal turbulence [(m/s)^2 / (rad/s)].

    von Karman: S(w) = sigma^2 (2 L / (pi U)) / (1 + (1.339 L w / U)^2)^(5/6);
    Dryden:     S(w) = sigma^2 (2 L / (pi U)) / (1 + (L w / U)^2).
    Both integrate to sigma^2 over w in [0, inf).
    """
    om = np.asarray(omega, dtype=float)
    x = length_m * om / speed_mps
    pre = sigma_mps**2 * 2.0 * length_m / (math.pi * speed_mps)
    if kind == "von_karman":
        return pre / (1.0 + (1.339 * x) ** 2) ** (5.0 / 6.0)
    if kind == "dryden":
        return pre / (1.0 + x**2)
    raise ValueError(f"spectrum must be one of {_SPECTRA} (got {shown(kind)})")


@dataclass(frozen=True)
class RandomWind:
    """Seeded smooth random wind (see the module docstring).

    Parameters
    ----------
    v_max_mps : float
        The seed's V_rmax [m/s], >= 0 (4.1); sigma = v_max_mps / peak_factor.
    seed : int or numpy.random.Generator
        Same seed, same realisation.
    n_modes : int
        Number of cosines, >= 1 (default 48).
    peak_factor : float
        V_rmax / sigma, > 0 (default 3).
    spectrum : {"von_karman", "dryden"}
    length_scale_m : float or None
        Turbulence scale L [m]; None takes the MIL low-altitude L_u at 5 m (36.6 m).
    mean_speed_mps : float
        Frozen-turbulence convection speed U [m/s], > 0 (about the flight speed, 5).
    f_min_hz, f_max_hz : float
        Band of the modes [Hz], 0 < f_min < f_max.
    azimuth_deg, elevation_deg : float
        Direction the air moves toward [deg].
    """

    v_max_mps: float
    seed: Any = 0
    n_modes: int = 48
    peak_factor: float = 3.0
    spectrum: str = "von_karman"
    length_scale_m: float | None = None
    mean_speed_mps: float = 5.0
    f_min_hz: float = 1e-3
    f_max_hz: float = 2.0
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    amplitudes_mps: np.ndarray = field(init=False, repr=False, compare=False)
    omegas_radps: np.ndarray = field(init=False, repr=False, compare=False)
    phases_rad: np.ndarray = field(init=False, repr=False, compare=False)
    band_edges_radps: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        w = "RandomWind"
        check_real(w, "v_max_mps", self.v_max_mps, ">=0")
        if isinstance(self.n_modes, bool) or not isinstance(self.n_modes, (int, np.integer)):
            raise ValueError(f"{w}.n_modes must be an integer (got {shown(self.n_modes)})")
        if self.n_modes < 1:
            raise ValueError(f"{w}.n_modes must be >= 1 (got {shown(self.n_modes)})")
        check_real(w, "peak_factor", self.peak_factor, ">0")
        if self.spectrum not in _SPECTRA:
            raise ValueError(f"{w}.spectrum must be one of {_SPECTRA} (got {shown(self.spectrum)})")
        if self.length_scale_m is None:
            object.__setattr__(self, "length_scale_m", low_altitude_scales(5.0)[0])
        check_real(w, "length_scale_m", self.length_scale_m, ">0")
        check_real(w, "mean_speed_mps", self.mean_speed_mps, ">0")
        check_real(w, "f_min_hz", self.f_min_hz, ">0")
        check_real(w, "f_max_hz", self.f_max_hz, ">0")
        if not self.f_max_hz > self.f_min_hz:
            raise ValueError(f"{w}.f_max_hz must be > f_min_hz (got {shown(self.f_max_hz)})")
        check_real(w, "azimuth_deg", self.azimuth_deg)
        check_real(w, "elevation_deg", self.elevation_deg)

        if self.n_modes > MAX_MODES:
            raise ValueError(f"{w}.n_modes must be <= {MAX_MODES} (got {self.n_modes!r})")
        # every value the modes are computed from, in a range where they stay finite
        for name in ("v_max_mps", "f_max_hz", "length_scale_m", "mean_speed_mps"):
            v = getattr(self, name)
            if not 1e-12 <= abs(v) <= 1e6 and v != 0:
                raise ValueError(f"{w}.{name} must lie within [1e-12, 1e6] (got {shown(v)})")
        rng = seeded_rng(w, self.seed)
        edges = 2 * math.pi * np.geomspace(self.f_min_hz, self.f_max_hz, self.n_modes + 1)
        lo, hi = edges[:-1], edges[1:]
        omegas = rng.uniform(lo, hi)
        phases = rng.uniform(0.0, 2 * math.pi, self.n_modes)
        power = np.array(
            [
                integrate.quad(self._target, a, b, epsrel=1e-10)[0]
                for a, b in zip(lo, hi, strict=True)
            ]
        )
        sigma = self.sigma_mps
        power *= sigma**2 / power.sum()
        object.__setattr__(self, "amplitudes_mps", np.sqrt(2.0 * power))
        object.__setattr__(self, "omegas_radps", omegas)
        object.__setattr__(self, "phases_rad", phases)
        object.__setattr__(self, "band_edges_radps", edges)

    @property
    def _length_m(self) -> float:
        """The length scale [m] (``__post_init__`` sets the default for None)."""
        assert self.length_scale_m is not None
        return self.length_scale_m

    def _target(self, omega: float) -> float:
        return float(
            spectrum_one_sided(omega, 1.0, self._length_m, self.mean_speed_mps, self.spectrum)
        )

    @property
    def sigma_mps(self) -> float:
        """RMS speed sigma = v_max_mps / peak_factor [m/s]."""
        return self.v_max_mps / self.peak_factor

    def target_psd(self, omega: Any) -> np.ndarray:
        """The realised target PSD [(m/s)^2/(rad/s)]: the spectrum restricted to the band
        and rescaled so that it carries sigma^2 (zero outside the band)."""
        om = np.asarray(omega, dtype=float)
        lo, hi = self.band_edges_radps[0], self.band_edges_radps[-1]
        total = integrate.quad(self._target, lo, hi, epsrel=1e-10, limit=200)[0]
        s = spectrum_one_sided(om, 1.0, self._length_m, self.mean_speed_mps, self.spectrum)
        return np.where((om >= lo) & (om <= hi), s * self.sigma_mps**2 / total, 0.0)

    def speed(self, t: Any) -> Any:
        """Signed random speed [m/s] along the direction at time ``t`` [s]."""
        if is_casadi(t):
            args = ca.DM(self.omegas_radps) * t + ca.DM(self.phases_rad)
            return ca.dot(ca.DM(self.amplitudes_mps), ca.cos(args))
        t_arr = np.asarray(t, dtype=float)
        args = np.multiply.outer(t_arr, self.omegas_radps) + self.phases_rad
        return np.cos(args) @ self.amplitudes_mps

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes (a function of time only)."""
        d = direction_world(self.azimuth_deg, self.elevation_deg)
        return along(d, self.speed(t), t, p_world)

    def breakpoints(self) -> tuple[float, ...]:
        """Smooth: none."""
        return ()
