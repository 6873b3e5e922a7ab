"""A seeded, spatially correlated random wind: a frozen horizontal perturbation field.

    delta_c(x, y) = sigma sqrt(2 / K) sum_k cos(kappa_k . (x, y) + phi_ck),   c = u, v,

with the K wave vectors kappa_k drawn from N(0, I / L^2) and the phases phi_ck uniform in
[0, 2 pi), both from a seeded generator (random Fourier features: the sum is a
stationary Gaussian field, in the limit of many modes, whose two components are
independent with the covariance sigma^2 exp(-|r|^2 / (2 L^2)) at separation r; each
realisation is C-infinity). It models how much a gridded forecast's wind is off over the
site: vehicles a distance r apart meet errors correlated by exp(-r^2 / (2 L^2)). Valid on
CasADi and NumPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from gpmform._backend import check_real, is_casadi, shown

from .dryden import seeded_rng

__all__ = ["CorrelatedWind"]


@dataclass(frozen=True)
class CorrelatedWind:
    """Seeded horizontal wind perturbation with a Gaussian spatial correlation.

    Parameters
    ----------
    sigma_mps : float
        Standard deviation of each horizontal component [m/s], >= 0.
    length_m : float
        Correlation length L [m], > 0: the covariance falls to exp(-1/2) at r = L.
    seed : int or numpy.random.Generator
        Same seed, same field.
    n_modes : int
        Number of cosines K per component, >= 1 (default 64).
    """

    sigma_mps: float
    length_m: float
    seed: Any = 0
    n_modes: int = 64
    wavevectors: np.ndarray = field(init=False, repr=False, compare=False)
    phases: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_real("CorrelatedWind", "sigma_mps", self.sigma_mps, ">=0")
        check_real("CorrelatedWind", "length_m", self.length_m, ">0")
        if isinstance(self.n_modes, bool) or not isinstance(self.n_modes, int) or self.n_modes < 1:
            raise ValueError(
                f"CorrelatedWind.n_modes must be an integer >= 1 (got {shown(self.n_modes)})"
            )
        rng = seeded_rng("CorrelatedWind", self.seed)
        k = rng.normal(0.0, 1.0 / self.length_m, (self.n_modes, 2))
        object.__setattr__(self, "wavevectors", k)
        object.__setattr__(self, "phases", rng.uniform(0.0, 2.0 * math.pi, (2, self.n_modes)))

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Perturbation velocity [m/s], world axes (horizontal; frozen in time)."""
        a = self.sigma_mps * math.sqrt(2.0 / self.n_modes)
        kx, ky = self.wavevectors[:, 0], self.wavevectors[:, 1]
        if is_casadi(t, p_world):
            arg = ca.DM(kx) * p_world[0] + ca.DM(ky) * p_world[1]
            u = a * ca.sum1(ca.cos(arg + ca.DM(self.phases[0])))
            v = a * ca.sum1(ca.cos(arg + ca.DM(self.phases[1])))
            return ca.vertcat(u, v, 0 * u)
        p = np.asarray(p_world, dtype=float)
        shape = np.broadcast_shapes(np.shape(t), p.shape[1:])
        x = np.broadcast_to(p[0], shape)[..., None]
        y = np.broadcast_to(p[1], shape)[..., None]
        arg = x * kx + y * ky
        u = a * np.cos(arg + self.phases[0]).sum(axis=-1)
        v = a * np.cos(arg + self.phases[1]).sum(axis=-1)
        return np.stack([u, v, np.zeros(shape)])

    def breakpoints(self) -> tuple[float, ...]:
        """Smooth: none."""
        return ()
