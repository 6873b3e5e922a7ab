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
import shapely
from pyproj import Transformer
from rasters import ORIGIN, UTM, enu_closed_form, origin_utm, write_utm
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


def scenario_text(dem="ridge.tif", zone=True):
    text = f"""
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
    if zone:
        text += f'[[no_fly]]\nname = "block"\nvertices_geo = {_zone_geo()}\n'
    return text


#: the no-fly zone across the route (local metres): the formation must go round it
ZONE_M = [(35.0, -25.0), (50.0, -25.0), (50.0, 10.0), (35.0, 10.0)]


def _zone_geo():
    lat, lon, _ = SITE.to_geodetic(np.array([[x, y, 0.0] for x, y in ZONE_M]))
    return (
        "["
        + ", ".join(f"[{float(a)!r}, {float(b)!r}]" for a, b in zip(lat, lon, strict=True))
        + "]"
    )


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


def _zone_polygon():
    """The zone in local metres from its lat/lon vertices by the closed form (not gpmform)."""
    text = scenario_text().split("vertices_geo = ")[1].split("\n")[0]
    ll = np.array(json.loads(text))
    return shapely.Polygon(enu_closed_form(ll[:, 0], ll[:, 1], ORIGIN[2])[:, :2])


def _raster_clearance_geo(tif: Path, lat, lon, alt) -> np.ndarray:
    """Altitude above the raster at geodetic points: UTM by pyproj, bilinear by SciPy."""
    with rasterio.open(tif) as src:
        z, tf = src.read(1), src.transform
    interp = RegularGridInterpolator((np.arange(z.shape[0]) + 0.5, np.arange(z.shape[1]) + 0.5), z)
    e, n = Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(lon, lat)
    col, row = (np.asarray(e) - tf.c) / tf.a, (np.asarray(n) - tf.f) / tf.e
    return np.asarray(alt) - interp(np.column_stack([row, col]))


def test_the_written_plan_keeps_every_limit_against_the_data(ridge_plan, site_dir, tmp_path):
    """From trajectory.csv and from the geodetic CSV export, every vehicle clears the raster
    by the ground clearance, stays under max_agl and keeps R_s outside the polygon, each
    measured against the data (the raster file, the zone's own vertices), not the NLP's
    surface or distance."""
    from gpmform.export import export

    out = tmp_path / "plan"
    ridge_plan.write(out)
    rows = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, dtype=None,
                         encoding=None)  # fmt: skip
    xyz = np.column_stack([rows["x"], rows["y"], rows["z"]])
    poly = _zone_polygon()
    d = shapely.distance(poly, shapely.points(xyz[:, 0], xyz[:, 1]))
    assert d.min() >= ridge_plan.scenario.limits.safety_distance_m - 1e-6
    assert d.min() < 5.0  # the formation passes the zone close: the check is not idle
    above = _raster_clearance(site_dir / "ridge.tif", xyz)
    assert CLEARANCE - 1e-6 <= above.min() and above.max() <= MAX_AGL + 1e-6
    res = export(ridge_plan, "csv", tmp_path / "geo.csv", rate_hz=20.0)
    g = np.genfromtxt(res.files[0], delimiter=",", names=True, dtype=None, encoding=None)
    above = _raster_clearance_geo(site_dir / "ridge.tif", g["lat_deg"], g["lon_deg"], g["alt_m"])
    # the geodetic altitude is along the point's own vertical, the plan's z along the
    # origin's: under 1 mm apart within 200 m
    assert CLEARANCE - 1e-3 <= above.min() and above.max() <= MAX_AGL + 1e-3
    local = enu_closed_form(g["lat_deg"], g["lon_deg"], g["alt_m"])
    d = shapely.distance(poly, shapely.points(local[:, 0], local[:, 1]))
    assert d.min() >= ridge_plan.scenario.limits.safety_distance_m - 1e-4


def test_lat_lon_round_trips_through_the_local_frame_to_a_millimetre():
    rng = np.random.default_rng(2)
    lat = ORIGIN[0] + rng.uniform(-0.05, 0.05, 200)
    lon = ORIGIN[1] + rng.uniform(-0.05, 0.05, 200)
    alt = ORIGIN[2] + rng.uniform(-500.0, 1500.0, 200)
    la, lo, al = SITE.to_geodetic(SITE.to_local(lat, lon, alt))
    m_per_deg = 111_000.0
    assert np.max(np.abs(la - lat)) * m_per_deg < 1e-3
    assert np.max(np.abs(lo - lon)) * m_per_deg < 1e-3
    assert np.max(np.abs(al - alt)) < 1e-3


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
        (
            "start_geo = [",
            f"start_geo = {_geo(42.0, 0.0, 6.0)}\n#",
            "is inside the no-fly zone",
        ),
        (", 6.0]\ngoal_geo", ", -2.0]\ngoal_geo", "below limits.ground_clearance_m"),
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
