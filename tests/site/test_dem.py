"""Elevation models: rasters of known surfaces read into a site's local frame."""

from __future__ import annotations

import pickle

import casadi as ca
import numpy as np
import pytest
from pyproj import Transformer
from rasters import ORIGIN, UTM, origin_utm, write_ascii_geographic, write_utm

from gpmform.world.dem import read_dem
from gpmform.world.site import Site

SITE = Site(*ORIGIN)
BOX = (-200.0, 200.0, -150.0, 150.0)


def _plane(e, n):
    e0, n0 = origin_utm()
    return 2450.0 + 0.05 * (e - e0) - 0.03 * (n - n0)


def _bumps(e, n):
    e0, n0 = origin_utm()
    return 2450.0 + 12.0 * np.sin((e - e0) / 23.0) * np.cos((n - n0) / 31.0)


def _reference(surface, lat, lon):
    """The local point on ``surface`` at (lat, lon): the surface evaluated at the point's
    UTM coordinates, carried forward to local axes (the DEM inverts this)."""
    e, n = Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(lon, lat)
    return SITE.to_local(lat, lon, surface(np.asarray(e), np.asarray(n)))


def _random_geodetic(k, seed=3):
    rng = np.random.default_rng(seed)
    xy = rng.uniform([BOX[0] + 5, BOX[2] + 5], [BOX[1] - 5, BOX[3] - 5], (k, 2))
    lat, lon, _ = SITE.to_geodetic(np.column_stack([xy, np.zeros(k)]))
    return lat, lon


def test_a_plane_is_read_exactly_by_raster_and_spline(tmp_path):
    dem = read_dem(write_utm(tmp_path / "p.tif", _plane), site=SITE, box=BOX)
    lat, lon = _random_geodetic(300)
    ref = _reference(_plane, lat, lon)
    # bilinear and the cubic spline both reproduce a plane; 1e-6 m covers round-off
    np.testing.assert_allclose(dem.height_exact(ref[:, 0], ref[:, 1]), ref[:, 2], atol=1e-6)
    np.testing.assert_allclose(dem.height(ref[:, 0], ref[:, 1]), ref[:, 2], atol=1e-6)
    assert dem.above_m < 1e-6 and dem.below_m < 1e-6
    x0, x1, y0, y1 = dem.extent_m
    assert x0 <= BOX[0] and x1 >= BOX[1] and y0 <= BOX[2] and y1 >= BOX[3]


def test_the_measured_deviation_bounds_the_spline_between_its_samples(tmp_path):
    dem = read_dem(write_utm(tmp_path / "b.tif", _bumps), site=SITE, box=BOX)
    assert 0.0 < dem.above_m < 2.0 and 0.0 < dem.below_m < 2.0
    rng = np.random.default_rng(7)
    x = rng.uniform(BOX[0], BOX[1], 20000)
    y = rng.uniform(BOX[2], BOX[3], 20000)
    diff = dem.height_exact(x, y) - dem.height(x, y)
    # measured at the spline cells' midpoints: points elsewhere exceed it by < 10 %
    assert diff.max() <= 1.1 * dem.above_m
    assert -diff.min() <= 1.1 * dem.below_m
    # and the raster surface is the raster: at cell centres it is the file's value
    lat, lon = _random_geodetic(50)
    ref = _reference(_bumps, lat, lon)
    # between centres bilinear differs from the formula by at most the bumps' curvature:
    # 12 m * (10 m)^2 / 8 * (1/23^2 + 1/31^2) ~ 0.5 m
    assert np.max(np.abs(dem.height_exact(ref[:, 0], ref[:, 1]) - ref[:, 2])) < 0.5


def test_the_spline_is_twice_differentiable_on_casadi_symbols(tmp_path):
    dem = read_dem(write_utm(tmp_path / "b.tif", _bumps), site=SITE, box=BOX)
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    h = dem.height(x, y)
    f = ca.Function(
        "f", [x, y], [h, ca.gradient(h, ca.vertcat(x, y)), ca.hessian(h, ca.vertcat(x, y))[0]]
    )
    for px, py in [(12.3, -40.1), (-150.7, 99.9), (3.0, 3.0)]:
        v, g, hh = (np.asarray(a, float) for a in f(px, py))
        assert abs(v.item() - float(dem.height(px, py))) < 1e-9  # one surface, both backends
        d = 1e-4
        fd = [(dem.height(px + d, py) - dem.height(px - d, py)) / (2 * d),
              (dem.height(px, py + d) - dem.height(px, py - d)) / (2 * d)]  # fmt: skip
        np.testing.assert_allclose(g.ravel(), fd, atol=1e-6)
        gx = lambda a, b: np.asarray(f(a, b)[1], float).ravel()  # noqa: E731
        fd2 = (gx(px + d, py) - gx(px - d, py)) / (2 * d)
        np.testing.assert_allclose(hh[:, 0], fd2, atol=1e-5)


def test_a_geographic_ascii_grid_needs_its_crs(tmp_path):
    def surface(lon, lat):
        return 2500.0 + 2000.0 * (lat - ORIGIN[0]) - 800.0 * (lon - ORIGIN[1])

    f = write_ascii_geographic(tmp_path / "g.asc", surface)
    with pytest.raises(ValueError, match=r"terrain.dem_crs: g.asc carries no coordinate"):
        read_dem(f, site=SITE, box=BOX)
    with pytest.raises(ValueError, match=r"terrain.dem_crs = 'EPSG:99999' is not a CRS"):
        read_dem(f, site=SITE, box=BOX, crs="EPSG:99999")
    dem = read_dem(f, site=SITE, box=BOX, crs="EPSG:4326")
    lat, lon = _random_geodetic(100)
    ref = SITE.to_local(lat, lon, surface(lon, lat))
    # GDAL reads a decimal ASCII grid as float32: half an ulp at 2500 m is 1.2e-4 m
    np.testing.assert_allclose(dem.height_exact(ref[:, 0], ref[:, 1]), ref[:, 2], atol=2.5e-4)


def test_nodata_under_the_route_is_refused_and_filled_elsewhere(tmp_path):
    # cell (29, 39) is near the origin (the middle of a 60 x 80 raster), (2, 2) a corner
    route = ((-150.0, 0.0), (150.0, 0.0), 50.0)
    f = write_utm(tmp_path / "h.tif", _plane, nodata=-9999.0, holes=[(29, 39)])
    with pytest.raises(ValueError, match=r"terrain.dem: h.tif has 1 nodata cells within 50 m"):
        read_dem(f, site=SITE, box=BOX, route=route)
    f = write_utm(tmp_path / "k.tif", _plane, nodata=-9999.0, holes=[(2, 2), (3, 2)])
    dem = read_dem(f, site=SITE, box=(-350.0, 350.0, -250.0, 250.0), route=route)
    assert "2 nodata cells away from the route filled" in dem.note
    top = float(dem.note.split("highest elevation (")[1].split(" m)")[0])
    # the hole's centre (row 2, col 2) now holds the highest elevation of the area read
    e0, n0 = origin_utm()
    lon, lat = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True).transform(
        e0 - 400.0 + 25.0, n0 + 300.0 - 25.0
    )
    filled = float(dem.ground_at_geodetic(lat, lon))
    assert abs(filled - top) <= 0.5  # the note rounds to metres
    x = np.linspace(-340.0, 340.0, 41)
    assert np.all(dem.height_exact(*np.meshgrid(x, x * 0.7)) + ORIGIN[2] <= filled + 1e-9)


def test_an_area_beyond_the_raster_is_refused(tmp_path):
    f = write_utm(tmp_path / "s.tif", _plane)
    with pytest.raises(ValueError, match=r"reaches beyond s.tif's extent"):
        read_dem(f, site=SITE, box=(-500.0, 500.0, -100.0, 100.0))


def test_an_elevation_model_pickles_as_the_same_surface(tmp_path):
    dem = read_dem(write_utm(tmp_path / "b.tif", _bumps), site=SITE, box=BOX)
    back = pickle.loads(pickle.dumps(dem))
    x = np.linspace(-150, 150, 7)
    np.testing.assert_array_equal(back.height(x, x / 2), dem.height(x, x / 2))
    np.testing.assert_array_equal(back.height_exact(x, x / 2), dem.height_exact(x, x / 2))
