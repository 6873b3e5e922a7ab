"""A Gaussian hill written as a raster plans as the same hill written as an analytic peak."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from pyproj import Transformer
from rasters import ORIGIN, UTM, origin_utm

from gpmform.world.site import Site

SITE = Site(*ORIGIN)
HILL = {"x_m": 80.0, "y_m": 4.0, "height_m": 6.0, "sigma_x_m": 25.0, "sigma_y_m": 25.0}


def _hill(x, y):
    return HILL["height_m"] * np.exp(
        -(((x - HILL["x_m"]) / HILL["sigma_x_m"]) ** 2)
        - ((y - HILL["y_m"]) / HILL["sigma_y_m"]) ** 2
    )


def _write_hill(path, cell=4.0, half=(300.0, 200.0)):
    """A UTM raster whose surface, carried into the site's frame, is the hill: each cell's
    height is the one whose local z is the hill at that cell's local (x, y)."""
    e0, n0 = origin_utm()
    nx, ny = int(2 * half[0] / cell), int(2 * half[1] / cell)
    west, north = e0 - half[0], n0 + half[1]
    cols, rows = np.meshgrid(np.arange(nx), np.arange(ny))
    e, n = west + (cols + 0.5) * cell, north - (rows + 0.5) * cell
    lon, lat = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True).transform(e, n)
    at_origin = SITE.to_local(lat, lon, np.full(lat.shape, ORIGIN[2]))  # z: the frame's drop
    h = ORIGIN[2] + _hill(at_origin[..., 0], at_origin[..., 1]) - at_origin[..., 2]
    profile = {"driver": "GTiff", "width": nx, "height": ny, "count": 1, "dtype": "float64",
               "crs": UTM, "transform": Affine(cell, 0.0, west, 0.0, -cell, north)}  # fmt: skip
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(h, 1)


def _scenario(terrain: dict, site: bool) -> dict:
    d = {
        "name": "hill",
        "mission": {"duration_s": 60.0, "start_m": [0.0, 0.0, 3.0], "goal_m": [160.0, 0.0, 3.0],
                    "start_velocity_mps": [0.0, 0.0, 0.0]},
        "formation": {"rows": [1, 2], "spacing_m": 6.0},
        "limits": {"ceiling_m": 20.0},
        "wind": {"steady": {"speed_mps": 2.0, "azimuth_deg": 90.0}},
        "terrain": terrain,
        "solver": {"segments": 8, "order": 6, "max_mesh_iterations": 3},
    }  # fmt: skip
    if site:
        d["site"] = {"origin": dict(zip(("lat_deg", "lon_deg", "alt_m"), ORIGIN, strict=True))}
    return d


def test_a_raster_hill_plans_as_the_analytic_peak(tmp_path):
    from gpmform import plan
    from gpmform.scenario import scenario_from_dict

    _write_hill(tmp_path / "hill.tif")
    peak = scenario_from_dict(
        _scenario({"base": {"amplitude_m": 0.0}, "peaks": [HILL]}, site=False)
    )
    dem = scenario_from_dict(_scenario({"dem": "hill.tif", "margin_m": 60.0}, site=True), tmp_path)
    # the raster's surface is the hill: bilinear on c = 4 m cells, within c^2 / 8 (|f_xx| +
    # |f_yy|), each at most 2 h / sigma^2 for the Gaussian: 0.077 m
    x = np.linspace(10.0, 150.0, 57)
    gx, gy = np.meshgrid(x, np.linspace(-40.0, 40.0, 33))
    err = np.abs(dem.terrain.height_exact(gx, gy) - _hill(gx, gy))
    assert err.max() < 16.0 / 8.0 * 2 * (2 * 6.0 / 25.0**2) + 1e-6
    a, b = plan(peak), plan(dem)
    assert a.status == b.status == "verified"
    assert a.states[0, :, 2].max() > 6.5  # the formation climbs over the hill
    # the same plan up to the raster's interpolation and the spline's measured margin
    gap = dem.terrain.above_m + err.max()
    assert b.summary["objective"] == pytest.approx(a.summary["objective"], rel=1e-4)
    dz = np.abs(b.states[:, :, 2] - a.states[:, :, 2]).max()
    assert dz < gap + 0.05, (dz, gap)
    # the margin shifts the climb a little along the route too: under 1 m of 160 m
    assert np.abs(b.states[:, :, :2] - a.states[:, :, :2]).max() < 1.0
