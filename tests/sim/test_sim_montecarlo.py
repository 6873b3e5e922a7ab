"""Monte Carlo and sweeps on a Dask LocalCluster (in-process, one worker: small and fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gpmform.cli import main
from gpmform.sim import (
    MonteCarloSettings,
    SweepError,
    dask_client,
    monte_carlo,
    parse_vary,
    run_one,
    write_monte_carlo,
)

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory, tiny_plan):
    out = tmp_path_factory.mktemp("tiny-mc")
    tiny_plan.write(out)
    return out


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=1, processes=False) as c:
        yield c


def _strip(result):
    return {k: v for k, v in result.items() if k != "timing"}


def test_monte_carlo_on_local_cluster_is_deterministic(tiny_dir, client):
    from gpmform import read_plan
    from gpmform.sim.flight_wind import WindPerturbation

    fp = read_plan(tiny_dir)
    s = MonteCarloSettings(perturbation=WindPerturbation(turbulence_w20_mps=7.7))
    a = monte_carlo(fp, 3, seed=11, settings=s, client=client)
    b = monte_carlo(fp, 3, seed=11, settings=s, client=client)
    c = monte_carlo(fp, 3, seed=12, settings=s, client=client)
    assert _strip(a) == _strip(b)
    assert _strip(a) != _strip(c)
    # run i of seed S is run 0 of seed S + i
    assert a["per_run"][1] == {**c["per_run"][0], "run": 1}
    assert a["completed"] == 3 and a["failed"] == 0
    assert [r["seed"] for r in a["per_run"]] == [11, 12, 13]
    env = a["formation_error_envelope"]
    assert len(env["mean"]) == len(a["t"]) == fp.t.size
    # the envelope is stored at 6 significant digits (montecarlo._json_floats)
    assert max(env["max"]) == pytest.approx(
        a["distribution"]["max_formation_error_m"]["max"], rel=1e-5
    )
    for k in ("mean", "p95", "max"):
        assert set(a["distribution"]["energy_J"]) >= {"mean", "p95", "max"}
        assert len(env[k]) == fp.t.size
    out = write_monte_carlo(a, tiny_dir)
    assert {p.name for p in out} >= {"montecarlo.json", "montecarlo_formation_envelope.png"}
    data = json.loads((tiny_dir / "montecarlo.json").read_text())
    assert 0.0 <= data["share_keeping_all_constraints"] <= 1.0
    # per bound and per family: the shares are the runs' own flags, the excess their own
    runs = a["per_run"]
    for b, share in a["share_keeping_bound"].items():
        assert share == pytest.approx(np.mean([r["keeps_bound"][b] for r in runs]))
    worst = a["worst_excess"]
    assert set(worst) >= {"separation", "state.vx", "control.U1", "formation"}
    assert worst["state.vx"]["max"] == pytest.approx(max(r["excess"]["state.vx"] for r in runs))
    assert data["distribution"]["electrical_Wh"]["mean"] > data["distribution"]["shaft_Wh"]["mean"]


def _flaky(payload, task):
    if task[1] == 21:
        raise RuntimeError("planted failure")
    return run_one(payload, task)


def test_failed_run_is_reported_and_others_kept(tiny_dir, client):
    from gpmform import read_plan

    r = monte_carlo(read_plan(tiny_dir), 3, seed=20, client=client, task=_flaky)
    assert r["completed"] == 2 and r["failed"] == 1
    assert r["failures"] == [{"run": 1, "seed": 21, "error": "RuntimeError: planted failure"}]
    assert [x["status"] for x in r["per_run"]] == ["ok", "failed", "ok"]
    assert np.isfinite(r["distribution"]["max_tracking_error_m"]["max"])


def test_parse_vary():
    assert parse_vary("wind.gust.v_max_mps=2:8:7") == (
        "wind.gust.v_max_mps",
        [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0],
    )
    assert parse_vary("solver.order=5,6") == ("solver.order", [5, 6])
    for bad in ("wind.gust", "x=1:2", "=1,2", "a..b=1", "a=1:2:0"):
        with pytest.raises(SweepError):
            parse_vary(bad)


def test_cli_simulate_and_bad_input(tiny_dir, tmp_path, capsys):
    # a folder without a plan: one line naming the folder and the fix, exit 2
    assert main(["simulate", str(tmp_path), "--runs", "2"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert str(tmp_path) in err and "gpmform plan" in err, err
    assert main(["simulate", str(tiny_dir), "--runs", "0"]) == 2
    assert "--runs must be >= 1" in capsys.readouterr().err
    assert main(["simulate", str(tiny_dir), "--runs", "2", "--seed", "4", "--workers", "1",
                 "--quiet", "--no-figures"]) == 0  # fmt: skip
    data = json.loads((tiny_dir / "montecarlo.json").read_text())
    assert data["runs"] == 2 and data["seed"] == 4


def test_cli_sweep_bad_key(tmp_path):
    assert main(["sweep", str(TINY), "--vary", "wind.gust.nope=1,2", "--out", str(tmp_path)]) == 2
    assert main(["sweep", str(TINY), "--vary", "wind.gust.v_max_mps=1:2", "--out",
                 str(tmp_path)]) == 2  # fmt: skip


@pytest.mark.slow
def test_sweep_on_local_cluster(tmp_path, client):
    from gpmform.scenario import load_scenario
    from gpmform.sim import sweep

    src = load_scenario(TINY).source
    r = sweep(src, [parse_vary("wind.gust.v_max_mps=1,3")], tmp_path, runs=1, client=client)
    assert [v["status"] for v in r["variants"]] == ["verified", "verified"]
    assert (tmp_path / "sweep.json").is_file() and (tmp_path / "variant-001" / "plan.npz").is_file()


def test_a_worker_does_not_repeat_the_rotor_data_warning(tiny_dir):
    """The planner reports the rotor-data reading once; a plan unpickled in a fresh Dask
    worker (its scenario rebuilt from its table) stays quiet about it."""
    import pickle
    import warnings

    from gpmform import read_plan
    from gpmform.vehicle import RotorDataWarning, VehicleParams, params

    blob = pickle.dumps(read_plan(tiny_dir))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        params._WARNED.clear()  # as in a fresh worker process
        VehicleParams()  # the seed's Table 1 warns
        assert any(issubclass(w.category, RotorDataWarning) for w in seen)
        params._WARNED.clear()
        seen.clear()
        pickle.loads(blob)
    assert not [w for w in seen if issubclass(w.category, RotorDataWarning)]


def test_a_variant_the_pre_solve_checks_refuse_is_an_error_row(tmp_path, client):
    """A duration too short to reach the goal is refused before solving, as `gpmform plan`
    refuses it; the other variant still plans and the sweep goes on."""
    from gpmform.scenario import load_scenario
    from gpmform.sim import sweep

    src = load_scenario(TINY).source
    r = sweep(src, [parse_vary("mission.duration_s=2,60")], tmp_path, client=client)
    rows = [v for v in r["variants"] if not v.get("free_duration")]
    assert rows[0]["status"] == "error" and "refused before solving" in rows[0]["error"]
    assert "mission.duration_s" in rows[0]["error"] or "reach" in rows[0]["error"]
    assert rows[1]["status"] == "verified"
    assert (tmp_path / "variant-000" / "scenario.toml").is_file()
