"""A plan over a real site: a ridge raster, geodetic start and goal, the height-above-ground
ceiling, the plan folder's copy of the raster, and the exports' geodetic coordinates."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasters import ORIGIN, UTM, origin_utm, write_utm
from scipy.interpolate import RegularGridInterpolator

from gpmform.world.site import Site

SITE = Site(*ORIGIN)
CLEARANCE, MAX_AGL = 3.0, 20.0


def _ridge(e, n):
    """A 15 m ridge across the route at x = 80 m (the local x is nearly the easting)."""
    e0, _ = origin_utm()
    return 2400.0 + 15.0 * np.exp(-(((e - e0 - 80.0) / 20.0) ** 2)) + 0.0 * n


def _geo(x, y, hag):
    lat, lon, _ = SITE.to_geodetic(np.array([x, y, 0.0]))
    return f"[{float(lat)!r}, {float(lon)!r}, {hag!r}]"


def scenario_text(dem="ridge.tif"):
    return f"""
name = "ridge"
[site]
origin = {{ lat_deg = {ORIGIN[0]}, lon_deg = {ORIGIN[1]}, alt_m = {ORIGIN[2]} }}
[mission]
duration_s = 60.0
start_geo = {_geo(0.0, 0.0, 6.0)}
goal_geo = {_geo(160.0, 0.0, 6.0)}
[formation]
rows = [1, 2]
spacing_m = 6.0
[limits]
ceiling_m = 60.0
ground_clearance_m = {CLEARANCE}
max_agl_m = {MAX_AGL}
[wind]
steady = {{ speed_mps = 2.0, azimuth_deg = 90.0 }}
[terrain]
dem = "{dem}"
margin_m = 80.0
[solver]
segments = 8
order = 6
max_mesh_iterations = 3
"""


@pytest.fixture(scope="module")
def site_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("site")
    write_utm(d / "ridge.tif", _ridge, cell=10.0)
    (d / "ridge.toml").write_text(scenario_text())
    return d


@pytest.fixture(scope="module")
def ridge_plan(site_dir):
    from gpmform import plan

    return plan(site_dir / "ridge.toml")


def _raster_clearance(tif: Path, pos: np.ndarray) -> np.ndarray:
    """Height above the raster of positions (..., 3), computed apart from gpmform: the file
    read with rasterio, bilinear between cell centres in UTM, the position's geodetic
    altitude minus the raster there."""
    with rasterio.open(tif) as src:
        z, tf = src.read(1), src.transform
    rows = np.arange(z.shape[0]) + 0.5
    cols = np.arange(z.shape[1]) + 0.5
    interp = RegularGridInterpolator((rows, cols), z)
    lat, lon, alt = SITE.to_geodetic(pos)
    e, n = Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(lon, lat)
    col = (np.asarray(e) - tf.c) / tf.a
    row = (np.asarray(n) - tf.f) / tf.e
    return alt - interp(np.stack([row.ravel(), col.ravel()], axis=-1)).reshape(row.shape)


def test_the_formation_crosses_the_ridge_within_its_height_band(ridge_plan, site_dir):
    p = ridge_plan
    assert p.status == "verified", [c.as_dict() for c in p.checks if not c.passed]
    names = [c.name for c in p.checks]
    assert "height above ground" in names
    # the start is 6 m above the raster at the geodetic point given
    lat, lon, _ = SITE.to_geodetic(p.states[0, 0, 0:3])
    assert abs(float(lat) - float(scenario_text().split("start_geo = [")[1].split(",")[0])) < 1e-9
    above = _raster_clearance(site_dir / "ridge.tif", p.states[..., 0:3])
    assert abs(above[0, 0] - 6.0) < 1e-6
    # every vehicle stays in the band over the raster itself (computed apart), and the
    # verification's figure is that one to 1 mm (its vertical is the local z axis)
    assert above.min() >= CLEARANCE - 1e-9 and above.max() <= MAX_AGL + 1e-9
    assert abs(above.min() - p.summary["min_terrain_clearance_m"]) < 1e-3
    assert p.states[0, :, 2].max() > 15.0  # it climbed over the ridge


def test_the_plan_folder_keeps_its_raster(ridge_plan, tmp_path):
    from gpmform import read_plan

    out = tmp_path / "out"
    ridge_plan.write(out)
    assert (out / "terrain.tif").is_file()
    assert 'dem = "terrain.tif"' in (out / "scenario.toml").read_text()
    back = read_plan(out)
    np.testing.assert_array_equal(back.scenario.terrain.grid, ridge_plan.scenario.terrain.grid)
    assert back.scenario.mission.start_m == ridge_plan.scenario.mission.start_m
    assert back.scenario.site == ridge_plan.scenario.site


def test_exports_take_the_site(ridge_plan, tmp_path):
    from gpmform.export import export

    res = export(ridge_plan, "qgc", tmp_path / "qgc")  # no origin: the site's
    doc = json.loads(res.files[0].read_text())
    take_off = doc["mission"]["items"][0]["params"]
    lat, lon, alt = SITE.to_geodetic(ridge_plan.states[0, 0, 0:3])
    assert abs(take_off[4] - float(lat)) < 1e-9 and abs(take_off[5] - float(lon)) < 1e-9
    res = export(ridge_plan, "csv", tmp_path / "s.csv", rate_hz=10.0)
    rows = np.genfromtxt(res.files[0], delimiter=",", names=True, dtype=None, encoding=None)
    back = SITE.to_local(rows["lat_deg"], rows["lon_deg"], rows["alt_m"])
    xyz = np.column_stack([rows["x"], rows["y"], rows["z"]])
    np.testing.assert_allclose(back, xyz, atol=1e-4)  # lat/lon written to 1e-9 deg


def _check(path: Path) -> tuple[int, str]:
    """``gpmform scenario check PATH`` in-process (the CLI's own entry): code, stderr."""
    from gpmform.cli import main

    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["scenario", "check", str(path)])
    return code, err.getvalue()


_SITE = (
    f"[site]\norigin = {{ lat_deg = {ORIGIN[0]}, lon_deg = {ORIGIN[1]}, alt_m = {ORIGIN[2]} }}\n"
)
_LATLON = f"lat_deg = {ORIGIN[0]}, lon_deg = {ORIGIN[1]}"


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("[site]\norigin", "[sight]\norigin", "sight is not a known section"),
        ("[site]\norigin = ", "[site]\nplace = ", "site.place is not a site key"),
        (
            _LATLON,
            f"lat_deg = {ORIGIN[1]}, lon_deg = {ORIGIN[0]}",
            "site.origin.lat_deg must be in",
        ),
        (
            "duration_s = 60.0",
            "duration_s = 60.0\nstart_m = [0, 0, 5]",
            "start_m or start_geo, not",
        ),
        ("start_geo = [", "start_geo = [1, ", "mission.start_geo must be [lat_deg"),
        ('dem = "ridge.tif"', 'dem = "nowhere.tif"', "terrain.dem: 'nowhere.tif' not found"),
        ('dem = "ridge.tif"', 'dem = "ridge.toml"', "terrain.dem: cannot read"),
        ("margin_m = 80.0", "margin_m = 80.0\npeaks = []", "terrain.peaks is not a key of an"),
        ("margin_m = 80.0", "margin_m = 5000.0", "reaches beyond ridge.tif's extent"),
        (f"max_agl_m = {MAX_AGL}", "max_agl_m = 2.0", "limits.max_agl_m = 2 m must exceed"),
        (_SITE, "", "mission.start_geo needs a [site]"),
    ],
)
def test_bad_site_input_is_one_line_naming_the_key(site_dir, old, new, needle):
    text = scenario_text()
    assert old in text
    f = site_dir / f"bad-{abs(hash(needle))}.toml"  # beside the raster, which it names
    f.write_text(text.replace(old, new, 1))
    code, err = _check(f)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
