"""A wind field on longitude/latitude, regridded into the site's local frame."""

from __future__ import annotations

import numpy as np
import pytest
from rasters import ORIGIN, enu_closed_form

from gpmform.world.site import Site

xr = pytest.importorskip("xarray")
SITE = Site(*ORIGIN)


def _field(lon, lat):
    """(eastward, northward) [m/s], linear in longitude and latitude."""
    return 3.0 + 400.0 * (lon - ORIGIN[1]), -1.0 + 250.0 * (lat - ORIGIN[0])


def _write(path):
    lon = ORIGIN[1] + np.linspace(-0.012, 0.012, 13)
    lat = ORIGIN[0] + np.linspace(-0.009, 0.009, 10)
    h = np.array([0.0, 50.0, 200.0])
    big_h, big_lat, big_lon = np.meshgrid(h, lat, lon, indexing="ij")
    u, v = _field(big_lon, big_lat)
    ds = xr.Dataset(
        {"u": (("height", "lat", "lon"), u, {"units": "m s-1"}),
         "v": (("height", "lat", "lon"), v, {"units": "m s-1"})},
        coords={"lon": ("lon", lon, {"units": "degrees_east", "standard_name": "longitude"}),
                "lat": ("lat", lat, {"units": "degrees_north", "standard_name": "latitude"}),
                "height": ("height", h, {"units": "m", "standard_name": "height"})},
    )  # fmt: skip
    ds.to_netcdf(path)
    return path


def test_a_lon_lat_field_is_the_formula_in_local_axes(tmp_path):
    from gpmform.wind import read_wind_field

    f = read_wind_field(str(_write(tmp_path / "ll.nc")), site=SITE)
    (x0, x1), (y0, y1) = f.bounds["x"], f.bounds["y"]
    assert x1 - x0 > 1500.0 and y1 - y0 > 1500.0  # the box inside the 0.024 x 0.018 deg grid
    rng = np.random.default_rng(8)
    p = np.column_stack([rng.uniform(x0, x1, 300), rng.uniform(y0, y1, 300), np.full(300, 50.0)])
    got = np.asarray(f.velocity_world(0.0, p.T))
    lat, lon, _ = SITE.to_geodetic(np.column_stack([p[:, :2], np.zeros(300)]))
    ue, vn = _field(lon, lat)
    # geographic east at each point in local axes, by the closed form (not pyproj)
    a = enu_closed_form(lat, lon + 1e-5, np.full(300, ORIGIN[2]))
    b = enu_closed_form(lat, lon, np.full(300, ORIGIN[2]))
    g = np.arctan2(a[:, 1] - b[:, 1], a[:, 0] - b[:, 0])
    ref_u = np.cos(g) * ue - np.sin(g) * vn
    ref_v = np.sin(g) * ue + np.cos(g) * vn
    # linear in lon/lat: the regrid is exact, the local grid's spline within 1e-4 m/s
    np.testing.assert_allclose(got[0], ref_u, atol=1e-4)
    np.testing.assert_allclose(got[1], ref_v, atol=1e-4)
    assert np.max(np.abs(g)) > 1e-5  # the meridians' convergence is there to turn


def test_a_lon_lat_field_needs_a_site(tmp_path):
    from gpmform.wind import read_wind_field

    with pytest.raises(ValueError, match=r"wind.field: .* longitude/latitude .* add a \[site\]"):
        read_wind_field(str(_write(tmp_path / "ll.nc")))
