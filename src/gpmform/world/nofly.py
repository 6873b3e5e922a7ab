"""No-fly zones: polygons the formation must keep out of, at every height.

A zone is a simple polygon in the local frame (vertices given in metres, in latitude and
longitude through a :class:`~gpmform.world.site.Site`, or read from GeoJSON), checked and
decomposed with shapely:

- the *exact* clearance (NumPy, the verification's) is the signed horizontal distance to
  the polygon: shapely's distance outside, minus the distance to the boundary inside;
- the *smooth* clearance (CasADi and NumPy, the NLP's) is, for each convex part of the
  polygon (the polygon itself when convex; else constrained Delaunay triangles merged
  while their union stays convex), a log-sum-exp over the part's edge half-planes,
  ``log(sum_j exp(k (n_j . p - c_j))) / k - log(m) / k``: never above the largest
  half-plane distance, which is never above the distance to the part. So the smooth
  clearance is a lower bound of the exact one (conservative), equal to it within
  ``log(m) / k`` beside an edge, and below it near a corner, where the half-planes cut
  the corner's rounding.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gpmform._backend import ops_for, shown

from .site import Site, require

__all__ = ["NoFlyZone", "zones_from_scenario", "SHARPNESS_PER_M"]

#: k of the half-plane log-sum-exp [1/m]: within log(m)/k of the max (0.69 m for 4 edges,
#: 2.1 m for 64); a sharper one bends the rows too fast for IPOPT's steps over kilometres
SHARPNESS_PER_M = 2.0
#: a polygon of more vertices than this is refused (each edge is an NLP term)
MAX_VERTICES = 200
#: zones in one scenario
MAX_ZONES = 20


@dataclass(frozen=True, eq=False)
class NoFlyZone:
    """A polygon to keep out of (local metres).

    Attributes
    ----------
    name : str
        For messages: the scenario key (``no_fly[0]``) or the GeoJSON feature.
    vertices : ndarray, shape (n, 2)
        The outer ring, counter-clockwise, not closed.
    parts : tuple of ndarray
        Convex parts, each (m, 2) counter-clockwise: their union is the polygon.
    """

    name: str
    vertices: np.ndarray
    parts: tuple[np.ndarray, ...]
    _poly: Any = field(repr=False)

    @property
    def polygon(self) -> Any:
        """The shapely polygon."""
        return self._poly

    def smooth_clearance(self, px: Any, py: Any) -> list[Any]:
        """Per convex part, a smooth lower bound of the horizontal distance [m] (negative
        inside); CasADi or NumPy."""
        op = ops_for(px, py)
        k = SHARPNESS_PER_M
        out = []
        for part in self.parts:
            a, b = part, np.roll(part, -1, axis=0)
            dist = []
            for (ax, ay), (bx, by) in zip(a, b, strict=True):
                ex, ey = bx - ax, by - ay
                ln = math.hypot(ex, ey)
                nx, ny = ey / ln, -ex / ln  # outward normal of a counter-clockwise edge
                dist.append(nx * (px - ax) + ny * (py - ay))
            # shifted by the largest term, so no exp overflows km away (the shift cancels)
            top = dist[0]
            for d in dist[1:]:
                top = op.fmax(top, d)
            total = 0.0
            for d in dist:
                total = total + op.exp(k * (d - top))
            out.append(top + op.log(total) / k - math.log(len(part)) / k)
        return out

    def clearance(self, px: Any, py: Any) -> np.ndarray:
        """Signed horizontal distance to the polygon [m] (negative inside), exact."""
        shapely = require("shapely", "no_fly")
        px, py = np.broadcast_arrays(np.asarray(px, float), np.asarray(py, float))
        pts = shapely.points(px.ravel(), py.ravel())
        d = shapely.distance(self._poly, pts)
        inside = shapely.contains_xy(self._poly, px.ravel(), py.ravel())
        d = np.where(inside, -shapely.distance(self._poly.exterior, pts), d)
        return d.reshape(px.shape)

    def bounding_disk(self) -> tuple[float, float, float]:
        """(x, y, r) of a disk enclosing the polygon [m]."""
        shapely = require("shapely", "no_fly")
        c = shapely.minimum_bounding_circle(self._poly)
        x, y = c.centroid.x, c.centroid.y
        r = float(np.max(np.hypot(self.vertices[:, 0] - x, self.vertices[:, 1] - y)))
        return float(x), float(y), r


def make_zone(name: str, vertices: Any, key: str | None = None) -> NoFlyZone:
    """A zone from its outer ring (local metres), checked: a simple polygon of >= 3
    vertices with an area; errors name ``key`` (default ``name``)."""
    name, key = name, key or name
    shapely = require("shapely", "no_fly")
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"{key} needs at least 3 vertices [x, y] (got {shown(vertices)})")
    if np.allclose(v[0], v[-1]):
        v = v[:-1]  # a closed ring: GeoJSON repeats the first vertex
    if v.shape[0] < 3 or v.shape[0] > MAX_VERTICES:
        raise ValueError(
            f"{key} has {v.shape[0]} vertices; give 3 to {MAX_VERTICES} (simplify the zone)"
        )
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{key} has a vertex that is not a finite number")
    poly = shapely.Polygon(v)
    if not poly.is_valid:
        raise ValueError(
            f"{key} is not a simple polygon ({shapely.is_valid_reason(poly)}); "
            "give its vertices in order around it, without crossing edges"
        )
    if poly.area <= 0.0:
        raise ValueError(f"{key} has no area")
    poly = shapely.geometry.polygon.orient(poly, 1.0)
    ring = np.asarray(poly.exterior.coords)[:-1]
    return NoFlyZone(name, ring, _convex_parts(poly), poly)


def _convex_parts(poly: Any) -> tuple[np.ndarray, ...]:
    """The polygon as a union of convex polygons (counter-clockwise rings)."""
    shapely = require("shapely", "no_fly")
    if abs(poly.convex_hull.area - poly.area) <= 1e-9 * poly.area:
        return (_ring(shapely.geometry.polygon.orient(poly, 1.0)),)
    tris = list(shapely.constrained_delaunay_triangles(poly).geoms)
    merged = True
    while merged:  # greedy: join two neighbours while their union stays convex
        merged = False
        for i in range(len(tris)):
            for j in range(i + 1, len(tris)):
                if tris[i].intersection(tris[j]).length <= 0.0:
                    continue
                u = shapely.union(tris[i], tris[j])
                if u.geom_type == "Polygon" and abs(u.convex_hull.area - u.area) <= 1e-9 * u.area:
                    tris[i] = shapely.normalize(u)
                    del tris[j]
                    merged = True
                    break
            if merged:
                break
    return tuple(_ring(shapely.geometry.polygon.orient(t, 1.0)) for t in tris)


def _ring(poly: Any) -> np.ndarray:
    """Vertices of a convex polygon without collinear repeats."""
    v = np.asarray(poly.exterior.coords)[:-1]
    keep = []
    for i in range(len(v)):
        a, b, c = v[i - 1], v[i], v[(i + 1) % len(v)]
        if abs((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])) > 1e-12:
            keep.append(b)
    return np.asarray(keep)


def zones_from_scenario(
    value: Any, site: Site | None, base_dir: str | Path | None
) -> tuple[NoFlyZone, ...]:
    """``no_fly``: a list of ``[[no_fly]]`` tables (``name``, and ``vertices_m`` or
    ``vertices_geo``), or a GeoJSON file name (Polygon / MultiPolygon geometries, features
    or a FeatureCollection; longitude before latitude, as RFC 7946 has it)."""
    if isinstance(value, str):
        return _geojson(value, site, base_dir)
    if isinstance(value, Mapping) or not isinstance(value, Sequence):
        raise ValueError(
            'no_fly must be a list of [[no_fly]] tables or a GeoJSON file name ("zones.geojson")'
        )
    if len(value) > MAX_ZONES:
        raise ValueError(f"no_fly has {len(value)} zones, above the limit of {MAX_ZONES}")
    out = []
    for i, z in enumerate(value):
        key = f"no_fly[{i}]"
        if not isinstance(z, Mapping):
            raise ValueError(f"{key} must be a table (got {shown(z)})")
        for k in z:
            if k not in ("name", "vertices_m", "vertices_geo"):
                raise ValueError(f"{key}.{k} is not a key; use name, vertices_m or vertices_geo")
        if ("vertices_m" in z) == ("vertices_geo" in z):
            raise ValueError(
                f"{key} needs one of vertices_m ([[x, y], ...]) and vertices_geo "
                "([[lat, lon], ...])"
            )
        label = f"{key} ({z['name']})" if isinstance(z.get("name"), str) else key
        if "vertices_m" in z:
            out.append(
                make_zone(label, _pairs(z["vertices_m"], f"{key}.vertices_m"), f"{key}.vertices_m")
            )
        else:
            if site is None:
                raise ValueError(f"{key}.vertices_geo needs a [site] (the local frame's origin)")
            ll = _pairs(z["vertices_geo"], f"{key}.vertices_geo")
            _check_latlon(ll[:, 0], ll[:, 1], f"{key}.vertices_geo", "[lat, lon]")
            p = site.to_local(ll[:, 0], ll[:, 1], np.full(len(ll), site.alt_m))
            out.append(make_zone(label, p[:, :2], f"{key}.vertices_geo"))
    return tuple(out)


def _pairs(v: Any, key: str) -> np.ndarray:
    ok = isinstance(v, Sequence) and not isinstance(v, str) and all(
        isinstance(p, Sequence) and not isinstance(p, str) and len(p) == 2
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
        for p in v
    )  # fmt: skip
    if not ok:
        raise ValueError(f"{key} must be a list of number pairs (got {shown(v)})")
    return np.asarray(v, dtype=float)


def _check_latlon(lat: np.ndarray, lon: np.ndarray, key: str, order: str) -> None:
    if np.any(np.abs(lat) >= 90.0) or np.any(np.abs(lon) > 180.0):
        raise ValueError(
            f"{key}: a latitude outside (-90, 90) or a longitude outside [-180, 180]; give "
            f"each vertex as {order}"
        )


def _geojson(name: str, site: Site | None, base_dir: str | Path | None) -> tuple[NoFlyZone, ...]:
    if site is None:
        raise ValueError("no_fly: a GeoJSON file needs a [site] (the local frame's origin)")
    path = Path(name).expanduser()
    if not path.is_absolute():
        path = Path(base_dir or ".") / path
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"no_fly: cannot read {name!r} ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"no_fly: {name!r} is not JSON ({exc})") from None
    rings: list[tuple[str, Any]] = []
    for label, geom in _geometries(doc, name):
        kind = geom.get("type") if isinstance(geom, Mapping) else None
        coords = geom.get("coordinates") if isinstance(geom, Mapping) else None
        if kind == "Polygon":
            rings.append((label, coords[0] if coords else None))
        elif kind == "MultiPolygon":
            rings.extend((f"{label}[{j}]", p[0] if p else None) for j, p in enumerate(coords or []))
    if not rings:
        raise ValueError(f"no_fly: {name!r} holds no Polygon or MultiPolygon geometry")
    if len(rings) > MAX_ZONES:
        raise ValueError(
            f"no_fly: {name!r} has {len(rings)} polygons, above the limit of {MAX_ZONES}"
        )
    out = []
    for label, ring in rings:
        try:
            ll = np.asarray([p[:2] for p in ring], dtype=float)  # [lon, lat(, alt)]
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"no_fly: {label} has coordinates that are not number pairs") from None
        _check_latlon(ll[:, 1], ll[:, 0], f"no_fly: {label}", "[lon, lat] (GeoJSON's order)")
        p = site.to_local(ll[:, 1], ll[:, 0], np.full(len(ll), site.alt_m))
        out.append(make_zone(label, p[:, :2], f"no_fly: {label}"))
    return tuple(out)


def _geometries(doc: Any, name: str):
    """(label, geometry) of a GeoJSON document's polygons, in file order."""
    if not isinstance(doc, Mapping):
        raise ValueError(f"no_fly: {name!r} is not a GeoJSON object")
    kind = doc.get("type")
    if kind == "FeatureCollection":
        for i, f in enumerate(doc.get("features") or []):
            props = f.get("properties") if isinstance(f, Mapping) else None
            label = f"{Path(name).name} feature {i}"
            if isinstance(props, Mapping) and isinstance(props.get("name"), str):
                label += f" ({props['name']})"
            yield label, f.get("geometry") if isinstance(f, Mapping) else None
    elif kind == "Feature":
        yield f"{Path(name).name} feature", doc.get("geometry")
    else:
        yield Path(name).name, doc
