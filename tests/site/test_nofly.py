"""No-fly zones: the smooth distance a lower bound of the exact one, convex parts, GeoJSON,
bad polygons, and a fine regular polygon planned as the cylinder it approximates."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from rasters import ORIGIN

from gpmform.world.nofly import SHARPNESS_PER_M, make_zone, zones_from_scenario
from gpmform.world.site import Site

SITE = Site(*ORIGIN)
WEDGE = [[70, -10], [95, -10], [95, 30], [85, 5], [70, 30]]  # non-convex (a notch)


def _points(k=4000, seed=11):
    rng = np.random.default_rng(seed)
    return rng.uniform(40.0, 130.0, k), rng.uniform(-40.0, 60.0, k)


@pytest.mark.parametrize("verts", [WEDGE, [[0, 0], [30, 0], [30, 20], [0, 20]]])
def test_the_smooth_distance_never_exceeds_the_exact_one(verts):
    z = make_zone("z", verts)
    x, y = _points()
    if max(v[0] for v in verts) < 40:
        x, y = x - 70.0, y
    exact = z.clearance(x, y)
    smooth = np.min(z.smooth_clearance(x, y), axis=0)
    # outside, a lower bound (so smooth >= R_s implies exact >= R_s); inside, also inside
    # (a part's internal edges make the smooth depth shallower than the exact one)
    out = exact >= 0
    assert out.sum() > 1000 and (~out).sum() > 50
    assert np.all(smooth[out] <= exact[out] + 1e-9)
    assert np.all(smooth[~out] < 0)
    # beside an edge (its perpendicular foot on the edge, away from corners) the smooth
    # distance is within log(m) / k of the exact one, m the part's edge count
    m_max = max(len(p) for p in z.parts)
    near = (exact > 0.5) & (exact < 5.0)
    gap = exact[near] - smooth[near]
    assert np.median(gap) <= math.log(m_max) / SHARPNESS_PER_M + 1e-9


def test_a_square_s_exact_clearance_is_the_closed_form():
    z = make_zone("sq", [[0, 0], [10, 0], [10, 10], [0, 10]])
    x = np.array([15.0, 13.0, 5.0, 2.0, -3.0])
    y = np.array([5.0, 14.0, 5.0, 5.0, -4.0])
    ref = np.array([5.0, 5.0, -5.0, -2.0, 5.0])  # 3-4-5 triangles at the corners
    np.testing.assert_allclose(z.clearance(x, y), ref, atol=1e-12)


def test_convex_parts_make_up_the_polygon():
    z = make_zone("w", WEDGE)
    assert len(z.parts) >= 2
    parts = [shapely.Polygon(p) for p in z.parts]
    assert all(abs(p.convex_hull.area - p.area) < 1e-9 for p in parts)
    union = shapely.union_all(parts)
    assert abs(union.area - z.polygon.area) < 1e-9
    assert union.symmetric_difference(z.polygon).area < 1e-9
    assert abs(sum(p.area for p in parts) - z.polygon.area) < 1e-9  # no overlaps


def test_bad_polygons_name_their_key():
    with pytest.raises(ValueError, match=r"no_fly\[0\].vertices_m is not a simple polygon"):
        zones_from_scenario([{"vertices_m": [[0, 0], [10, 10], [10, 0], [0, 10]]}], None, None)
    with pytest.raises(ValueError, match=r"no_fly\[0\].vertices_m needs at least 3"):
        zones_from_scenario([{"vertices_m": [[0, 0], [1, 1]]}], None, None)
    with pytest.raises(ValueError, match=r"no_fly\[0\].vertices_geo needs a \[site\]"):
        zones_from_scenario(
            [{"vertices_geo": [[40, -105], [40.1, -105], [40, -105.1]]}], None, None
        )
    with pytest.raises(ValueError, match=r"no_fly\[1\] needs one of vertices_m"):
        zones_from_scenario([{"vertices_m": WEDGE}, {"name": "x"}], None, None)
    with pytest.raises(ValueError, match=r"give each vertex as \[lat, lon\]"):
        swapped = [[-105.45, 40.15], [-105.44, 40.15], [-105.44, 40.16]]
        zones_from_scenario([{"vertices_geo": swapped}], SITE, None)


def _ring(lat, lon, r_m, n=6):
    """A ring of n vertices r_m around (lat, lon) as [lon, lat] pairs (GeoJSON order)."""
    c = SITE.to_local(lat, lon, ORIGIN[2])
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.column_stack([c[0] + r_m * np.cos(th), c[1] + r_m * np.sin(th), np.zeros(n)])
    la, lo, _ = SITE.to_geodetic(pts)
    ring = [[float(b), float(a)] for a, b in zip(la, lo, strict=True)]
    return ring + ring[:1]


def test_geojson_polygons_and_multipolygons_in_lon_lat_order(tmp_path):
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "field"},
         "geometry": {"type": "Polygon", "coordinates": [_ring(40.151, -105.45, 30.0)]}},
        {"type": "Feature", "properties": {},
         "geometry": {"type": "MultiPolygon", "coordinates": [[_ring(40.148, -105.451, 20.0)],
                                                              [_ring(40.149, -105.447, 15.0)]]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [0, 0]}},
    ]}  # fmt: skip
    f = tmp_path / "z.geojson"
    f.write_text(json.dumps(doc))
    zones = zones_from_scenario("z.geojson", SITE, tmp_path)
    assert [z.name for z in zones] == [
        "z.geojson feature 0 (field)",
        "z.geojson feature 1[0]",
        "z.geojson feature 1[1]",
    ]
    # the first zone's centre is where its latitude and longitude say, 30 m hexagon
    c = SITE.to_local(40.151, -105.45, ORIGIN[2])
    assert float(zones[0].clearance(c[0], c[1])) == pytest.approx(-30.0 * math.cos(math.pi / 6))
    swapped = {
        "type": "Polygon",
        "coordinates": [[[b, a] for a, b in _ring(40.151, -105.45, 30.0)]],
    }
    f.write_text(json.dumps(swapped))
    with pytest.raises(ValueError, match=r"\[lon, lat\] \(GeoJSON's order\)"):
        zones_from_scenario("z.geojson", SITE, tmp_path)
    f.write_text(json.dumps({"type": "Point", "coordinates": [0, 0]}))
    with pytest.raises(ValueError, match=r"holds no Polygon or MultiPolygon"):
        zones_from_scenario("z.geojson", SITE, tmp_path)
    f.write_text("{not json")
    with pytest.raises(ValueError, match=r"is not JSON"):
        zones_from_scenario("z.geojson", SITE, tmp_path)


def test_a_fine_regular_polygon_plans_as_the_cylinder_it_approximates():
    from gpmform import load_scenario, plan
    from gpmform.world import KeepOut

    base = load_scenario("tests/data/tiny.toml")
    base = dataclasses.replace(base, keepouts=(), source_text="")
    r, n, centre = 10.0, 96, (45.0, -2.0)  # across the straight route, on flat ground
    cyl = dataclasses.replace(base, keepouts=(KeepOut(*centre, r),))
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rc = r / math.cos(math.pi / n)  # circumscribed: the polygon contains the cylinder
    ring = np.column_stack([centre[0] + rc * np.cos(th), centre[1] + rc * np.sin(th)])
    poly = dataclasses.replace(base, zones=(make_zone("ring", ring),))
    free, a, b = plan(base), plan(cyl), plan(poly)
    assert a.status == b.status == "verified"

    def apart(p, q):
        return float(np.max(np.linalg.norm(p.states[0, :, :2] - q.states[0, :, :2], axis=1)))

    assert apart(free, a) > 3.0  # the obstacle moves the path
    # the polygon (one convex part of 96 edges) keeps at most log(96) / k = 0.46 m more
    # clearance than the cylinder; the two paths agree to that
    extra = b.summary["min_obstacle_clearance_m"] - a.summary["min_obstacle_clearance_m"]
    assert 0.0 <= extra <= math.log(n) / SHARPNESS_PER_M + 0.05
    assert apart(a, b) < 0.5
