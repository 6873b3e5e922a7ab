"""Gridded wind: u, v (and w) on an x/y/height(/time) grid, read from NetCDF, splined.

The grid values are interpolated by a tensor-product B-spline of degree 3 (degree n - 1
on an axis of n < 4 points; an axis of one point is dropped, the field is constant along
it) with not-a-knot ends: C^2 inside the grid, exact for polynomials of degree <= 3 per
axis. The spline's coefficients are fitted axis by axis with SciPy
(``scipy.interpolate.make_interp_spline``) and evaluated by one CasADi B-spline function
(``casadi.bspline``, never inlined): on SX symbols for the optimiser (with exact
derivatives) and, mapped over the points, on NumPy arrays, so the verification and the
simulation see the same values as the NLP. Outside the grid each coordinate is clamped to
the grid's range (the field holds its edge values); the planner checks beforehand that
every vehicle's start and goal lie inside (``gpmform.formation.feasibility``).

The height is above the ground under the vehicle (``vertical = "ground"``, the CF
standard name ``height``) or the world height (``"datum"``, CF ``altitude``). Time is in
seconds from the mission's start.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from gpmform._backend import is_casadi, shown
from gpmform._limits import MAX_FIELD_BYTES, MAX_FIELD_POINTS

from .shear import ABOVE, height_above

__all__ = [
    "FIELD_KEYS",
    "GriddedWind",
    "absolute_field",
    "field_file",
    "read_wind_field",
    "resolve_field_path",
]

#: the keys of ``wind.field`` given as a table
FIELD_KEYS = ("file", "u", "v", "w", "vertical", "time_origin")
_AXES = ("x", "y", "z", "t")
_WHERE = "wind.field"


class GriddedWind:
    """A wind field on a rectilinear grid, splined (see the module docstring).

    Parameters
    ----------
    x_m, y_m : array_like, shape (nx,), (ny,)
        Grid coordinates [m], world axes, strictly increasing.
    u_mps, v_mps : array_like, shape (nx, ny[, nz][, nt])
        Wind toward +x and +y [m/s] (the axes present, in the order x, y, z, t).
    w_mps : array_like, optional
        Upward wind [m/s], same shape; None: 0.
    z_m : array_like, shape (nz,), optional
        Heights [m] (as ``vertical`` says); None: the field does not vary with height.
    t_s : array_like, shape (nt,), optional
        Times [s] from the mission's start; None: a steady field.
    vertical : {"ground", "datum"}
        Heights above the terrain under the vehicle, or world heights.
    ground : callable (x, y) -> height [m], optional
        The terrain height (``Terrain.height``) for ``vertical = "ground"``; None: 0.
    source : str
        Where the values came from (a file name), for messages.
    where : str
        The scenario key named in error messages.
    """

    def __init__(
        self,
        x_m: Any,
        y_m: Any,
        u_mps: Any,
        v_mps: Any,
        w_mps: Any = None,
        *,
        z_m: Any = None,
        t_s: Any = None,
        vertical: str = "ground",
        ground: Callable[[Any, Any], Any] | None = None,
        source: str = "",
        where: str = _WHERE,
    ) -> None:
        if vertical not in ABOVE:
            raise ValueError(
                f'{where}.vertical must be "ground" or "datum" (got {shown(vertical)})'
            )
        self.vertical = vertical
        self.ground = ground
        self.source = source
        of = f" of {source}" if source else ""
        coords = {"x": x_m, "y": y_m, "z": z_m, "t": t_s}
        grids: dict[str, np.ndarray] = {}
        for name in _AXES:
            if coords[name] is None:
                continue
            g = np.asarray(coords[name], dtype=float).ravel()
            if g.size == 0:
                raise ValueError(f"{where}: the {name} coordinate{of} is empty")
            if not np.all(np.isfinite(g)):
                raise ValueError(f"{where}: the {name} coordinate{of} has NaN or infinite values")
            if g.size > 1 and not np.all(np.diff(g) > 0):
                raise ValueError(
                    f"{where}: the {name} coordinate{of} is not strictly increasing; give a "
                    "monotonic grid without repeated values"
                )
            grids[name] = g
        shape = tuple(grids[n].size for n in grids)
        comps = []
        for label, arr in (("u", u_mps), ("v", v_mps), ("w", w_mps)):
            if arr is None:
                comps.append(np.zeros(shape))
                continue
            a = np.asarray(arr, dtype=float)
            if a.shape != shape:
                raise ValueError(
                    f"{where}: {label}{of} has shape {a.shape}, not {shape} (the axes "
                    f"{', '.join(grids)})"
                )
            bad = int(np.count_nonzero(~np.isfinite(a)))
            if bad:
                raise ValueError(
                    f"{where}: {label}{of} has {bad} NaN or infinite values; fill the gaps "
                    "(or cut the grid to where the field is defined)"
                )
            comps.append(a)
        points = int(np.prod(shape))
        if points > MAX_FIELD_POINTS:
            raise ValueError(
                f"{where}: {points} grid points{of}, above the limit of {MAX_FIELD_POINTS} "
                "(docs/scenario.md, Limits); cut the grid to the mission's area"
            )
        #: the grid axes, in the order x, y, z, t of those given
        self.grids = grids
        self.values = np.stack(comps)  # (3, *shape)
        self._active = [n for n, g in grids.items() if g.size > 1]
        self._lo = [float(grids[n][0]) for n in self._active]
        self._hi = [float(grids[n][-1]) for n in self._active]
        self._f = _spline_function(
            [grids[n] for n in grids], self.values, [n for n in grids], name="wind_field"
        )
        self._fixed = {n: float(grids[n][0]) for n in grids if grids[n].size == 1}

    # ------------------------------------------------------------------ evaluation
    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        """(lowest, highest) grid coordinate of each axis given (x, y [m], z [m], t [s])."""
        return {n: (float(g[0]), float(g[-1])) for n, g in self.grids.items()}

    def _args(self, t: Any, p_world: Any) -> list[Any]:
        vals = {"x": p_world[0], "y": p_world[1], "t": t}
        if "z" in self._active:
            vals["z"] = height_above(p_world, self.vertical, self.ground)
        return [vals[n] for n in self._active]

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes (shapes as :class:`~gpmform.wind.WindField`)."""
        if not self._active:  # a single grid point: constant
            return _constant(self.values.reshape(3), t, p_world)
        if is_casadi(t, p_world):
            args = [
                ca.fmin(ca.fmax(a, lo), hi)
                for a, lo, hi in zip(self._args(t, p_world), self._lo, self._hi, strict=True)
            ]
            return self._f(ca.vertcat(*args))
        p = np.asarray(p_world, dtype=float)
        shape = np.broadcast_shapes(np.shape(t), p.shape[1:])
        args = [
            np.clip(np.broadcast_to(np.asarray(a, dtype=float), shape).ravel(), lo, hi)
            for a, lo, hi in zip(self._args(t, p), self._lo, self._hi, strict=True)
        ]
        n = int(np.prod(shape))
        if n == 0:
            return np.zeros((3, *shape))
        out = np.asarray(self._f(np.stack(args)), dtype=float).reshape(3, n)
        return out.reshape((3, *shape))

    def breakpoints(self) -> tuple[float, ...]:
        """C^2 in time: none."""
        return ()

    def mean_mps(self) -> np.ndarray:
        """The mean of the grid values (u, v, w) [m/s]."""
        return self.values.reshape(3, -1).mean(axis=1)

    def __repr__(self) -> str:
        dims = " x ".join(f"{n}{g.size}" for n, g in self.grids.items())
        return f"GriddedWind({self.source or 'arrays'}, {dims}, vertical={self.vertical!r})"


def _constant(v: np.ndarray, t: Any, p_world: Any) -> Any:
    from .base import along

    speed = float(np.linalg.norm(v))
    d = tuple(v / speed) if speed > 0 else (0.0, 0.0, 0.0)
    return along(d, speed, t, p_world)


def _spline_function(
    grids: list[np.ndarray], values: np.ndarray, names: list[str], name: str
) -> ca.Function:
    """``casadi.Function`` (active coordinates) -> 3 values of the not-a-knot spline."""
    from scipy.interpolate import make_interp_spline

    coef = values
    knots, degrees = [], []
    axis = 1
    for g in grids:
        if g.size == 1:  # constant along this axis
            coef = np.take(coef, 0, axis=axis)
            continue
        k = min(3, g.size - 1)
        spl = make_interp_spline(g, coef, k=k, axis=axis)
        coef = np.moveaxis(spl.c, 0, axis)
        knots.append([float(v) for v in spl.t])
        degrees.append(k)
        axis += 1
    if not knots:
        return ca.Function(name, [ca.MX.sym("p", 0)], [ca.MX(coef.reshape(3))])
    p = ca.MX.sym("p", len(knots))
    v = ca.bspline(p, ca.DM(coef.ravel(order="F")), knots, degrees, 3, {})
    # never inlined: an SX expression calls it (its derivatives are B-splines too)
    return ca.Function(name, [p], [v], ["p"], ["v_world"], {"never_inline": True})


# ---------------------------------------------------------------------- reading NetCDF
_SPEED_UNITS = {
    "m/s": 1.0, "m s-1": 1.0, "m s**-1": 1.0, "m.s-1": 1.0, "m s^-1": 1.0, "ms-1": 1.0,
    "meter/second": 1.0, "meters/second": 1.0, "metre/second": 1.0, "metres/second": 1.0,
    "meter second-1": 1.0, "m sec-1": 1.0, "m/sec": 1.0, "mps": 1.0,
    "kt": 0.514444, "kts": 0.514444, "knot": 0.514444, "knots": 0.514444,
    "km/h": 1.0 / 3.6, "km h-1": 1.0 / 3.6, "kph": 1.0 / 3.6,
}  # fmt: skip
_LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0, "km": 1000.0,
    "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0, "kilometres": 1000.0,
}  # fmt: skip
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0,
               "minute": 60.0, "minutes": 60.0, "h": 3600.0, "hour": 3600.0,
               "hours": 3600.0}  # fmt: skip

#: how each wind variable is recognised: CF standard names, then common variable names
_VARIABLES = {
    "u": (("eastward_wind", "x_wind"),
          ("u", "U", "ua", "uas", "u10", "U10", "uwnd", "UGRD", "eastward_wind", "x_wind")),
    "v": (("northward_wind", "y_wind"),
          ("v", "V", "va", "vas", "v10", "V10", "vwnd", "VGRD", "northward_wind", "y_wind")),
    "w": (("upward_air_velocity",), ("w", "W", "wa", "upward_air_velocity")),
}  # fmt: skip
#: how each coordinate is recognised: CF standard names, the CF axis, common names
_COORDS = {
    "x": (("projection_x_coordinate",), "X", ("x", "X", "x_m", "easting", "east")),
    "y": (("projection_y_coordinate",), "Y", ("y", "Y", "y_m", "northing", "north")),
    "z": (("height", "altitude", "height_above_ground"), "Z",
          ("z", "Z", "height", "altitude", "alt", "z_m", "height_m", "level", "lev")),
    "t": (("time",), "T", ("time", "t", "Time", "times")),
    "lon": (("longitude", "grid_longitude"), "", ("lon", "longitude", "long", "nav_lon")),
    "lat": (("latitude", "grid_latitude"), "", ("lat", "latitude", "nav_lat")),
}  # fmt: skip


def read_wind_field(
    spec: Any,
    *,
    base_dir: str | Path | None = None,
    ground: Callable[[Any, Any], Any] | None = None,
    where: str = _WHERE,
    site: Any = None,
) -> GriddedWind:
    """Read ``[wind] field`` (a file name, or a table with ``file`` and the keys of
    :data:`FIELD_KEYS`) into a :class:`GriddedWind`.

    The file is opened with xarray (any installed NetCDF engine: h5netcdf, netCDF4 or
    SciPy's NetCDF 3 reader). Recognised: the wind by CF standard name (``eastward_wind``,
    ``northward_wind``, ``upward_air_velocity``, ``x_wind``, ``y_wind``) or a common name
    (``u``, ``U``, ``u10``, ``ua``, ``uwnd``, ``UGRD``, ...; the table's ``u``, ``v``, ``w``
    name them explicitly); the coordinates by standard name, ``axis`` attribute or name.
    Units are checked: speeds in m/s (``m s-1`` and the like), knots or km/h, converted;
    lengths in m or km (no units attribute: metres); times in seconds, minutes, hours or
    as dates (then from ``time_origin``, default the first time).

    Parameters
    ----------
    spec : str or mapping
        The ``wind.field`` value.
    base_dir : str or Path, optional
        Where a relative file name is taken from (the scenario file's folder).
    ground : callable, optional
        The terrain height for a field over height above the ground.
    site : gpmform.world.site.Site, optional
        The local frame's origin: a field on longitude/latitude is regridded through it.
    where : str
        The scenario key named in error messages.

    Raises
    ------
    ValueError
        One line naming ``wind.field`` and the fix.
    """
    table = _spec_table(spec, where)
    path = resolve_field_path(table["file"], base_dir)
    name = table["file"]
    if not path.is_file():
        raise ValueError(
            f"{where}: file {str(name)!r} not found (looked in {str(path.parent)!r}); give a "
            "NetCDF file path relative to the scenario file"
        )
    size = path.stat().st_size
    if size > MAX_FIELD_BYTES:
        raise ValueError(
            f"{where}: {name!r} is {size} bytes, above the limit of {MAX_FIELD_BYTES} "
            "(docs/scenario.md, Limits); cut the file to the mission's area and time"
        )
    try:
        import xarray as xr
    except ImportError:
        raise ValueError(
            f"{where} needs xarray and a NetCDF reader: pip install gpmform[wind]"
        ) from None
    try:
        ds = xr.open_dataset(path)
    except ImportError:
        raise ValueError(f"{where} needs a NetCDF reader: pip install gpmform[wind]") from None
    except ValueError as exc:
        if "engine" in str(exc) or "backend" in str(exc):
            raise ValueError(
                f"{where}: no NetCDF reader can open {name!r}; pip install gpmform[wind]"
            ) from None
        raise ValueError(f"{where}: cannot read {name!r} as NetCDF ({_first(exc)})") from None
    except OSError as exc:
        raise ValueError(f"{where}: cannot read {name!r} as NetCDF ({_first(exc)})") from None
    with ds:
        return _from_dataset(ds, table, name, ground, where, site)


def _first(exc: Exception) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:200]


def _spec_table(spec: Any, where: str) -> dict[str, Any]:
    fix = 'write wind.field = "FILE.nc" or wind.field = { file = "FILE.nc", ... }'
    if isinstance(spec, str):
        table: dict[str, Any] = {"file": spec}
    elif isinstance(spec, Mapping):
        table = dict(spec)
    else:
        raise ValueError(f"{where} must be a file name or a table (got {shown(spec)}); {fix}")
    for k in table:
        if k not in FIELD_KEYS:
            raise ValueError(f"{where}.{k} is not a key of the field; use one of: " +
                             ", ".join(FIELD_KEYS))  # fmt: skip
    if not isinstance(table.get("file"), str) or not table["file"]:
        raise ValueError(f"{where}.file is required (a NetCDF file name); {fix}")
    for k in ("u", "v", "w", "time_origin"):
        if k in table and (not isinstance(table[k], str) or not table[k]):
            raise ValueError(f"{where}.{k} must be a name (got {shown(table[k])})")
    if "vertical" in table and table["vertical"] not in ABOVE:
        raise ValueError(
            f'{where}.vertical must be "ground" (heights above the terrain) or "datum" (world '
            f"heights) (got {shown(table['vertical'])})"
        )
    return table


def field_file(spec: Any) -> str | None:
    """The file name of a ``wind.field`` value (a name or a table), None if it has none."""
    if isinstance(spec, str):
        return spec
    if isinstance(spec, Mapping) and isinstance(spec.get("file"), str):
        return spec["file"]
    return None


def absolute_field(spec: Any, base_dir: str | Path | None) -> Any:
    """A ``wind.field`` value with its file made absolute (relative to ``base_dir``); a
    value without a file name is returned as it is (the reader names the fault)."""
    name = field_file(spec)
    if name is None:
        return spec
    path = str(resolve_field_path(name, base_dir).resolve())
    return {**spec, "file": path} if isinstance(spec, Mapping) else path


def resolve_field_path(name: str, base_dir: str | Path | None) -> Path:
    """``name`` as a path: absolute as given, else relative to ``base_dir`` (or the working
    directory)."""
    p = Path(name).expanduser()
    if p.is_absolute() or base_dir is None:
        return p
    return Path(base_dir) / p


def _find_variable(ds: Any, key: str, table: dict[str, Any], name: str, where: str) -> Any:
    if key in table:
        if table[key] not in ds.data_vars:
            raise ValueError(
                f"{where}.{key}: {name!r} has no variable {table[key]!r}; its variables: "
                + ", ".join(map(str, ds.data_vars))
            )
        return ds[table[key]]
    standard, names = _VARIABLES[key]
    for v in ds.data_vars.values():
        if v.attrs.get("standard_name") in standard:
            return v
    for n in names:
        if n in ds.data_vars:
            return ds[n]
    return None


def _axis_of(ds: Any, dim: str) -> str | None:
    coord = ds[dim] if dim in ds.variables else None
    attrs = coord.attrs if coord is not None else {}
    for axis, (standard, _, _) in _COORDS.items():
        if attrs.get("standard_name") in standard:
            return axis
    for axis, (_, cf_axis, _) in _COORDS.items():
        if cf_axis and attrs.get("axis") == cf_axis:
            return axis
    for axis, (_, _, names) in _COORDS.items():
        if dim in names:
            return axis
    return None


def _units(attrs: Mapping[str, Any]) -> str | None:
    u = attrs.get("units")
    return u.strip() if isinstance(u, str) else None


def _from_dataset(
    ds: Any, table: dict[str, Any], name: str, ground: Any, where: str, site: Any = None
) -> GriddedWind:
    found = {k: _find_variable(ds, k, table, name, where) for k in ("u", "v", "w")}
    for k, label in (("u", "eastward"), ("v", "northward")):
        if found[k] is None:
            std, names = _VARIABLES[k]
            raise ValueError(
                f"{where}: {name!r} has no {label} wind (looked for standard_name "
                f"{' or '.join(std)} and the names {', '.join(names[:6])}, ...); name it "
                f'with wind.field = {{ file = "{name}", {k} = "NAME" }}'
            )
    u = found["u"]
    dims = list(u.dims)
    axes: dict[str, str] = {}
    geo: set[str] = set()  # longitude/latitude dimensions, regridded at the end
    for dim in dims:
        axis = _axis_of(ds, dim)
        if axis is None:
            if u.sizes[dim] == 1:
                continue
            raise ValueError(
                f"{where}: {name!r}: the dimension {dim!r} of {u.name} is not x, y, height or "
                "time (no CF standard_name or axis attribute recognised); rename it"
            )
        if axis in ("lon", "lat"):
            if site is None:
                raise ValueError(
                    f"{where}: {name!r} is on longitude/latitude ({dim!r}); add a [site] "
                    "(the local frame's origin) or give x/y coordinates in metres"
                )
            geo.add(dim)
            axis = "x" if axis == "lon" else "y"
        if axis in axes.values():
            raise ValueError(f"{where}: {name!r} has two {axis} dimensions ({dims})")
        axes[dim] = axis
    for a in ("x", "y"):
        if a not in axes.values():
            raise ValueError(
                f"{where}: {name!r}: {u.name} has no {a} dimension (its dimensions: "
                f"{', '.join(map(str, dims))}); the field needs x and y in metres"
            )
    order = [d for a in _AXES for d, ax in axes.items() if ax == a]
    squeeze = [d for d in dims if d not in axes]
    arrays: dict[str, np.ndarray | None] = {}
    for k, var in found.items():
        if var is None:
            arrays[k] = None
            continue
        if set(var.dims) != set(dims):
            raise ValueError(
                f"{where}: {name!r}: {var.name} has the dimensions {var.dims}, {u.name} "
                f"{u.dims}; give every wind component on the same grid"
            )
        units = _units(var.attrs)
        if units is None:
            raise ValueError(
                f"{where}: {name!r}: {var.name} has no units attribute; set units = "
                '"m s-1" (or knots)'
            )
        if units not in _SPEED_UNITS:
            raise ValueError(
                f"{where}: {name!r}: {var.name} is in {units!r}, not a wind speed gpmform "
                "reads; give m s-1, knots or km/h"
            )
        data = var.isel({d: 0 for d in squeeze}).transpose(*order).values
        arrays[k] = np.asarray(data, dtype=float) * _SPEED_UNITS[units]
    coords: dict[str, np.ndarray] = {}
    vertical = table.get("vertical")
    for dim in order:
        axis = axes[dim]
        c = ds[dim] if dim in ds.variables else None
        if c is None:
            raise ValueError(f"{where}: {name!r} has no coordinate values for {dim!r}")
        vals = np.asarray(c.values)
        units = _units(c.attrs)
        if axis == "t":
            coords["t"] = _seconds(vals, units, table.get("time_origin"), name, where)
            continue
        if dim in geo:  # degrees
            coords[axis] = vals.astype(float)
            continue
        if units is not None and units not in _LENGTH_UNITS:
            what = (
                "pressure levels" if units.lower() in ("pa", "hpa", "mbar", "millibar") else units
            )
            raise ValueError(
                f"{where}: {name!r}: the {dim!r} coordinate is in {what!r}; give "
                f"{'heights' if axis == 'z' else 'coordinates'} in metres"
            )
        coords[axis] = vals.astype(float) * (_LENGTH_UNITS[units] if units else 1.0)
        if axis == "z" and vertical is None:
            altitude = c.attrs.get("standard_name") == "altitude" or dim in ("altitude", "alt")
            vertical = "datum" if altitude else "ground"
    # a decreasing axis is turned round; a non-monotonic one stays and is refused
    for dim in order:
        axis = axes[dim]
        g = coords[axis]
        if g.size > 1 and np.all(np.diff(g) < 0):
            coords[axis] = g[::-1]
            i = order.index(dim)
            for k, arr in arrays.items():
                if arr is not None:
                    arrays[k] = np.flip(arr, axis=i)
    if geo:
        if len(geo) != 2:
            raise ValueError(f"{where}: {name!r} mixes longitude/latitude with x/y; give one")
        coords["x"], coords["y"], arrays = _regrid_geodetic(coords["x"], coords["y"], arrays, site)
    return GriddedWind(
        coords["x"],
        coords["y"],
        arrays["u"],
        arrays["v"],
        arrays["w"],
        z_m=coords.get("z"),
        t_s=coords.get("t"),
        vertical=vertical or "ground",
        ground=ground,
        source=name,
        where=where,
    )


def _regrid_geodetic(
    lon: np.ndarray, lat: np.ndarray, arrays: dict[str, Any], site: Any
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A longitude/latitude field on the local frame's grid: the box inside the grid's
    outline, as many nodes a side as the file has, each value interpolated linearly in
    longitude/latitude and its (eastward, northward) components turned into local axes
    (geographic east leans from the origin's by the meridians' convergence)."""
    from scipy.interpolate import RegularGridInterpolator

    big_lon, big_lat = np.meshgrid(lon, lat, indexing="ij")
    p = site.to_local(big_lat, big_lon, np.full(big_lat.shape, site.alt_m))
    xs = np.linspace(p[0, :, 0].max(), p[-1, :, 0].min(), lon.size)
    ys = np.linspace(p[:, 0, 1].max(), p[:, -1, 1].min(), lat.size)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    g_lat, g_lon, _ = site.to_geodetic(np.stack([gx, gy, np.zeros_like(gx)], axis=-1))
    pts = np.stack([g_lon.ravel(), g_lat.ravel()], axis=-1)
    alt = np.full(g_lat.shape, site.alt_m)
    east = site.to_local(g_lat, g_lon + 1e-5, alt) - site.to_local(g_lat, g_lon, alt)
    gamma = np.arctan2(east[..., 1], east[..., 0])  # geographic east in local axes
    out: dict[str, Any] = {}
    for k, a in arrays.items():
        if a is None:
            out[k] = None
            continue
        f = RegularGridInterpolator((lon, lat), a, method="linear")
        out[k] = f(pts).reshape(lon.size, lat.size, *a.shape[2:])
    c = np.cos(gamma).reshape(gamma.shape + (1,) * (out["u"].ndim - 2))
    s = np.sin(gamma).reshape(c.shape)
    out["u"], out["v"] = c * out["u"] - s * out["v"], s * out["u"] + c * out["v"]
    return xs, ys, out


def _seconds(vals: np.ndarray, units: str | None, origin: Any, name: str, where: str) -> np.ndarray:
    """Time coordinate values in seconds from the mission start."""
    if np.issubdtype(vals.dtype, np.datetime64):
        t0 = vals.min()
        if origin is not None:
            try:
                t0 = np.datetime64(origin)
            except ValueError:
                raise ValueError(
                    f"{where}.time_origin must be a date and time like 2024-05-01T12:00 "
                    f"(got {origin!r})"
                ) from None
        return (vals - t0) / np.timedelta64(1, "ns") * 1e-9
    if np.issubdtype(vals.dtype, np.timedelta64):
        return vals / np.timedelta64(1, "ns") * 1e-9
    if units is None or units.split(" since ")[0].strip() not in _TIME_UNITS:
        raise ValueError(
            f"{where}: {name!r}: the time coordinate is in {units!r}; give seconds (units "
            '"s") or CF dates ("seconds since 2024-05-01 12:00")'
        )
    scale = _TIME_UNITS[units.split(" since ")[0].strip()]
    t = np.asarray(vals, dtype=float) * scale
    return t - t[0] if " since " in units and origin is None else t


def describe(field: GriddedWind) -> str:
    """One line: the grid's extent (for messages)."""
    b = field.bounds
    parts = [f"{a} in [{lo:g}, {hi:g}]" for a, (lo, hi) in b.items()]
    return ", ".join(parts)
