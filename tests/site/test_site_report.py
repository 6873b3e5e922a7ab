"""The report of a plan over a real site: no-fly polygons with their R_s outline, every
vehicle's height above the raster, the hillshade and the latitude/longitude axes, in the
prepared data, the PNGs and report.html.

The plan is a given trajectory over the ridge raster of test_site_plan (not solved: what
is drawn is the trajectory, whatever it is), past a non-convex no-fly polygon.
"""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest
import shapely
from matplotlib.image import AxesImage
from matplotlib.patches import Polygon
from pyproj import Geod
from rasters import ORIGIN, write_utm
from test_site_plan import CLEARANCE, MAX_AGL, _raster_clearance, _ridge, scenario_text

from gpmform import load_scenario
from gpmform.planfolder import Plan
from gpmform.report import fig_height_above_ground, fig_topview, write_figures
from gpmform.report.html import report_html
from gpmform.report.prep import prepare

#: a wedge (non-convex) north of the route, as [[no_fly]] gives it in local metres
WEDGE = [[60.0, 20.0], [100.0, 20.0], [100.0, 60.0], [80.0, 35.0], [60.0, 60.0]]
ZONE_TOML = f'\n[[no_fly]]\nname = "wedge"\nvertices_m = {WEDGE}\n'


@pytest.fixture(scope="module")
def site_plan(tmp_path_factory):
    d = tmp_path_factory.mktemp("site_report")
    write_utm(d / "ridge.tif", _ridge, cell=10.0)
    (d / "ridge.toml").write_text(scenario_text(zone=False) + ZONE_TOML)
    scn = load_scenario(d / "ridge.toml")
    t = np.linspace(0.0, 60.0, 1201)
    s = t / t[-1]
    start, goal = scn.mission.start_m, scn.mission.goal_m
    lead = np.zeros((t.size, 12))
    lead[:, 0] = start[0] + s * (goal[0] - start[0])
    lead[:, 1] = 12.0 * np.sin(np.pi * s)  # bends toward the wedge
    ground = scn.terrain.height_exact(lead[:, 0], lead[:, 1])
    lead[:, 2] = ground + 6.0 + 8.0 * np.sin(np.pi * s) ** 2
    lead[:, 3:6] = np.gradient(lead[:, 0:3], t, axis=0)
    offsets = np.array([[0.0, 0.0, 0.0], [6.0, 3.0, 0.0], [6.0, -3.0, 0.0]])
    states = np.repeat(lead[None], 3, axis=0)
    states[:, :, 0:3] -= offsets[:, None, :]
    controls = np.zeros((3, t.size, 4))
    controls[..., 0] = scn.vehicle.mass_kg * 9.81
    plan = Plan.from_trajectory(scn, t, states, controls)
    return plan, d / "ridge.tif"


def test_prepared_zones_and_heights_equal_independent_computations(site_plan):
    plan, tif = site_plan
    d = prepare(plan)
    r_s = plan.safety_distance_m
    (zone,) = d.zones
    assert "wedge" in zone.name
    # the outline is the polygon as given (counter-clockwise already), closed
    np.testing.assert_array_equal(zone.ring.T, np.vstack([WEDGE, WEDGE[:1]]))
    # the safety outline is shapely's buffer of the polygon by R_s, and each of its points
    # lies R_s from the polygon (shapely's distance, 1 um)
    buffered = shapely.Polygon(WEDGE).buffer(r_s)
    assert shapely.Polygon(zone.outer_ring.T).equals_exact(buffered, 1e-9)
    dist = shapely.distance(shapely.Polygon(WEDGE), shapely.points(zone.outer_ring.T))
    np.testing.assert_allclose(dist, r_s, atol=1e-6)
    assert shapely.Polygon(WEDGE).contains(shapely.Point(zone.label_xy))
    x0, x1, y0, y1 = d.area  # the view holds the zone and its margin
    assert x0 < zone.outer_ring[0].min() and x1 > zone.outer_ring[0].max()
    assert y0 < zone.outer_ring[1].min() and y1 > zone.outer_ring[1].max()
    # height above ground: z minus the raster's own surface at the samples drawn ...
    assert len(d.hag) == 3
    for i, series in enumerate(d.hag):
        full = plan.states[i, :, 2] - plan.terrain.height_exact(
            plan.states[i, :, 0], plan.states[i, :, 1]
        )
        idx = np.searchsorted(plan.t, series.t)
        np.testing.assert_array_equal(plan.t[idx], series.t)
        np.testing.assert_allclose(series.y, full[idx], rtol=0, atol=1e-12)
        assert series.y.min() == full.min() and series.y.max() == full.max()
        # ... which is the height above the file read apart (rasterio, UTM bilinear), 1 mm
        apart = _raster_clearance(tif, plan.states[i, idx, 0:3])
        np.testing.assert_allclose(series.y, apart, rtol=0, atol=1e-3)
    assert d.ground_clearance_m == CLEARANCE and d.max_agl_m == MAX_AGL
    # the hillshade over the elevation model, in [0, 1] on the terrain grid
    assert d.relief is not None and d.relief.shape == d.terrain[2].shape
    assert 0.0 <= d.relief.min() < d.relief.max() <= 1.0


def test_latitude_and_longitude_follow_the_geodesic_from_the_origin(site_plan):
    """Along the x axis through the origin east is azimuth 90 deg; along y, north is 0 deg:
    pyproj's geodesic (not the topocentric conversion) gives the same degrees within 1e-8
    (1 mm) over the distance scaled from the origin's height h to the ellipsoid, by
    N / (N + h) east and M / (M + h) north (the radii of curvature; the tangent plane
    rises above the ellipsoid by x^2 / 2R, 3 mm at 200 m, which moves the degrees less)."""
    plan, _ = site_plan
    d = prepare(plan)
    geod = Geod(ellps="WGS84")
    lat0, lon0, h = ORIGIN
    a, e2 = geod.a, geod.es
    w = 1.0 - e2 * np.sin(np.radians(lat0)) ** 2
    n_east, m_north = a / np.sqrt(w), a * (1.0 - e2) / w**1.5
    for (m, deg), radius, az, pick in ((d.geo_x, n_east, 90.0, 0), (d.geo_y, m_north, 0.0, 1)):
        near = np.abs(m) <= 250.0
        k = int(near.sum())
        assert k >= 5
        dist = np.abs(m[near]) * radius / (radius + h)
        az_k = np.where(m[near] >= 0, az, az - 180.0)
        g_lon, g_lat, _ = geod.fwd(np.full(k, lon0), np.full(k, lat0), az_k, dist)
        np.testing.assert_allclose(deg[near], (g_lon, g_lat)[pick], rtol=0, atol=1e-8)
    for path, geo in zip(d.paths, d.paths_geo, strict=True):
        la, lo, _ = plan.site.to_geodetic(path.p)
        np.testing.assert_array_equal(geo, np.stack([la, lo], axis=1))


def test_the_figures_draw_zones_heights_relief_and_geodetic_axes(site_plan, tmp_path):
    plan, _ = site_plan
    d = prepare(plan)
    names = [p.name for p in write_figures(d, tmp_path, dpi=40, workers=1)]
    assert "fig7_height_above_ground.png" in names
    assert (tmp_path / "fig7_height_above_ground.png").stat().st_size > 5_000
    ax = fig_topview(d).axes[0]
    assert any(isinstance(im, AxesImage) for im in ax.images), "no hillshade"
    polys = [p for p in ax.patches if isinstance(p, Polygon) and p.get_fill()]
    rings = [p.get_xy() for p in polys]
    assert any(np.allclose(r[:-1], WEDGE) for r in rings if len(r) == len(WEDGE) + 1)
    dashed = [p for p in ax.patches if isinstance(p, Polygon) and p.get_linestyle() == "--"]
    assert len(dashed) == 1 and np.allclose(dashed[0].get_xy(), d.zones[0].outer_ring.T)
    assert "no_fly[0] (wedge)" in [tx.get_text() for tx in ax.texts]
    labels = {c.get_xlabel() or c.get_ylabel() for c in ax.child_axes}
    assert labels == {"longitude [deg]", "latitude [deg]"}
    (hag_ax,) = fig_height_above_ground(d).axes
    lines = {ln.get_label(): ln for ln in hag_ax.get_lines()}
    for i, name in enumerate(plan.vehicle_names):
        np.testing.assert_array_equal(lines[name].get_ydata(), d.hag[i].y)
    limits = sorted(float(ln.get_ydata()[0]) for ln in hag_ax.get_lines()
                    if ln.get_linestyle() == "--")  # fmt: skip
    assert limits == [CLEARANCE, MAX_AGL]


def _f4(spec) -> np.ndarray:
    return np.frombuffer(base64.b64decode(spec["bdata"]), "<f4").astype(float)


def test_the_report_draws_the_zone_the_heights_and_latitude_longitude(site_plan):
    plan, _ = site_plan
    d = prepare(plan)
    text = report_html(plan)
    (spec,) = re.findall(r'id="gpmform-figures">(.*?)</script>', text, re.S)
    figs = {f["id"]: f for f in json.loads(spec)["figures"]}
    view = figs["view3d"]["data"]
    walls = [tr for tr in view if tr["type"] == "surface" and "no-fly" in tr["name"]]
    (wall,) = walls
    assert "wedge" in wall["hovertemplate"]
    np.testing.assert_allclose(wall["x"][0], d.zones[0].ring[0], atol=0.005)
    np.testing.assert_allclose(wall["y"][0], d.zones[0].ring[1], atol=0.005)
    margin = [tr for tr in view if tr.get("name") == "no-fly + R_s"]
    np.testing.assert_allclose(margin[0]["x"], d.zones[0].outer_ring[0], atol=0.005)
    hag = {tr["name"]: tr for tr in figs["ts-hag"]["data"]}
    for i, name in enumerate(plan.vehicle_names):
        np.testing.assert_allclose(_f4(hag[name]["y"]), d.hag[i].y, rtol=1e-6)
    assert f"ground clearance {CLEARANCE:g} m" in hag and f"max above ground {MAX_AGL:g} m" in hag
    lead = next(tr for tr in view if tr.get("name") == plan.vehicle_names[0])
    custom = _f4(lead["customdata"]).reshape(-1, 3)
    assert lead["customdata"]["shape"] == f"{custom.shape[0]},3"
    np.testing.assert_allclose(custom[:, 1:], d.paths_geo[0], rtol=0, atol=1e-5)
    assert "lat %{customdata[1]" in lead["hovertemplate"]
