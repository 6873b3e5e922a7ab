"""Planning through a gridded wind field: a uniform field plans as the steady wind it
equals; a cross-formation gradient orders the followers' energies as the physics says; a
plan folder keeps its field file and reads back on its own."""

from __future__ import annotations

import copy
import shutil
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from gpmform import plan
from gpmform.planfolder import read_plan
from gpmform.scenario import scenario_from_dict
from gpmform.vehicle import RotorDataWarning

xr = pytest.importorskip("xarray")

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"
X = np.linspace(-60.0, 240.0, 16)
Y = np.linspace(-60.0, 60.0, 9)
H = np.array([0.0, 4.0, 8.0, 16.0])


def write_field(path: Path, u, v) -> Path:
    """A field over the tiny scenario's area: u(x, y), v(x, y) [m/s] at every height."""
    x, y = np.meshgrid(X, Y, indexing="xy")  # (ny, nx)
    shape = (H.size, Y.size, X.size)
    dims = ("height", "y", "x")
    ds = xr.Dataset(
        {
            "u": (dims, np.broadcast_to(u(x, y), shape), {"units": "m s-1"}),
            "v": (dims, np.broadcast_to(v(x, y), shape), {"units": "m s-1"}),
        },
        coords={"x": X, "y": Y, "height": ("height", H, {"units": "m"})},
    )
    ds.to_netcdf(path)
    return path


def tiny(wind: dict, base_dir: Path, peaks: bool = True):
    d = tomllib.loads(TINY.read_text())
    d["wind"] = wind
    if not peaks:
        d["terrain"].pop("peaks")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RotorDataWarning)
        return scenario_from_dict(d, base_dir)


def _plan(scn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RotorDataWarning)
        return plan(scn)


def test_uniform_field_plans_as_the_steady_wind(tmp_path):
    """tiny's wind with its steady part (2 m/s toward +y, weight 0.6) given as a uniform
    gridded field: the same NLP, so the same optimum (J within 1e-6 relative), though every
    follower is now evaluated in the field at its own position."""
    d = tomllib.loads(TINY.read_text())
    steady = copy.deepcopy(d["wind"])
    write_field(tmp_path / "uniform.nc", lambda x, y: 0.0 * x, lambda x, y: 2.0 + 0.0 * x)
    field = {k: v for k, v in steady.items() if k != "steady"}
    field["field"] = "uniform.nc"
    field["weights"] = {"field": 0.6, "gust": 0.4}
    a = _plan(tiny(steady, tmp_path))
    b = _plan(tiny(field, tmp_path))
    assert a.status == b.status == "verified"
    assert not b.model.uniform_wind  # the followers meet the field at their own slots
    assert b.summary["objective"] == pytest.approx(a.summary["objective"], rel=1e-6)


@pytest.fixture(scope="module")
def gradient(tmp_path_factory):
    """The tiny mission without its peak in u = -(2 + 0.15 y) m/s, planned once."""
    tmp = tmp_path_factory.mktemp("gradient")
    write_field(tmp / "grad.nc", lambda x, y: -(2.0 + 0.15 * y) + 0.0 * x,
                lambda x, y: 0.0 * x)  # fmt: skip
    return _plan(tiny({"field": "grad.nc"}, tmp, peaks=False)), tmp


def test_cross_formation_gradient_orders_the_energies(gradient, tmp_path):
    """A headwind that grows across the track (u = -(2 + 0.15 y) m/s, flight toward +x):
    the vehicle further toward +y meets more headwind (the followers sit 3 m either side of
    the leader's track) and uses more energy: the energies rise with the mean y. (The
    optimiser moves the whole formation toward -y, where the headwind turns into a
    tailwind; the order across the formation stays.)"""
    p, field_dir = gradient
    assert p.status == "verified"
    y = np.mean(p.states[:, :, 1], axis=1)  # mean cross-track position of each vehicle
    energy = np.array([v["rotor_coefficient_energy_J"] for v in p.summary["energy_by_vehicle"]])
    order_y = np.argsort(y)
    assert np.all(np.diff(energy[order_y]) > 0), (y, energy)
    # and the plan folder keeps the field: written, moved, read back on its own
    p.write(tmp_path / "plan")
    assert (tmp_path / "plan" / "wind_field.nc").is_file()
    shutil.move(tmp_path / "plan", tmp_path / "moved")
    q = read_plan(tmp_path / "moved")
    assert q.scenario.files["wind.field"] == (tmp_path / "moved" / "wind_field.nc").resolve()
    np.testing.assert_allclose(q.wind_world, p.wind_world, rtol=0, atol=1e-12)
    # the wind each vehicle met: the summary's mean, the report's arrows and traces
    from gpmform.report.figures import fig_wind
    from gpmform.report.prep import prepare

    for i, row in enumerate(p.summary["energy_by_vehicle"]):
        u_met = -(2.0 + 0.15 * p.states[i, :, 1])  # the field's formula (linear: exact)
        assert row["mean_wind_mps"][0] == pytest.approx(np.mean(u_met), abs=1e-9)
        assert row["mean_wind_speed_mps"] == pytest.approx(np.mean(np.abs(u_met)), abs=1e-9)
    d = prepare(p)
    gx, gy, u, v, t_s, h_m = d.wind_arrows
    inside = (np.abs(gy) <= Y[-1]) & (gx >= X[0]) & (gx <= X[-1])
    assert inside.sum() > 20
    np.testing.assert_allclose(u[inside], -(2.0 + 0.15 * gy[inside]), atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert len(d.vehicle_wind_speed) == p.states.shape[0]
    fig = fig_wind(p)
    assert len(fig.axes[1].get_lines()) == p.states.shape[0]


def test_monte_carlo_flies_every_vehicle_in_its_own_perturbed_field(gradient):
    """The closed loop evaluates the field at each vehicle's position, and the Monte
    Carlo's flight wind is the forecast plus the seeded correlated error (weight x
    field_sigma_mps, length field_length_m); the same seed gives the same wind."""
    from gpmform.sim import WindPerturbation, fly
    from gpmform.sim.flight_wind import flight_wind
    from gpmform.wind import CorrelatedWind

    p, _ = gradient
    pert = WindPerturbation(field_sigma_mps=0.4, field_length_m=30.0)
    wind, realised = flight_wind(p.model, np.random.default_rng(5), pert)
    again, _ = flight_wind(p.model, np.random.default_rng(5), pert)
    seed = realised["field_perturbation_seed"]
    pts = p.states[:, ::200, 0:3].reshape(-1, 3).T
    tt = np.tile(p.t[::200], p.states.shape[0])
    error = CorrelatedWind(0.4, 30.0, seed).velocity_world(tt, pts)
    forecast = p.scenario.wind.velocity_world(tt, pts)
    np.testing.assert_allclose(wind.velocity_world(tt, pts), forecast + error, atol=1e-12)
    np.testing.assert_array_equal(again.velocity_world(tt, pts), wind.velocity_world(tt, pts))
    off, _ = flight_wind(p.model, np.random.default_rng(5), WindPerturbation(field_sigma_mps=0))
    np.testing.assert_allclose(off.velocity_world(tt, pts), forecast, atol=1e-12)
    # flown in the forecast field: each vehicle meets the wind at its own position
    flight = fly(p, off)
    assert np.all(np.isfinite(flight.states))
    met = np.array([p.scenario.wind.velocity_world(flight.t, flight.states[i, :, 0:3].T)
                    for i in range(flight.states.shape[0])])  # fmt: skip
    np.testing.assert_allclose(met[:, 0], -(2.0 + 0.15 * flight.states[:, :, 1]), atol=1e-9)
    assert np.ptp(met[:, 0].mean(axis=1)) > 0.5  # the followers 6 m apart: 0.9 m/s
