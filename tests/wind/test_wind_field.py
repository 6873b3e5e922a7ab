"""Gridded wind from NetCDF: read back and interpolated against the formula, the same on
CasADi and NumPy; names, units and orientations recognised; bad files refused in one line
naming wind.field (through the command line)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gpmform.wind import GriddedWind, read_wind_field, wind_from_dict

xr = pytest.importorskip("xarray")

DATA = Path(__file__).parents[2] / "src" / "gpmform" / "scenario" / "data"


def cubic_field(x, y, h, t):
    """A field of degree <= 3 in each coordinate, which the not-a-knot cubic spline
    reproduces exactly."""
    u = 1.0 + 0.01 * x - 2e-5 * y**2 + 3e-7 * x * y * h + 1e-3 * h**3 / 8 - 0.002 * t
    v = -0.5 + 1e-7 * x**3 / 10 + 0.02 * y + 0.05 * h - 1e-5 * t**2 * x / 100
    w = 1e-4 * x * h - 1e-3 * y + 2e-6 * t**3
    return u, v, w


def write(path, x, y, h, t=None, fn=cubic_field, units="m s-1", names=("u", "v", "w"), **kw):
    dims = ("time", "height", "y", "x") if t is not None else ("height", "y", "x")
    tt = t if t is not None else np.zeros(1)
    grid = np.meshgrid(tt, h, y, x, indexing="ij")
    comps = fn(grid[3], grid[2], grid[1], grid[0])
    if t is None:
        comps = [c[0] for c in comps]
    coords = {"x": ("x", x, {"units": "m"}), "y": ("y", y, {"units": "m"}),
              "height": ("height", h, {"units": "m", "standard_name": "height"})}  # fmt: skip
    if t is not None:
        coords["time"] = ("time", t, {"units": "s"})
    ds = xr.Dataset(
        {n: (dims, c, {"units": units}) for n, c in zip(names, comps, strict=True) if n},
        coords=coords,
    )
    for v in kw.values():
        ds = v(ds) if callable(v) else ds
    ds.to_netcdf(path)
    return path


X = np.array([-50.0, -20.0, 0.0, 30.0, 70.0, 120.0, 200.0])  # uneven on purpose
Y = np.array([-40.0, -10.0, 0.0, 15.0, 40.0])
H = np.array([0.5, 2.0, 5.0, 10.0, 20.0])
T = np.array([0.0, 20.0, 45.0, 60.0, 100.0])


def test_netcdf_field_read_back_to_the_formula(tmp_path):
    f = read_wind_field(str(write(tmp_path / "f.nc", X, Y, H, T)))
    rng = np.random.default_rng(4)
    n = 200
    x, y = rng.uniform(X[0], X[-1], n), rng.uniform(Y[0], Y[-1], n)
    h, t = rng.uniform(H[0], H[-1], n), rng.uniform(T[0], T[-1], n)
    expect = np.array(cubic_field(x, y, h, t))
    got = f.velocity_world(t, np.stack([x, y, h]))  # flat ground: height = z
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-6)
    # the optimiser's path: the same spline on SX symbols, with exact derivatives
    ts, ps = ca.SX.sym("t"), ca.SX.sym("p", 3)
    v = f.velocity_world(ts, ps)
    g = ca.Function("g", [ts, ps], [v, ca.jacobian(v, ps)])
    for i in range(5):
        vi, jac = g(t[i], [x[i], y[i], h[i]])
        np.testing.assert_allclose(np.asarray(vi).ravel(), got[:, i], rtol=0, atol=1e-12)
        # d/dx of the formula by a central difference of the formula itself
        d = 1e-3
        du = (np.array(cubic_field(x[i] + d, y[i], h[i], t[i]))
              - np.array(cubic_field(x[i] - d, y[i], h[i], t[i]))) / (2 * d)  # fmt: skip
        np.testing.assert_allclose(np.asarray(jac)[:, 0], du, rtol=0, atol=1e-6)


def test_knots_and_decreasing_axes_and_cf_names(tmp_path):
    def flip(ds):
        ds = ds.isel(y=slice(None, None, -1))
        ds = ds.rename({"u": "UGRD", "v": "northward"})
        ds["northward"].attrs["standard_name"] = "northward_wind"
        ds["UGRD"].attrs["units"] = "kt"  # the file's speeds in knots: converted
        ds["northward"].attrs["units"] = "kt"
        ds["w"].attrs["units"] = "kt"
        return ds

    p = write(tmp_path / "f.nc", X, Y, H, None, flip=flip)
    f = read_wind_field(str(p))
    pts = np.stack([np.full(3, 30.0), np.array([-10.0, 0.0, 15.0]), np.full(3, 5.0)])
    expect = np.array(cubic_field(pts[0], pts[1], pts[2], 0.0)) * 0.514444
    np.testing.assert_allclose(f.velocity_world(0.0, pts), expect, rtol=0, atol=1e-6)


def test_height_above_the_ground_and_clamped_outside(tmp_path):
    p = write(tmp_path / "f.nc", X, Y, H, None)

    def ground(x, y):
        return 3.0 + 0.01 * x

    f = wind_from_dict({"field": str(p)}, ground=ground)
    x, y, h = 70.0, 0.0, 4.0
    z = h + ground(x, y)
    expect = np.array(cubic_field(x, y, h, 0.0))
    np.testing.assert_allclose(f.velocity_world(0.0, np.array([x, y, z])), expect, atol=1e-9)
    # outside the grid the field holds its edge value
    edge = np.array(cubic_field(X[-1], y, H[-1], 0.0))
    far = np.array([X[-1] + 500.0, y, 1000.0])
    np.testing.assert_allclose(f.velocity_world(0.0, far), edge, atol=1e-9)


def test_uniform_field_from_arrays_is_constant():
    g = GriddedWind(X, Y, np.full((7, 5), 1.5), np.full((7, 5), -0.5))
    v = g.velocity_world(np.zeros(4), np.random.default_rng(0).uniform(-30, 30, (3, 4)))
    np.testing.assert_allclose(v, np.array([[1.5], [-0.5], [0.0]]) * np.ones(4), atol=1e-12)


def test_shipped_ridge_field_is_its_script_output(tmp_path):
    """The shipped file is reproducible: its generator writes the same values, and the
    spline reproduces the formula at the grid nodes (float32 storage: 1e-6 relative)."""
    spec = importlib.util.spec_from_file_location("ridge_wind", DATA / "ridge_wind.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(tmp_path / "again.nc")
    with xr.open_dataset(DATA / "ridge-wind.nc") as a, xr.open_dataset(tmp_path / "again.nc") as b:
        for k in ("u", "v", "w"):
            np.testing.assert_array_equal(a[k].values, b[k].values)
    assert (DATA / "ridge-wind.nc").stat().st_size < 200_000
    f = read_wind_field(str(DATA / "ridge-wind.nc"))
    x, y, h = np.meshgrid(mod.X_M[::4], mod.Y_M[::3], mod.H_GRID_M[::2], indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), h.ravel()])
    expect = np.array(mod.wind(*pts))
    np.testing.assert_allclose(f.velocity_world(0.0, pts), expect, rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------------- bad input
def _cli(args, capsys):
    from gpmform.cli import main

    code = main(args)
    return code, capsys.readouterr().err


SCENARIO = """
[mission]
duration_s = 60.0
start_m = [0.0, 0.0, 2.0]
start_attitude_deg = [0.0, 0.0, 0.0]
goal_m = [{goal}, 0.0, 2.0]
[formation]
rows = [1, 2]
spacing_m = 6.0
[limits]
ceiling_m = 8.0
[wind]
field = "f.nc"
"""


def _bad_nan(ds):
    ds["u"][0, 0, 0] = np.nan
    return ds


def _bad_units(ds):
    ds["v"].attrs["units"] = "ft/s"
    return ds


def _no_v(ds):
    return ds.drop_vars("v")


def _no_units(ds):
    del ds["u"].attrs["units"]
    return ds


def _lonlat(ds):
    return ds.rename({"x": "lon"})


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (_bad_nan, "wind.field: u of .* has 1 NaN"),
        (_bad_units, "wind.field: .*'ft/s', not a wind speed"),
        (_no_v, "wind.field: .* has no northward wind"),
        (_no_units, "wind.field: .* has no units attribute"),
        (_lonlat, "wind.field: .* longitude/latitude"),
    ],
)
def test_bad_field_exits_2_naming_the_key(tmp_path, capsys, change, needle):
    write(tmp_path / "f.nc", X, Y, H, None, change=change)
    (tmp_path / "s.toml").write_text(SCENARIO.format(goal=160.0))
    code, err = _cli(["scenario", "check", str(tmp_path / "s.toml")], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    import re

    assert re.search(needle, lines[0]), lines[0]


def test_non_monotonic_and_missing_file_and_route_outside(tmp_path, capsys):
    xs = X.copy()
    xs[[2, 3]] = xs[[3, 2]]
    write(tmp_path / "f.nc", xs, Y, H, None)
    (tmp_path / "s.toml").write_text(SCENARIO.format(goal=160.0))
    code, err = _cli(["scenario", "check", str(tmp_path / "s.toml")], capsys)
    assert code == 2 and "wind.field: the x coordinate of" in err and "not strictly" in err
    (tmp_path / "s.toml").write_text(SCENARIO.format(goal=160.0).replace("f.nc", "g.nc"))
    code, err = _cli(["scenario", "check", str(tmp_path / "s.toml")], capsys)
    assert code == 2 and "wind.field: file " in err and "not found" in err
    # a good file, but the goal lies beyond the grid (x up to 200 m): refused before solving
    write(tmp_path / "f.nc", X, Y, H, None)
    (tmp_path / "s.toml").write_text(SCENARIO.format(goal=400.0))
    s = str(tmp_path / "s.toml")
    for cmd in (["scenario", "check", s], ["plan", s, "--out", str(tmp_path / "o")]):
        code, err = _cli(cmd, capsys)
        assert code == 2, err
        last = err.strip().splitlines()[-1]  # (plan prints its progress before)
        assert "Traceback" not in err and "wind.field: the leader's goal (400, 0) m" in last, err
    assert not (tmp_path / "o").exists()


def test_missing_reader_says_pip_install(tmp_path, monkeypatch):
    import sys

    p = write(tmp_path / "f.nc", X, Y, H, None)
    monkeypatch.setitem(sys.modules, "xarray", None)  # import xarray raises ImportError
    with pytest.raises(ValueError, match=r"pip install gpmform\[wind\]"):
        read_wind_field(str(p))


@pytest.mark.parametrize(
    ("flag", "value"), [("--field-length", "0"), ("--field-error", "nan"), ("--field-error", "-1")]
)
def test_bad_field_error_flags_exit_2(tmp_path, capsys, flag, value):
    code, err = _cli(["simulate", str(tmp_path), flag, value], capsys)
    assert code == 2 and err.strip().splitlines()[-1].startswith(f"gpmform: error: {flag} must")
