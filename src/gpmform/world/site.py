"""A real site: the geodetic origin of the plan's local frame, and conversions through it.

The plan's world frame at a site is east-north-up (ENU) at ``origin``: x east, y north,
z up along the ellipsoid normal at the origin, in metres, with the origin at
``(lat_deg, lon_deg, alt_m)``. Every conversion goes through pyproj (geodetic -> Earth-
centred -> topocentric), so no geodesy is written here. Heights keep the datum they are
given in: an elevation model above mean sea level and an origin ``alt_m`` above mean sea
level give local heights above that level; the transform reads them as ellipsoidal, which
across a site of kilometres differs by the geoid's tilt (millimetres to centimetres).
pyproj is imported when a site is first used (``pip install gpmform[site]``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gpmform._backend import check_real, shown

__all__ = ["Site", "geo_point", "require", "site_from_dict"]


def require(module: str, key: str) -> Any:
    """Import an optional site/wind library, or say in one line how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        extra = "wind" if module in ("xarray", "h5netcdf") else "site"
        raise ValueError(
            f"{key} needs the Python package {module.split('.')[0]}; install it with "
            f"`pip install gpmform[{extra}]`"
        ) from None


@dataclass(frozen=True)
class Site:
    """The geodetic origin of the local ENU frame.

    Parameters
    ----------
    lat_deg, lon_deg : float
        WGS 84 latitude in (-90, 90) and longitude in [-180, 180] [deg].
    alt_m : float
        Height of the local z = 0 [m] (above mean sea level, as the elevation data).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    _tf: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_real("site.origin", "lat_deg", self.lat_deg)
        check_real("site.origin", "lon_deg", self.lon_deg)
        check_real("site.origin", "alt_m", self.alt_m)
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(
                f"site.origin.lat_deg must be in (-90, 90) (got {shown(self.lat_deg)})"
            )
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(
                f"site.origin.lon_deg must be in [-180, 180] (got {shown(self.lon_deg)}); "
                "latitude first, then longitude"
            )

    @property
    def origin(self) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt [m])."""
        return (float(self.lat_deg), float(self.lon_deg), float(self.alt_m))

    def _transformer(self) -> Any:
        if self._tf is None:
            pyproj = require("pyproj", "site")
            pipe = (
                "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
                "+step +proj=cart +ellps=WGS84 "
                f"+step +proj=topocentric +ellps=WGS84 +lon_0={self.lon_deg!r} "
                f"+lat_0={self.lat_deg!r} +h_0={self.alt_m!r}"
            )
            object.__setattr__(self, "_tf", pyproj.Transformer.from_pipeline(pipe))
        return self._tf

    def to_local(self, lat_deg: Any, lon_deg: Any, alt_m: Any) -> np.ndarray:
        """Geodetic (any broadcastable shapes) to local ENU [m], shape (..., 3)."""
        lat, lon, alt = np.broadcast_arrays(
            *(np.asarray(v, dtype=float) for v in (lat_deg, lon_deg, alt_m))
        )
        x, y, z = self._transformer().transform(lon, lat, alt)
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1).reshape(*lat.shape, 3)

    def to_geodetic(self, enu: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local ENU (..., 3) [m] to latitude, longitude [deg] and altitude [m]."""
        p = np.asarray(enu, dtype=float)
        lon, lat, alt = self._transformer().transform(
            p[..., 0], p[..., 1], p[..., 2], direction="INVERSE"
        )
        return np.asarray(lat), np.asarray(lon), np.asarray(alt)


def site_from_dict(d: Mapping[str, Any]) -> Site:
    """The ``[site]`` table: ``origin = {lat_deg = .., lon_deg = .., alt_m = ..}``.

    Raises
    ------
    ValueError
        Naming the key, e.g. ``site.origin.lat_deg must be in (-90, 90) (got 105.3)``.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"site must be a table (got {shown(d)})")
    for key in d:
        if key != "origin":
            raise ValueError(f"site.{key} is not a site key; use origin")
    o = d.get("origin")
    if not isinstance(o, Mapping):
        raise ValueError(
            "site.origin is required: a table {lat_deg = .., lon_deg = .., alt_m = ..} "
            "(WGS 84 degrees, metres above mean sea level)"
        )
    for key in o:
        if key not in ("lat_deg", "lon_deg", "alt_m"):
            raise ValueError(f"site.origin.{key} is not a key; use lat_deg, lon_deg, alt_m")
    for key in ("lat_deg", "lon_deg"):
        if key not in o:
            raise ValueError(f"site.origin.{key} is required")
    return Site(o["lat_deg"], o["lon_deg"], o.get("alt_m", 0.0))


def geo_point(value: Any, key: str) -> tuple[float, float, float]:
    """``[lat_deg, lon_deg, height_above_ground_m]`` checked, naming ``key``."""
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        )
    ):
        raise ValueError(
            f"{key} must be [lat_deg, lon_deg, height_above_ground_m] (got {shown(value)})"
        )
    lat, lon, h = (float(v) for v in value)
    if not -90.0 < lat < 90.0 or not -180.0 <= lon <= 180.0:
        raise ValueError(
            f"{key} = {shown(value)}: latitude must be in (-90, 90), longitude in "
            "[-180, 180]; give [lat_deg, lon_deg, height_above_ground_m], latitude first"
        )
    return lat, lon, h
