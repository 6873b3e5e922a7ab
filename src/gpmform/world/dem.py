"""Terrain from a digital elevation model: a raster read with rasterio, in a site's frame.

The raster (any format and CRS rasterio and pyproj know) is cropped to the mission's box
plus a margin and carried into the site's local ENU frame (:mod:`gpmform.world.site`):

- the *raster surface* ``height_exact(x, y)`` is the raster itself, bilinear between cell
  centres in the raster's own coordinates: the local point (x, y, z) whose geodetic height
  equals the raster's height there, found by a fixed-point iteration in z (the frame's
  vertical differs from the local vertical by distance / Earth radius, so it converges in
  a few steps). The verification checks clearance against this surface;
- the *smooth surface* ``height(x, y)`` is a bicubic B-spline (C², CasADi's ``interpolant``,
  valid on CasADi symbols and NumPy arrays) through the raster surface sampled on a
  regular local grid of ``cell_m`` (default a third of a raster cell, at most
  :data:`MAX_SPLINE_NODES` a side). Its deviation from the raster surface is measured on a
  grid twice as fine (cell midpoints): ``above_m`` (how far the
  raster rises above the spline) and ``below_m`` (how far it falls below), so the NLP's
  rows hold the clearance against the raster, not only against the spline.

Nodata cells (the file's nodata value, or NaN) within ``route_width_m`` of the straight route
are refused; elsewhere they are filled with the area's highest elevation (unknown ground
is treated as high ground) and the terrain's ``note`` says how many.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from gpmform._backend import is_casadi, shown

from .clearance import height_above
from .obstacles import KeepOut
from .site import Site, require

__all__ = ["DemTerrain", "read_dem"]

#: pixels of raster read beyond the mission's box on each side (bilinear needs one)
_PAD_CELLS = 2
#: sub-steps per local cell of the grid the spline's deviation is measured on
_REFINE = 2
#: fixed-point steps of the local height under (x, y); each shrinks the error by ~d / R
#: times the slope (< 1e-3 within 5 km): three take 1000 m of first guess below 1e-6 m
_Z_STEPS = 3
#: nodes per axis of the spline's grid at most: CasADi's fit grows fast with them (1.2 s
#: at 300 x 300, 14 s at 600 x 600); a coarser grid is measured like any other
MAX_SPLINE_NODES = 250
#: default spline cells per raster cell: a cubic through the bilinear raster overshoots at
#: its creases; three per cell cut the deviation 3-4x on SRTM at 90 m (4.8 -> 1.3 m above)
NATIVE_SPLIT = 3


@dataclass(frozen=True, eq=False)
class DemTerrain:
    """A raster elevation model in a site's local frame (build with :func:`read_dem`).

    Attributes
    ----------
    path : str
        The raster file.
    site : Site
    xs, ys : ndarray
        The local grid of the smooth surface [m].
    grid : ndarray, shape (len(xs), len(ys))
        The raster surface's local height at the grid nodes [m].
    above_m, below_m : float
        Measured max(raster - spline) and max(spline - raster) over the grid [m], >= 0.
    note : str
        What was done to the data (filled nodata), or "".
    """

    path: str
    site: Site
    xs: np.ndarray
    ys: np.ndarray
    grid: np.ndarray
    above_m: float
    below_m: float
    note: str
    _raster: Any = field(repr=False)
    _spline: Any = field(repr=False)
    _args: dict[str, Any] = field(repr=False, default_factory=dict)
    _cache: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the local grid [m]: the plan must stay inside."""
        return (float(self.xs[0]), float(self.xs[-1]), float(self.ys[0]), float(self.ys[-1]))

    def height(self, x: Any, y: Any) -> Any:
        """Smooth (bicubic B-spline) local height [m] at (x, y), CasADi or NumPy."""
        if is_casadi(x, y):
            return self._spline(ca.vertcat(x, y))
        xb, yb = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        flat = np.vstack([xb.ravel(), yb.ravel()])
        return np.asarray(self._spline(flat), dtype=float).reshape(xb.shape)

    def height_exact(self, x: Any, y: Any) -> np.ndarray:
        """The raster's own surface (bilinear in raster coordinates) [m]; NaN outside it."""
        return self._raster.local_height(np.asarray(x, float), np.asarray(y, float))

    def ground_at_geodetic(self, lat_deg: Any, lon_deg: Any) -> np.ndarray:
        """The raster's own height at (lat, lon) [m, the raster's datum]; NaN outside."""
        return self._raster.at_geodetic(np.asarray(lat_deg, float), np.asarray(lon_deg, float))

    def terrain_clearance(self, x: Any, y: Any, z: Any) -> Any:
        """Height above the smooth surface, z - height(x, y) [m]."""
        return height_above(self.height, x, y, z)

    def height_grid(
        self, xlim: tuple[float, float], ylim: tuple[float, float], n: int | tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The raster surface on a regular grid for plots, clipped to the extent
        (``numpy.meshgrid`` order) [m]."""
        nx, ny = (n, n) if isinstance(n, (int, np.integer)) else n
        x0, x1, y0, y1 = self.extent_m
        xs = np.linspace(max(xlim[0], x0), min(xlim[1], x1), int(nx))
        ys = np.linspace(max(ylim[0], y0), min(ylim[1], y1), int(ny))
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy, self.height_exact(gx, gy)

    def keepouts(self, ceiling_m: float) -> tuple[KeepOut, ...]:
        """A vertical cylinder around each connected area where the raster surface (or the
        spline the NLP flies over) reaches ``ceiling_m``."""
        return tuple(
            KeepOut(x, y, r, label=f"terrain.dem: ground above limits.ceiling_m near {where}")
            for x, y, r, where in self._areas_above(float(ceiling_m))
        )

    def rise_disks(self, level_m: float) -> list[tuple[float, float, float, int | None]]:
        """(x, y, radius, None) enclosing each area where the surface reaches ``level_m``
        (the guess routes around them)."""
        return [(x, y, r, None) for x, y, r, _ in self._areas_above(float(level_m))]

    def keepout_search_pairs(self, ceiling_m: float) -> int:
        """The peak search's cost measure: none for a raster."""
        return 0

    def _areas_above(self, level: float) -> list[tuple[float, float, float, str]]:
        from scipy import ndimage

        fx, fy, fz = self._fine()
        high = np.maximum(fz, self.height(fx, fy) + self.above_m) >= level
        labels, n = ndimage.label(high)
        step = math.hypot(fx[0, 1] - fx[0, 0], fy[1, 0] - fy[0, 0])
        out = []
        for k in range(1, n + 1):
            px, py = fx[labels == k], fy[labels == k]
            cx, cy = 0.5 * (px.min() + px.max()), 0.5 * (py.min() + py.max())
            r = float(np.max(np.hypot(px - cx, py - cy))) + step
            lat, lon, _ = self.site.to_geodetic(np.array([cx, cy, 0.0]))
            out.append((float(cx), float(cy), r, f"{float(lat):.5f}, {float(lon):.5f}"))
        return out

    def _fine(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The raster surface at the spline cells' corners and midpoints (computed once:
        the deviation, every keep-out and every guess disk read it)."""
        if "fine" not in self._cache:
            fx = np.linspace(self.xs[0], self.xs[-1], _REFINE * (self.xs.size - 1) + 1)
            fy = np.linspace(self.ys[0], self.ys[-1], _REFINE * (self.ys.size - 1) + 1)
            gx, gy = np.meshgrid(fx, fy)
            self._cache["fine"] = (gx, gy, self.height_exact(gx, gy))
        return self._cache["fine"]

    def write_raster(self, path: str | Path) -> None:
        """Write the cropped raster as read (nodata as NaN) to a GeoTIFF with its CRS: a
        plan folder's copy, read back as the same surfaces."""
        rasterio = require("rasterio", "terrain.dem")
        r = self._raster
        ny, nx = r.raw.shape
        profile = {"driver": "GTiff", "width": nx, "height": ny, "count": 1,
                   "dtype": "float64", "crs": r.crs_text, "transform": r.transform,
                   "nodata": float("nan")}  # fmt: skip
        with rasterio.open(str(path), "w", **profile) as dst:
            dst.write(r.raw, 1)

    def __reduce__(self) -> Any:  # rebuilt from the file (CasADi and pyproj objects inside)
        return (_rebuild, (self.path, self._args))


def _rebuild(path: str, args: dict[str, Any]) -> DemTerrain:
    return read_dem(path, **args)


class _Raster:
    """The cropped raster, its CRS transforms and its bilinear surface in local axes."""

    def __init__(self, values, transform, crs_text, site, route):
        from scipy.interpolate import RegularGridInterpolator

        pyproj = require("pyproj", "terrain.dem")
        self.crs_text, self.site, self.route = crs_text, site, route
        self.values = values
        ny, nx = values.shape
        # cell centres in pixel coordinates (col + 0.5, row + 0.5), bilinear between them
        self._interp = RegularGridInterpolator(
            (np.arange(ny) + 0.5, np.arange(nx) + 0.5),
            values,
            method="linear",
            bounds_error=False,
            fill_value=np.nan,
        )
        self._inv = ~transform
        self.transform = transform
        self.raw = values
        self._to_crs = pyproj.Transformer.from_crs("EPSG:4326", crs_text, always_xy=True)

    def at_geodetic(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """The raster's height at (lat, lon) [m]; NaN outside it."""
        ex, ny_ = self._to_crs.transform(lon, lat)
        col, row = self._inv @ (np.asarray(ex), np.asarray(ny_))
        pts = np.stack([np.ravel(row), np.ravel(col)], axis=-1)
        return self._interp(pts).reshape(np.shape(lat))

    def local_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Local z of the raster surface under (x, y) [m] (fixed point in z)."""
        x, y = np.broadcast_arrays(x, y)
        z = np.full(x.shape, float(np.nanmedian(self.values)) - self.site.alt_m)
        for _ in range(_Z_STEPS):
            lat, lon, h = self.site.to_geodetic(np.stack([x, y, z], axis=-1))
            z = z + (self.at_geodetic(lat, lon) - h)
        return z


def read_dem(
    path: str | Path,
    *,
    site: Site,
    box: tuple[float, float, float, float],
    cell_m: float | None = None,
    crs: str | None = None,
    route: tuple[tuple[float, float], tuple[float, float], float] | None = None,
) -> DemTerrain:
    """Read ``path`` and build the site's terrain over the local ``box``.

    Parameters
    ----------
    path : str or Path
        Any raster rasterio reads (GeoTIFF, ESRI ASCII grid, ...).
    site : Site
        The local frame.
    box : (x_min, x_max, y_min, y_max)
        Local area to cover [m].
    cell_m : float, optional
        Spacing of the smooth surface's grid [m]; default: a third of the raster's cell
        size there (:data:`NATIVE_SPLIT`).
    crs : str, optional
        The raster's CRS when the file has none (or to override it), e.g. ``"EPSG:4326"``.
    route : ((x0, y0), (x1, y1), width_m), optional
        Nodata within ``width_m`` of this segment is refused.

    Raises
    ------
    ValueError
        One line naming the key (``terrain.dem``, ``terrain.dem_crs``, ...).
    """
    rasterio = require("rasterio", "terrain.dem")
    from rasterio.windows import Window

    path = str(path)
    try:
        src = rasterio.open(path)
    except (rasterio.errors.RasterioIOError, OSError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"terrain.dem: cannot read {path!r} as a raster ({first})") from None
    with src:
        crs_text = _crs_text(src, crs, path)
        x0, x1, y0, y1 = (float(v) for v in box)
        # the box's outline (dense: a projected box is curved in raster coordinates)
        s = np.linspace(0.0, 1.0, 33)
        bx = np.concatenate(
            [x0 + (x1 - x0) * s, np.full(33, x1), x1 - (x1 - x0) * s, np.full(33, x0)]
        )
        by = np.concatenate(
            [np.full(33, y0), y0 + (y1 - y0) * s, np.full(33, y1), y1 - (y1 - y0) * s]
        )
        lat, lon, _ = site.to_geodetic(np.stack([bx, by, np.zeros_like(bx)], axis=-1))
        pyproj = require("pyproj", "terrain.dem")
        ex, ey = pyproj.Transformer.from_crs("EPSG:4326", crs_text, always_xy=True).transform(
            lon, lat
        )
        col, row = ~src.transform @ (np.asarray(ex), np.asarray(ey))
        c0, c1 = math.floor(np.min(col)), math.ceil(np.max(col))
        r0, r1 = math.floor(np.min(row)), math.ceil(np.max(row))
        if c0 < 1 or r0 < 1 or c1 > src.width - 1 or r1 > src.height - 1:  # bilinear: 1 cell
            raise ValueError(
                f"terrain.dem: the mission's area (start and goal plus terrain.margin_m) "
                f"reaches beyond {Path(path).name}'s extent (needs columns {c0}..{c1} and rows "
                f"{r0}..{r1} of {src.width} x {src.height}); move the mission inside the "
                "elevation model, lower terrain.margin_m, or give a larger file"
            )
        # a pad beyond the box, clipped at the file's edge (a plan folder's copy of this
        # window is read back as the same cells)
        c0, r0 = max(0, c0 - _PAD_CELLS), max(0, r0 - _PAD_CELLS)
        c1, r1 = min(src.width, c1 + _PAD_CELLS), min(src.height, r1 + _PAD_CELLS)
        window = Window(c0, r0, c1 - c0, r1 - r0)
        data = src.read(1, window=window, masked=True).astype(float)
        # the window's transform (rasterio's window_transform warns under affine 3)
        transform = src.transform @ type(src.transform).translation(c0, r0)
        native = _native_cell_m(src, crs_text, site, 0.5 * (x0 + x1), 0.5 * (y0 + y1))
    raw = np.ma.filled(data, np.nan)
    values, note = _fill_nodata(raw, transform, crs_text, site, route, path)
    raster = _Raster(values, transform, crs_text, site, route)
    raster.raw = raw
    cell = float(cell_m) if cell_m else native / NATIVE_SPLIT
    cell = max(cell, max(x1 - x0, y1 - y0) / (MAX_SPLINE_NODES - 1))
    xs = _axis(x0, x1, cell)
    ys = _axis(y0, y1, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    grid = raster.local_height(gx, gy)
    if not np.all(np.isfinite(grid)):
        raise ValueError(f"terrain.dem: {Path(path).name} has no value under part of the area")
    spline = ca.interpolant("dem", "bspline", [xs, ys], grid.ravel(order="F"))
    args = {"site": site, "box": box, "cell_m": cell_m, "crs": crs, "route": route}
    terrain = DemTerrain(path, site, xs, ys, grid, 0.0, 0.0, note, raster, spline, args)
    fx, fy, fz = terrain._fine()
    diff = fz - terrain.height(fx, fy)
    object.__setattr__(terrain, "above_m", float(max(0.0, np.max(diff))))
    object.__setattr__(terrain, "below_m", float(max(0.0, -np.min(diff))))
    return terrain


def _crs_text(src: Any, given: str | None, path: str) -> str:
    pyproj = require("pyproj", "terrain.dem_crs")
    if given is not None:
        try:
            return pyproj.CRS.from_user_input(given).to_wkt()
        except pyproj.exceptions.CRSError:
            raise ValueError(
                f"terrain.dem_crs = {shown(given)} is not a CRS pyproj knows; give e.g. "
                '"EPSG:4326" (latitude/longitude) or "EPSG:32613" (UTM 13N)'
            ) from None
    if src.crs is None:
        raise ValueError(
            f"terrain.dem_crs: {Path(path).name} carries no coordinate reference system; "
            'give it, e.g. terrain.dem_crs = "EPSG:4326" for a latitude/longitude grid'
        )
    return src.crs.to_wkt()


def _native_cell_m(src: Any, crs_text: str, site: Site, x: float, y: float) -> float:
    """The raster's cell size in local metres near (x, y): the larger of its two sides."""
    pyproj = require("pyproj", "terrain.dem")
    lat, lon, _ = site.to_geodetic(np.array([x, y, 0.0]))
    ex, ey = pyproj.Transformer.from_crs("EPSG:4326", crs_text, always_xy=True).transform(lon, lat)
    back = pyproj.Transformer.from_crs(crs_text, "EPSG:4326", always_xy=True)
    a, b = src.transform.a, src.transform.e
    lo, la = back.transform([ex, ex + a, ex], [ey, ey, ey + b])
    p = site.to_local(np.asarray(la), np.asarray(lo), np.zeros(3))
    return float(max(np.hypot(*(p[1] - p[0])[:2]), np.hypot(*(p[2] - p[0])[:2])))


def _axis(lo: float, hi: float, cell: float) -> np.ndarray:
    n = max(4, math.ceil((hi - lo) / cell) + 1)  # a bicubic spline needs 4 nodes a side
    return np.linspace(lo, hi, n)


def _fill_nodata(values, transform, crs_text, site, route, path) -> tuple[np.ndarray, str]:
    """Refuse nodata near the route; fill the rest with the area's highest elevation."""
    holes = ~np.isfinite(values)
    if not holes.any():
        return values, ""
    name = Path(path).name
    if holes.all():
        raise ValueError(f"terrain.dem: {name} has only nodata over the mission's area")
    if route is not None:
        (ax, ay), (bx, by), width = route
        rows, cols = np.nonzero(holes)
        ex, ey = transform @ (cols + 0.5, rows + 0.5)  # the hole cells' centres
        pyproj = require("pyproj", "terrain.dem")
        lon, lat = pyproj.Transformer.from_crs(crs_text, "EPSG:4326", always_xy=True).transform(
            np.asarray(ex, float), np.asarray(ey, float)
        )
        p = site.to_local(lat, lon, np.full(np.shape(lat), float(np.nanmedian(values))))
        d = _segment_distance(p[..., 0], p[..., 1], ax, ay, bx, by)
        if np.any(d <= width):
            i = int(np.argmin(d))
            raise ValueError(
                f"terrain.dem: {name} has {int(np.sum(d <= width))} nodata cells within "
                f"{width:.0f} m of the route from start to goal (the nearest at "
                f"{float(lat[i]):.5f}, {float(lon[i]):.5f}); fill them in the file or move "
                "the mission"
            )
    top = float(np.nanmax(values))
    values = np.where(holes, top, values)
    return values, (
        f"terrain.dem: {int(holes.sum())} nodata cells away from the route filled with the "
        f"area's highest elevation ({top:.0f} m), so the plan treats them as high ground"
    )


def _segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))
