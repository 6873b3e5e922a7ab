"""Hostile CLI options: `animate` and `simulate` numbers out of range, usage errors, and
flights whose numbers are not finite. Each bad input is one stderr line naming the option
and exit 2; a diverged flight is a failed run, never a flown one."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from gpmform.cli import main


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory, tiny_plan):
    out = tmp_path_factory.mktemp("hostile-cli") / "plan"
    tiny_plan.write(out)
    return out


def _one_error_line(capsys, prefix: str, *names: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(prefix), err
    assert "Traceback" not in err[0] and "unexpected" not in err[0], err
    for n in names:
        assert n in err[0], err
    return err[0]


# ---------------------------------------------------------------------- animate
@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--dpi", "0"], "--dpi must be in [10, 300]"),
        (["--dpi", "-5"], "--dpi must be in [10, 300]"),
        (["--dpi", "100000"], "--dpi must be in [10, 300]"),
        (["--fps", "1e9", "--duration", "1e9"], "--fps must be > 0 and within [0.1, 60]"),
        (["--fps", "1e-9"], "--fps must be > 0 and within [0.1, 60]"),
        (["--fps", "nan"], "--fps must be > 0 and within [0.1, 60]"),
        (["--fps", "1000", "--duration", "1000"], "--fps must be > 0 and within [0.1, 60]"),
        (["--fps", "60", "--duration", "1000"], "above the limit of 3000; lower --fps or"),
        (["--duration", "inf"], "--duration must be > 0 seconds and finite"),
        (["--duration", "1e308", "--fps", "0.1"], "above the limit of 3000"),
        (["--dpi", "300", "--fps", "60", "--duration", "50"], "pixels in all; lower --dpi"),
    ],
)
def test_animate_numbers_out_of_range_are_one_line_exit_2(
    plan_dir, tmp_path, capsys, options, named
):
    gif = tmp_path / "flight.gif"
    gif.write_bytes(b"an earlier animation")
    assert main(["animate", str(plan_dir), "--out", str(gif), *options]) == 2
    _one_error_line(capsys, "gpmform: error: ", named)
    assert gif.read_bytes() == b"an earlier animation"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.gif"]


def test_animate_at_the_lowest_limits_renders(plan_dir, tmp_path, capsys):
    gif = tmp_path / "small.gif"
    argv = ["animate", str(plan_dir), "--out", str(gif), "--dpi", "10", "--fps", "0.1"]
    assert main([*argv, "--duration", "20", "-q"]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.size == (110, 55) and im.n_frames == 2
        assert im.info["duration"] == 10_000


# ---------------------------------------------------------------------- simulate
@pytest.mark.parametrize("value", ["1e308", "-1", "nan", "inf", "30.5"])
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_turbulence_out_of_range_names_the_option(plan_dir, tmp_path, capsys, value, command):
    if command == "simulate":
        argv = ["simulate", str(plan_dir), "--no-figures"]
    else:
        argv = ["sweep", "seed", "--vary", "wind.gust.v_max_mps=2", "--out", str(tmp_path / "s")]
    assert main([*argv, "--turbulence", value, "--runs", "2"]) == 2
    _one_error_line(capsys, "gpmform: error: ", "--turbulence must be in [0, 30] m/s")
    assert not (plan_dir / "montecarlo.json").exists() and not (tmp_path / "s").exists()


def test_wind_perturbation_refuses_turbulence_above_the_limit():
    from gpmform.sim import WindPerturbation

    WindPerturbation(turbulence_w20_mps=30.0)
    with pytest.raises(ValueError, match="turbulence_w20_mps must be at most 30 m/s"):
        WindPerturbation(turbulence_w20_mps=1e308)


class _NanWind:
    """A wind field whose every value is NaN: the flight through it diverges."""

    def velocity_world(self, t, p):
        return np.full((3, *np.shape(np.asarray(p, dtype=float))[1:]), np.nan)


def test_a_diverged_flight_is_a_failed_run_not_a_flown_one(plan_dir, tmp_path, monkeypatch, capsys):
    import shutil

    import gpmform.sim.montecarlo as mc
    from gpmform.sim import cluster

    own = shutil.copytree(plan_dir, tmp_path / "plan")  # montecarlo.json goes there

    @contextlib.contextmanager
    def in_process(scheduler=None, workers=None, *, processes=True, client=None):
        with cluster.dask_client(workers=1, processes=False) as c:
            yield c

    monkeypatch.setattr(mc, "dask_client", in_process)
    monkeypatch.setattr(mc, "flight_wind", lambda model, rng, pert: (_NanWind(), {}))
    code = main(["simulate", str(own), "--runs", "2", "--no-figures"])
    out = capsys.readouterr().out
    assert "0/2 runs flown (2 failed)" in out, out
    assert "diverged" in out
    assert code == 1


def test_summary_counts_non_finite_numbers_as_failures(tiny_plan):
    from gpmform.sim import MonteCarloSettings, run_one
    from gpmform.sim.montecarlo import summarise_runs, task_payload

    settings = MonteCarloSettings()
    good = run_one(task_payload(tiny_plan), (0, 0, settings))
    assert good["status"] == "ok" and good["finite"]
    nan_energy = {**good, "run": 1, "energy_J": float("nan")}
    inf_error = {**good, "run": 2, "max_tracking_error_m": float("inf")}
    diverged = {**good, "run": 3, "finite": False}
    no_keepouts = {**good, "run": 4, "min_obstacle_clearance_m": float("inf")}
    res = summarise_runs(
        tiny_plan,
        [good, nan_energy, inf_error, diverged, no_keepouts],
        seed=0,
        settings=settings,
    )
    assert (res["completed"], res["failed"]) == (2, 3)
    assert [f["run"] for f in res["failures"]] == [1, 2, 3]
    assert "energy_J" in res["failures"][0]["error"]
    assert "diverged" in res["failures"][2]["error"]
    assert all(
        np.isfinite(v["mean"]) for k, v in res["distribution"].items() if "obstacle" not in k
    )
    assert [r["status"] for r in res["per_run"]] == ["ok", "failed", "failed", "failed", "ok"]


# ---------------------------------------------------------------------- usage errors
@pytest.mark.parametrize(
    ("argv", "prefix", "named"),
    [
        (["simulate", "{dir}", "--runs", "abc"], "gpmform simulate: error: ", "--runs"),
        (["animate", "{dir}", "--dpi", "1.5"], "gpmform animate: error: ", "--dpi"),
        (["export", "{dir}"], "gpmform export: error: ", "--format"),
        (["export", "{dir}", "--format", "kml"], "gpmform export: error: ", "--format"),
        (["bogus"], "gpmform: error: ", "bogus"),
        (["scenario", "frob"], "gpmform scenario: error: ", "frob"),
        (["scenario", "show", "nope"], "gpmform scenario show: error: ", "nope"),
        (["plan", "--frobnicate"], "gpmform: error: ", "--frobnicate"),
        (["plan", "-q", "-v"], "gpmform plan: error: ", "not allowed with"),
    ],
)
def test_usage_errors_are_one_line_exit_2(plan_dir, capsys, argv, prefix, named):
    argv = [a.replace("{dir}", str(plan_dir)) for a in argv]
    assert main(argv) == 2
    line = _one_error_line(capsys, prefix, named)
    assert "usage:" not in line and line.endswith(f"see {prefix.split(': ')[0]} --help")


def test_help_still_prints_the_usage_and_exits_0(capsys):
    assert main(["simulate", "--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: gpmform simulate")


def test_help_states_the_limits(capsys):
    for cmd, texts in {
        "animate": ["[0.1, 60]", "[10, 300]", "3000 frames"],
        "export": ["[0.1, 100000]", "100000 waypoints"],
        "simulate": ["[0, 30]"],
    }.items():
        assert main([cmd, "--help"]) == 0
        out = " ".join(capsys.readouterr().out.split())
        for t in texts:
            assert t in out, (cmd, t)
