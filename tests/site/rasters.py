"""Small rasters of known surfaces for the site tests, written with rasterio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from pyproj import Transformer

#: the test site's origin (WGS 84; metres above mean sea level)
ORIGIN = (40.15, -105.45, 2400.0)
UTM = "EPSG:32613"  # UTM zone 13N, the site's zone


def origin_utm() -> tuple[float, float]:
    """The origin's UTM easting and northing [m]."""
    tf = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    e, n = tf.transform(ORIGIN[1], ORIGIN[0])
    return float(e), float(n)


def write_utm(path: Path, surface, *, cell=10.0, half=(400.0, 300.0), nodata=None, crs=UTM,
              holes=()) -> Path:  # fmt: skip
    """A GeoTIFF in UTM 13N of ``surface(E, N)`` [m AMSL] at the cell centres, covering the
    origin +- ``half`` (metres of easting, northing). ``holes``: (row, col) set to nodata."""
    e0, n0 = origin_utm()
    nx, ny = int(2 * half[0] / cell), int(2 * half[1] / cell)
    west, north = e0 - half[0], n0 + half[1]
    cols, rows = np.meshgrid(np.arange(nx), np.arange(ny))
    e = west + (cols + 0.5) * cell
    n = north - (rows + 0.5) * cell
    z = np.asarray(surface(e, n), dtype="float64")
    for r, c in holes:
        z[r, c] = nodata
    profile = {"driver": "GTiff", "width": nx, "height": ny, "count": 1, "dtype": "float64",
               "crs": crs, "transform": Affine(cell, 0.0, west, 0.0, -cell, north)}  # fmt: skip
    if nodata is not None:
        profile["nodata"] = nodata
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z, 1)
    return path


def write_ascii_geographic(path: Path, surface, *, cell_deg=1.0 / 1200, n=(120, 90)) -> Path:
    """An ESRI ASCII grid in latitude/longitude (no CRS of its own) of ``surface(lon, lat)``
    centred on the origin."""
    nx, ny = n
    lon0 = ORIGIN[1] - nx / 2 * cell_deg
    lat0 = ORIGIN[0] - ny / 2 * cell_deg
    cols, rows = np.meshgrid(np.arange(nx), np.arange(ny))
    lon = lon0 + (cols + 0.5) * cell_deg
    lat = lat0 + (ny - rows - 0.5) * cell_deg
    z = surface(lon, lat)
    head = (f"ncols {nx}\nnrows {ny}\nxllcorner {lon0!r}\nyllcorner {lat0!r}\n"
            f"cellsize {cell_deg!r}\nNODATA_value -9999\n")  # fmt: skip
    body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in z)
    path.write_text(head + body + "\n")
    return path


_A, _F = 6378137.0, 1.0 / 298.257223563  # WGS 84
_E2 = _F * (2.0 - _F)


def _ecef(lat_deg, lon_deg, h):
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return np.stack(((n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - _E2) + h) * np.sin(lat)), axis=-1)  # fmt: skip


def enu_closed_form(lat, lon, h, origin=ORIGIN):
    """Geodetic -> ECEF -> ENU at ``origin``, the closed form: a frame conversion apart from
    pyproj (what gpmform uses), for checks that must not reuse the planner's code."""
    lat0, lon0 = np.radians(origin[0]), np.radians(origin[1])
    d = _ecef(np.asarray(lat), np.asarray(lon), np.asarray(h)) - _ecef(*origin)
    e = np.array([-np.sin(lon0), np.cos(lon0), 0.0])
    n = np.array([-np.sin(lat0) * np.cos(lon0), -np.sin(lat0) * np.sin(lon0), np.cos(lat0)])
    u = np.array([np.cos(lat0) * np.cos(lon0), np.cos(lat0) * np.sin(lon0), np.sin(lat0)])
    return np.stack((d @ e, d @ n, d @ u), axis=-1)
