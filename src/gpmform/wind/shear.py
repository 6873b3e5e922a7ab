"""Wind profiles over height: the power law and the logarithmic law.

Both are written over a height h that is either the world height z (``above =
"datum"``, above z = 0) or the height above the terrain under the vehicle, z - g(x, y)
(``above = "ground"``; g is the ``ground`` callable, the scenario's ``Terrain.height``).
To stay smooth and finite near and below the ground, h (for the log law h - d) is
replaced by a smooth floor

    h_c = h_min + ((h - h_min) + sqrt((h - h_min)^2 + eps^2)) / 2,

which equals h well above ``z_min_m`` (by at most eps^2 / (4 (h - h_min))) and tends to
``z_min_m`` below it.

* :class:`ShearWind`: V(h) = v_ref (h_c / z_ref)^exponent along a fixed direction.
* :class:`LogWind`: V(h) = v_ref ln(zeta_c / z0) / ln((z_ref - d) / z0), zeta = h - d (the
  neutral surface-layer profile with roughness length z0 and displacement height d).
* :class:`PowerProfile`, :class:`LogProfile`: those laws as factors V(h) / V(z_ref) (1 at
  the reference height), and :class:`ProfiledWind`, a component times such a factor (the
  ``[wind] profile`` table scales steady, gust and ramp by it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gpmform._backend import check_real, ops_for, shown

from .base import along, direction_world

__all__ = ["LogProfile", "LogWind", "PowerProfile", "ProfiledWind", "ShearWind", "height_above"]

#: what a profile's height is measured from
ABOVE = ("datum", "ground")
Ground = Callable[[Any, Any], Any]


def height_above(p_world: Any, above: str, ground: Ground | None) -> Any:
    """Height [m] of ``p_world`` above the datum (``"datum"``) or above ``ground(x, y)``
    (``"ground"``; a flat ground at z = 0 when ``ground`` is None)."""
    z = p_world[2]
    if above == "ground" and ground is not None:
        return z - ground(p_world[0], p_world[1])
    return z


def _floor(h: Any, h_min: float, eps: float) -> Any:
    op = ops_for(h)
    dh = h - h_min
    return h_min + 0.5 * (dh + op.sqrt(dh * dh + eps * eps))


def _check_above(where: str, above: Any) -> None:
    if above not in ABOVE:
        raise ValueError(f'{where}.above must be "datum" or "ground" (got {shown(above)})')


@dataclass(frozen=True)
class PowerProfile:
    """Power-law factor f(h) = (h_c / z_ref)^exponent (1 at ``z_ref_m``).

    Parameters
    ----------
    z_ref_m : float
        Reference height [m], > 0.
    exponent : float
        Exponent alpha, >= 0 (1/7 for open terrain).
    z_min_m, smooth_m : float
        Height floor and its smoothing length eps [m], both > 0.
    above : {"datum", "ground"}
        What h is measured from (see the module docstring).
    """

    z_ref_m: float = 10.0
    exponent: float = 1.0 / 7.0
    z_min_m: float = 0.5
    smooth_m: float = 0.1
    above: str = "ground"

    def __post_init__(self) -> None:
        w = "PowerProfile"
        check_real(w, "z_ref_m", self.z_ref_m, ">0")
        check_real(w, "exponent", self.exponent, ">=0")
        check_real(w, "z_min_m", self.z_min_m, ">0")
        check_real(w, "smooth_m", self.smooth_m, ">0")
        _check_above(w, self.above)

    def factor(self, h: Any) -> Any:
        """V(h) / V(z_ref) at height ``h`` [m] (CasADi or NumPy)."""
        return (_floor(h, self.z_min_m, self.smooth_m) / self.z_ref_m) ** self.exponent


@dataclass(frozen=True)
class LogProfile:
    """Logarithmic factor f(h) = ln(zeta_c / z0) / ln((z_ref - d) / z0), zeta = h - d.

    Parameters
    ----------
    z0_m : float
        Roughness length z0 [m], > 0 (0.03 open grass, 0.1 crops, 0.5-1 forest, towns).
    z_ref_m : float
        Reference height [m], z_ref - d > z0 (10 m is the meteorological standard).
    displacement_m : float
        Displacement height d [m], >= 0 (about 2/3 of a canopy's height).
    z_min_m, smooth_m : float
        Floor of zeta = h - d and its smoothing length [m]; ``z_min_m`` > z0.
    above : {"datum", "ground"}
    """

    z0_m: float = 0.03
    z_ref_m: float = 10.0
    displacement_m: float = 0.0
    z_min_m: float = 0.5
    smooth_m: float = 0.1
    above: str = "ground"

    def __post_init__(self) -> None:
        w = "LogProfile"
        check_real(w, "z0_m", self.z0_m, ">0")
        check_real(w, "z_ref_m", self.z_ref_m, ">0")
        check_real(w, "displacement_m", self.displacement_m, ">=0")
        check_real(w, "z_min_m", self.z_min_m, ">0")
        check_real(w, "smooth_m", self.smooth_m, ">0")
        _check_above(w, self.above)
        if not self.z_ref_m - self.displacement_m > self.z0_m:
            raise ValueError(
                f"{w}.z_ref_m must exceed displacement_m + z0_m (got z_ref_m = "
                f"{self.z_ref_m:g}, displacement_m = {self.displacement_m:g}, z0_m = "
                f"{self.z0_m:g}); the reference height lies above the roughness layer"
            )
        if not self.z_min_m > self.z0_m:
            raise ValueError(
                f"{w}.z_min_m must be > z0_m (got {self.z_min_m:g} <= {self.z0_m:g}); the "
                "log law is negative below z0"
            )

    def factor(self, h: Any) -> Any:
        """V(h) / V(z_ref) at height ``h`` [m] (CasADi or NumPy)."""
        op = ops_for(h)
        zeta = _floor(h - self.displacement_m, self.z_min_m, self.smooth_m)
        ref = math.log((self.z_ref_m - self.displacement_m) / self.z0_m)
        return op.log(zeta / self.z0_m) / ref


class _HeightProfile:
    """A horizontal wind v_ref f(h) along ``azimuth_deg`` (the two laws' components)."""

    v_ref_mps: float
    azimuth_deg: float
    above: str
    ground: Ground | None
    profile: Any

    def speed(self, h: Any) -> Any:
        """Profile speed [m/s] at height ``h`` [m] (measured as ``above`` says)."""
        return self.v_ref_mps * self.profile.factor(h)

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes (depends on the height only)."""
        d = direction_world(self.azimuth_deg, 0.0)
        h = height_above(p_world, self.above, self.ground)
        return along(d, self.speed(h), t, p_world)

    def breakpoints(self) -> tuple[float, ...]:
        """Smooth in time: none."""
        return ()


@dataclass(frozen=True)
class ShearWind(_HeightProfile):
    """Power-law profile V(h) = v_ref (h_c / z_ref)^exponent along a fixed direction.

    h is the world height (``above = "datum"``, the default) or the height above the
    terrain under the vehicle (``above = "ground"``).

    Parameters
    ----------
    v_ref_mps : float
        Speed at the reference height [m/s], >= 0.
    z_ref_m : float
        Reference height [m], > 0 (10 m is the meteorological standard).
    exponent : float
        Power-law exponent, >= 0 (1/7 for open terrain).
    azimuth_deg : float
        Direction the air moves toward [deg]; the shear wind is horizontal.
    z_min_m : float
        Height floor [m], > 0.
    smooth_m : float
        Smoothing length eps of the floor [m], > 0.
    above : {"datum", "ground"}
        What h is measured from.
    ground : callable (x, y) -> height [m], optional
        The terrain height (``Terrain.height``) for ``above = "ground"``; None: flat at 0.
    """

    v_ref_mps: float
    z_ref_m: float = 10.0
    exponent: float = 1.0 / 7.0
    azimuth_deg: float = 0.0
    z_min_m: float = 0.5
    smooth_m: float = 0.1
    above: str = "datum"
    ground: Ground | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_real("ShearWind", "v_ref_mps", self.v_ref_mps, ">=0")
        check_real("ShearWind", "azimuth_deg", self.azimuth_deg)
        try:
            self.profile  # noqa: B018 (validates the profile's parameters)
        except ValueError as exc:
            raise ValueError(str(exc).replace("PowerProfile.", "ShearWind.", 1)) from None

    @property
    def profile(self) -> PowerProfile:
        """The power law as a factor (1 at ``z_ref_m``)."""
        return PowerProfile(self.z_ref_m, self.exponent, self.z_min_m, self.smooth_m, self.above)


@dataclass(frozen=True)
class LogWind(_HeightProfile):
    """Logarithmic profile V(h) = v_ref ln((h - d)_c / z0) / ln((z_ref - d) / z0).

    Horizontal, along ``azimuth_deg``; h above the ground by default (see
    :class:`LogProfile` for the parameters).

    Parameters
    ----------
    v_ref_mps : float
        Speed at the reference height [m/s], >= 0.
    z0_m, z_ref_m, displacement_m, z_min_m, smooth_m, above
        As :class:`LogProfile`.
    azimuth_deg : float
        Direction the air moves toward [deg].
    ground : callable (x, y) -> height [m], optional
        The terrain height for ``above = "ground"``; None: flat at 0.
    """

    v_ref_mps: float
    z0_m: float = 0.03
    z_ref_m: float = 10.0
    displacement_m: float = 0.0
    azimuth_deg: float = 0.0
    z_min_m: float = 0.5
    smooth_m: float = 0.1
    above: str = "ground"
    ground: Ground | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_real("LogWind", "v_ref_mps", self.v_ref_mps, ">=0")
        check_real("LogWind", "azimuth_deg", self.azimuth_deg)
        try:
            self.profile  # noqa: B018 (validates the profile's parameters)
        except ValueError as exc:
            raise ValueError(str(exc).replace("LogProfile.", "LogWind.", 1)) from None

    @property
    def profile(self) -> LogProfile:
        """The log law as a factor (1 at ``z_ref_m``)."""
        return LogProfile(
            self.z0_m, self.z_ref_m, self.displacement_m, self.z_min_m, self.smooth_m, self.above
        )


class ProfiledWind:
    """A component scaled by a height profile: V(t, p) = f(h(p)) V_base(t, p).

    Parameters
    ----------
    base : WindField
        The component (its value is the one at the profile's reference height).
    profile : PowerProfile or LogProfile
    ground : callable (x, y) -> height [m], optional
        The terrain height for a profile measured above the ground.
    """

    def __init__(self, base: Any, profile: PowerProfile | LogProfile, ground: Ground | None = None):
        self.base = base
        self.profile = profile
        self.ground = ground

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes."""
        h = height_above(p_world, self.profile.above, self.ground)
        return self.profile.factor(h) * self.base.velocity_world(t, p_world)

    def breakpoints(self) -> tuple[float, ...]:
        """The base component's non-smooth instants [s]."""
        return self.base.breakpoints()

    def __repr__(self) -> str:
        return f"ProfiledWind({self.base!r}, {self.profile!r})"
