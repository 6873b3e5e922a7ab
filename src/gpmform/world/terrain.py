"""Terrain: the seed's base surface z1 plus Gaussian peaks z2, and its keep-out cylinders.

    z1(x, y) = A * sabs(sin(y' + a) + b sin(x') + c cos(d r') + e cos(y') + f sin(g r'))
    z2(x, y) = sum_i h_i exp(-((x - x_i)/sx_i)^2 - ((y - y_i)/sy_i)^2)
    z(x, y)  = z1 + z2

with x' = x / L, y' = y / L (L = ``length_scale_m``), r' = sqrt(x'^2 + y'^2 + eps^2),
sabs(u) = sqrt(u^2 + eps^2) (eps = ``smooth_eps``) and A = ``amplitude_m``. The seed's
z1 uses |.| and the bare radius, with unit scale (a 6 m ripple); the smooth forms make the
surface C-infinity for the optimiser and overestimate |u| by at most eps (conservative).
:meth:`Terrain.height` is the one used by the optimiser, on CasADi and NumPy alike;
:meth:`Terrain.height_exact` is the seed's exact-abs form, NumPy only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from gpmform._backend import NUMPY, ops_for, shown
from gpmform._backend import check_real as _check

from .clearance import height_above
from .obstacles import KeepOut

__all__ = ["SEED_TERRAIN", "BaseTerrain", "Peak", "Terrain", "terrain_from_dict"]


@dataclass(frozen=True)
class Peak:
    """One Gaussian peak of z2 (all in metres).

    Parameters
    ----------
    x_m, y_m : float
        Centre [m].
    height_m : float
        Peak height h_i [m], > 0.
    sigma_x_m, sigma_y_m : float
        Decay lengths x_si, y_si [m], > 0 (the seed's exp(-((x - x_i)/x_si)^2 ...), so
        sigma here is sqrt(2) times a Gaussian standard deviation).
    """

    x_m: float
    y_m: float
    height_m: float
    sigma_x_m: float
    sigma_y_m: float

    def __post_init__(self) -> None:
        _check("Peak", "x_m", self.x_m)
        _check("Peak", "y_m", self.y_m)
        _check("Peak", "height_m", self.height_m, ">0")
        _check("Peak", "sigma_x_m", self.sigma_x_m, ">0")
        _check("Peak", "sigma_y_m", self.sigma_y_m, ">0")

    def height(self, x: Any, y: Any) -> Any:
        """This peak's contribution [m] at (x, y)."""
        op = ops_for(x, y)
        qx = (x - self.x_m) / self.sigma_x_m
        qy = (y - self.y_m) / self.sigma_y_m
        return self.height_m * op.exp(-(qx * qx) - qy * qy)


@dataclass(frozen=True)
class BaseTerrain:
    """Parameters of the base surface z1 (see the module docstring).

    a..g are the seed's dimensionless coefficients (not given in the seed; default 1).
    ``length_scale_m`` L stretches the surface horizontally (the seed's L = 1 m gives a
    6 m ripple; default 100 m, gently rolling). ``amplitude_m`` A scales it vertically
    (default 0.25 m, so z1 <= 1.25 m stays below the seed's 2 m start and end heights).
    ``smooth_eps`` is the dimensionless smoothing of |.| and of the radius.
    """

    a: float = 1.0
    b: float = 1.0
    c: float = 1.0
    d: float = 1.0
    e: float = 1.0
    f: float = 1.0
    g: float = 1.0
    length_scale_m: float = 100.0
    amplitude_m: float = 0.25
    smooth_eps: float = 1e-3

    def __post_init__(self) -> None:
        for name in "abcdefg":
            _check("BaseTerrain", name, getattr(self, name))
        _check("BaseTerrain", "length_scale_m", self.length_scale_m, ">0")
        _check("BaseTerrain", "amplitude_m", self.amplitude_m, ">=0")
        _check("BaseTerrain", "smooth_eps", self.smooth_eps, ">0")

    def _inner(self, x: Any, y: Any, op: Any, eps_r: float) -> Any:
        xs, ys = x / self.length_scale_m, y / self.length_scale_m
        r = op.sqrt(xs * xs + ys * ys + eps_r**2)
        return (
            op.sin(ys + self.a)
            + self.b * op.sin(xs)
            + self.c * op.cos(self.d * r)
            + self.e * op.cos(ys)
            + self.f * op.sin(self.g * r)
        )

    def height(self, x: Any, y: Any) -> Any:
        """Smooth z1 [m] (CasADi or NumPy)."""
        op = ops_for(x, y)
        u = self._inner(x, y, op, self.smooth_eps)
        return self.amplitude_m * op.sqrt(u * u + self.smooth_eps**2)

    def height_exact(self, x: Any, y: Any) -> np.ndarray:
        """The seed's z1 with exact |.| and radius [m] (NumPy only)."""
        u = self._inner(np.asarray(x, float), np.asarray(y, float), NUMPY, 0.0)
        return self.amplitude_m * np.abs(u)

    @property
    def bound_m(self) -> float:
        """Upper bound B of the smooth z1 [m]: A sqrt((1 + |b| + |c| + |e| + |f|)^2 + eps^2)."""
        s = 1.0 + abs(self.b) + abs(self.c) + abs(self.e) + abs(self.f)
        return self.amplitude_m * math.sqrt(s * s + self.smooth_eps**2)


@dataclass(frozen=True)
class Terrain:
    """Base surface plus peaks; heights in metres above the datum z = 0.

    Parameters
    ----------
    base : BaseTerrain
    peaks : tuple of Peak
    """

    base: BaseTerrain = field(default_factory=BaseTerrain)
    peaks: tuple[Peak, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "peaks", tuple(self.peaks))

    def height(self, x: Any, y: Any) -> Any:
        """Smooth surface height z1 + z2 [m] at (x, y).

        Parameters
        ----------
        x, y : float, ndarray (any broadcastable shapes) or CasADi SX/MX
            World position [m].

        Returns
        -------
        Same kind as the inputs: ndarray of the broadcast shape, or a CasADi value.
        """
        z = self.base.height(x, y)
        for pk in self.peaks:
            z = z + pk.height(x, y)
        return z

    def height_exact(self, x: Any, y: Any) -> np.ndarray:
        """Surface with the seed's exact |.| in z1 [m] (NumPy only)."""
        z = self.base.height_exact(x, y)
        for pk in self.peaks:
            z = z + pk.height(np.asarray(x, float), np.asarray(y, float))
        return z

    #: how far the exact surface rises above :meth:`height` [m]: the smooth |.| of z1 never
    #: lies below |.| (its radius smoothing moves z1 by under A eps (|cd| + |fg|), below a
    #: millimetre on the seed, which ``solver.constraint_margin_m`` covers)
    above_m = 0.0

    @property
    def below_m(self) -> float:
        """How far the smooth surface can rise above the exact one [m]: A eps (1 + |cd| + |fg|)."""
        b = self.base
        return b.amplitude_m * b.smooth_eps * (1.0 + abs(b.c * b.d) + abs(b.f * b.g))

    def terrain_clearance(self, x: Any, y: Any, z: Any) -> Any:
        """Height above the (smooth) surface, z - height(x, y) [m]; >= 0 means clear."""
        return height_above(self.height, x, y, z)

    def height_grid(
        self, xlim: tuple[float, float], ylim: tuple[float, float], n: int | tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Surface on a regular grid for plots.

        Returns
        -------
        X, Y, Z : ndarray, shape (ny, nx)
            ``numpy.meshgrid`` order (x along columns) [m].
        """
        nx, ny = (n, n) if isinstance(n, int | np.integer) else n
        xs = np.linspace(xlim[0], xlim[1], int(nx))
        ys = np.linspace(ylim[0], ylim[1], int(ny))
        big_x, big_y = np.meshgrid(xs, ys)
        return big_x, big_y, self.height(big_x, big_y)

    def keepouts(
        self, ceiling_m: float, *, n_radial: int = 240, n_angle: int = 180
    ) -> tuple[KeepOut, ...]:
        """Vertical keep-out cylinders for the peaks that can rise above ``ceiling_m``.

        With B the bound of the base surface, a peak can reach the ceiling only if
        h_i > ceiling - B; the set where the peak alone lifts the surface above the ceiling
        lies inside the ellipse ((x-x_i)/sx)^2 + ((y-y_i)/sy)^2 <= ln(h_i / (ceiling - B)),
        enclosed by the circle of radius R_ell = max(sx, sy) sqrt(ln(h_i / (ceiling - B))).
        Neighbouring peaks can add to each other, so the true surface is also sampled on
        a polar grid around each peak (radius up to max(3 R_ell, R_ell + 3 max(sx, sy)));
        every sampled point above the ceiling is attributed to the peak contributing most
        there, and R_i = max(R_ell, farthest attributed point + one radial step).

        Raises
        ------
        ValueError
            If ``ceiling_m <= B`` (the base surface alone may reach the ceiling).
        """
        h_c = float(ceiling_m)
        bound = self.base.bound_m
        if not h_c > bound:
            raise ValueError(
                f"ceiling_m must exceed the base-terrain bound {bound:.6g} m (got {shown(h_c)}); "
                "raise the ceiling or lower terrain.base.amplitude_m"
            )
        out = []
        for i, pk in enumerate(self.peaks):
            r_ell, r_search = self._search_radius(pk, h_c, bound)
            r = np.linspace(0.0, r_search, n_radial)
            th = np.linspace(0.0, 2 * math.pi, n_angle, endpoint=False)
            rr, tt = np.meshgrid(r, th)
            xs = pk.x_m + rr * np.cos(tt)
            ys = pk.y_m + rr * np.sin(tt)
            near = self._peaks_within(pk.x_m, pk.y_m, r_search)
            contrib = np.stack([self.peaks[j].height(xs, ys) for j in near])
            z2 = contrib[0]
            for c in contrib[1:]:  # in the order of height(): the same sums
                z2 = z2 + c
            z_exact = self.base.height_exact(xs, ys) + z2
            z_smooth = self.base.height(xs, ys) + z2
            above = np.maximum(z_exact, z_smooth) >= h_c
            above &= np.asarray(near)[np.argmax(contrib, axis=0)] == i
            r_num = float(rr[above].max()) + r[1] if np.any(above) else 0.0
            radius = float(max(r_ell, r_num))
            if radius > 0.0:
                out.append(KeepOut(pk.x_m, pk.y_m, radius, peak_index=i))
        return tuple(out)

    def rise_disks(self, level_m: float) -> list[tuple[float, float, float, int | None]]:
        """(x, y, radius, peak index) per peak: a disk outside which the peak cannot lift the
        surface to ``level_m`` (radius 0 when it cannot anywhere). With B the base bound and
        f = level - B, the peak reaches f only within max(sx, sy) sqrt(ln(h / f))."""
        floor = level_m - self.base.bound_m
        out: list[tuple[float, float, float, int | None]] = []
        for idx, pk in enumerate(self.peaks):
            r = 0.0
            if pk.height_m > floor > 0:
                r = max(pk.sigma_x_m, pk.sigma_y_m) * math.sqrt(math.log(pk.height_m / floor))
            out.append((pk.x_m, pk.y_m, r, idx))
        return out

    def keepout_search_pairs(self, ceiling_m: float) -> int:
        """How many (peak, neighbour) pairs :meth:`keepouts` evaluates: its cost, in units
        of one peak's 43 200 samples."""
        bound = self.base.bound_m
        if not float(ceiling_m) > bound:
            return 0
        return sum(
            len(self._peaks_within(pk.x_m, pk.y_m, self._search_radius(pk, ceiling_m, bound)[1]))
            for pk in self.peaks
        )

    @staticmethod
    def _search_radius(pk: Peak, h_c: float, bound: float) -> tuple[float, float]:
        """(R_ell, the radius of the sampled disk) of one peak (see :meth:`keepouts`)."""
        s_max = max(pk.sigma_x_m, pk.sigma_y_m)
        r_ell = 0.0
        if pk.height_m > h_c - bound:
            r_ell = s_max * math.sqrt(math.log(pk.height_m / (h_c - bound)))
        return r_ell, max(3 * r_ell, r_ell + 3 * s_max)

    def _peaks_within(self, x: float, y: float, radius: float) -> list[int]:
        """Indices of the peaks whose height can exceed :data:`NEGLIGIBLE_HEIGHT_M` within
        ``radius`` of (x, y) (each peak's own decay bounds it outside that disk)."""
        out = []
        for j, q in enumerate(self.peaks):
            gap = max(0.0, math.hypot(q.x_m - x, q.y_m - y) - radius)
            s = max(q.sigma_x_m, q.sigma_y_m)
            if (gap / s) ** 2 < math.log(q.height_m / NEGLIGIBLE_HEIGHT_M):
                out.append(j)
        return out


#: A peak's contribution below this [m] is left out of the keep-out search: added to
#: heights of metres it changes no sum in double precision
NEGLIGIBLE_HEIGHT_M = 1e-20


def terrain_from_dict(d: Mapping[str, Any]) -> Terrain:
    """Build a :class:`Terrain` from the scenario's ``[terrain]`` table.

    Schema::

        [terrain]
        base = {a = 1, b = 1, c = 1, d = 1, e = 1, f = 1, g = 1,
                length_scale_m = 100, amplitude_m = 0.25}
        [[terrain.peaks]]
        x_m = 250
        y_m = 300
        height_m = 45
        sigma_x_m = 60
        sigma_y_m = 50

    Raises
    ------
    ValueError
        Naming the key, e.g. ``terrain.peaks[2].height_m must be > 0 (got -3)``.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"terrain must be a table (got {type(d).__name__})")
    for key in d:
        if key not in ("base", "peaks"):
            raise ValueError(f"terrain.{key} is not a terrain key; use base or peaks")
    base_d = d.get("base", {})
    base = _build(BaseTerrain, base_d, "terrain.base")
    peaks_d = d.get("peaks", [])
    if isinstance(peaks_d, (str, Mapping)) or not hasattr(peaks_d, "__iter__"):
        raise ValueError("terrain.peaks must be a list of peak tables ([[terrain.peaks]])")
    peaks = tuple(_build(Peak, p, f"terrain.peaks[{i}]") for i, p in enumerate(peaks_d))
    return Terrain(base, peaks)


def _build(cls: type, table: Any, where: str) -> Any:
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table (got {shown(table)})")
    names = [f.name for f in fields(cls)]
    for key in table:
        if key not in names:
            raise ValueError(f"{where}.{key} is not a parameter; use one of: {', '.join(names)}")
    for f in fields(cls):
        required = f.default is MISSING and f.default_factory is MISSING
        if required and f.name not in table:
            raise ValueError(f"{where}.{f.name} is required")
    try:
        return cls(**dict(table))
    except ValueError as exc:
        raise ValueError(str(exc).replace(f"{cls.__name__}.", f"{where}.", 1)) from None


#: A seed-like terrain: five peaks near the track (20, 20) -> (1200, 1200) m. The seed
#: gives no peak data; these are our choice (all above a 10 m ceiling).
SEED_TERRAIN: dict[str, Any] = {
    "base": {"length_scale_m": 100.0, "amplitude_m": 0.25},
    "peaks": [
        {"x_m": 250.0, "y_m": 300.0, "height_m": 45.0, "sigma_x_m": 60.0, "sigma_y_m": 50.0},
        {"x_m": 500.0, "y_m": 470.0, "height_m": 60.0, "sigma_x_m": 70.0, "sigma_y_m": 80.0},
        {"x_m": 720.0, "y_m": 760.0, "height_m": 40.0, "sigma_x_m": 50.0, "sigma_y_m": 60.0},
        {"x_m": 950.0, "y_m": 900.0, "height_m": 55.0, "sigma_x_m": 65.0, "sigma_y_m": 55.0},
        {"x_m": 600.0, "y_m": 900.0, "height_m": 30.0, "sigma_x_m": 50.0, "sigma_y_m": 50.0},
    ],
}
