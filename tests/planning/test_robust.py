"""gpmform.robust: the calibration loop's rules on constructed Monte Carlo rounds, and its
interval against SciPy's."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import gpmform.sim
from gpmform.robust import RobustSettings, robust_plan, wilson_interval
from gpmform.scenario import ScenarioError, load_scenario, scenario_from_dict

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the seed vehicle's figure-of-merit note
        return load_scenario(TINY)


@pytest.mark.parametrize(("kept", "runs"), [(95, 100), (0, 10), (10, 10), (37, 50)])
def test_wilson_interval_is_scipys(kept, runs):
    from scipy.stats import binomtest

    ci = binomtest(kept, runs).proportion_ci(method="wilson")
    assert wilson_interval(kept, runs) == pytest.approx((ci.low, ci.high), abs=1e-12)


def _rounds(monkeypatch, excess: dict[str, float], kept: int = 0, runs: int = 4):
    """Every Monte Carlo round returns ``runs`` runs, ``kept`` of them keeping all, each
    broken one with ``excess``; the calls are recorded."""
    calls = []

    def fake(plan, n, seed, **kw):
        calls.append(plan)
        per_run = [
            {"status": "ok", "keeps_all": i < kept,
             "excess": {k: (-1.0 if i < kept else v) for k, v in excess.items()}}
            for i in range(runs)
        ]  # fmt: skip
        return {"per_run": per_run, "failed": 0}

    monkeypatch.setattr(gpmform.sim, "monte_carlo", fake)
    return calls


def test_the_loop_backs_off_what_breaks_and_stops_at_its_limit(monkeypatch):
    """A bound broken by 0.3 in every run: backed off by growth x 0.3 and re-planned; still
    broken in the next round, the loop stops at max_iterations, saying so."""
    calls = _rounds(monkeypatch, {"state.vx": 0.3, "formation": -0.05})
    rob, nom = robust_plan(_tiny(), RobustSettings(runs=4, max_iterations=1, growth=1.5))
    r = rob.summary["robust"]
    assert r["status"] == "iteration limit" and r["iterations"] == 1
    assert r["backoff"] == {"state.vx": pytest.approx(0.45)}
    assert rob.scenario.solver.backoff["state.vx"] == (pytest.approx(0.45), False)
    assert nom.scenario.solver.backoff == {}
    assert len(calls) == 2 and calls[0] is nom and calls[1] is rob
    assert r["share_kept"] == 0.0 and r["share_interval_95"][1] < 0.5
    assert r["energy_cost_Wh"] == pytest.approx(
        rob.summary["energy"]["electrical_Wh"] - nom.summary["energy"]["electrical_Wh"]
    )


def test_the_loop_stops_when_only_the_formation_breaks(monkeypatch):
    _rounds(monkeypatch, {"formation": 0.2, "state.vx": -0.1})
    rob, nom = robust_plan(_tiny(), RobustSettings(runs=4, max_iterations=3))
    r = rob.summary["robust"]
    assert r["status"] == "only the formation or separation is broken"
    assert r["iterations"] == 0 and rob is nom and r["backoff"] == {}


def test_the_target_reached_ends_the_loop(monkeypatch):
    _rounds(monkeypatch, {"state.vx": 0.3}, kept=4)
    rob, _ = robust_plan(_tiny(), RobustSettings(runs=4, target=0.9))
    assert rob.summary["robust"]["status"] == "target reached"
    assert rob.summary["robust"]["share_kept"] == 1.0


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"target": 1.0}, "robust.target must be < 1"),
        ({"runs": 0}, "robust.runs"),
        ({"growth": 0.5}, "robust.growth must be >= 1"),
        ({"rounds": 3}, "robust.rounds is not a known key"),
    ],
)
def test_a_bad_robust_table_is_one_line_naming_the_key(table, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_from_dict({"robust": table})


def test_the_robust_table_is_read():
    scn = scenario_from_dict({"robust": {"target": 0.9, "runs": 50, "seed": 7}})
    assert scn.robust == RobustSettings(target=0.9, runs=50, seed=7)
    assert scenario_from_dict({}).robust is None


def test_breaks_in_different_runs_still_grow_their_backoffs(monkeypatch):
    """3 runs in 100 break vx and 3 others terrain (each below the 95 % quantile, their
    union not): both are backed off, by the excess of the runs that broke them; a null
    excess (no keep-out to clear) is no break."""
    from gpmform import robust

    runs = [{"status": "ok", "keeps_all": not (i < 6),
             "excess": {"state.vx": 0.2 if i < 3 else -1.0,
                        "terrain": 0.1 if 3 <= i < 6 else -1.0, "obstacles": None}}
            for i in range(100)]  # fmt: skip
    row = robust._round({"per_run": runs, "failed": 0}, 0.95)
    assert row["share_kept"] == 0.94
    assert row["excess_at_target"] == {"state.vx": 0.2, "terrain": 0.1}


def test_a_nominal_plan_that_is_not_verified_is_not_calibrated(monkeypatch):
    import gpmform.robust as robust

    calls = _rounds(monkeypatch, {"state.vx": 0.3})
    real = robust.plan

    def unverified(*a, **k):
        p = real(*a, **k)
        p.summary["status"] = "unverified"
        return p

    monkeypatch.setattr(robust, "plan", unverified)
    rob, nom = robust_plan(_tiny(), RobustSettings(runs=4))
    assert rob.summary["robust"]["status"] == "nominal plan not verified" and calls == []


def test_a_robust_plan_folder_keeps_its_backoffs(monkeypatch, tmp_path):
    from gpmform import read_plan

    _rounds(monkeypatch, {"state.vx": 0.3})
    rob, _ = robust_plan(_tiny(), RobustSettings(runs=4, max_iterations=1))
    rob.write(tmp_path / "rb")
    back = read_plan(tmp_path / "rb")
    assert back.scenario.solver.backoff == {"state.vx": (pytest.approx(0.36), False)}
