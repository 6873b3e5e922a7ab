"""Plans with margins the closed loop keeps: back-offs calibrated by Monte Carlo.

:func:`robust_plan` plans the scenario, flies the plan closed loop in ``runs`` perturbed
winds (``gpmform.sim.monte_carlo``, on Dask), and backs every state or control bound and
clearance that some runs break off by its excess at the ``target`` quantile of the runs
(times ``growth``), added to what it had (``solver.backoff``, absolute); then it plans
again and flies again, until ``target`` of the runs keep every constraint or
``max_iterations`` re-plans are spent. The guarantee is empirical: the share of runs that
kept every constraint in the last round, with its 95 % Wilson interval; check it in winds
the calibration did not use (``gpmform simulate --seed``). The formation and separation
families have no back-off (the transformed formation keeps its slots exactly; separation
follows from the slots): a round that breaks only those stops, saying so.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from gpmform.planning import Progress, plan
from gpmform.scenario import Scenario, load_scenario
from gpmform.scenario.schema import BACKOFF_FAMILIES, RobustSettings

__all__ = ["RobustSettings", "robust_plan", "wilson_interval"]

#: the families a back-off cannot reach
_FIXED = ("formation", "separation")


def wilson_interval(kept: int, runs: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a share ``kept / runs`` (95 %: z the normal 97.5 % point)."""
    if runs <= 0:
        return (float("nan"), float("nan"))
    p = kept / runs
    d = 1.0 + z * z / runs
    c = (p + z * z / (2 * runs)) / d
    h = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def _adjustable(name: str) -> bool:
    """A limit ``solver.backoff`` reaches (positions are the clearance families')."""
    if name in ("state.x", "state.y", "state.z"):
        return False
    return name.startswith(("state.", "control.")) or name in BACKOFF_FAMILIES


def _excess(r: dict[str, Any], k: str) -> float:
    """A run's excess past limit ``k``; a JSON null (an infinite margin: no keep-out, one
    vehicle) is -inf."""
    v = r.get("excess", {}).get(k)
    return -math.inf if v is None else float(v)


def _round(mc: dict[str, Any], target: float) -> dict[str, Any]:
    """One calibration round's numbers: the share kept, and for each limit some runs break
    the back-off it calls for: its excess at the target quantile over the runs, or, when
    breaks of different limits fall in different runs (each below the quantile while
    their union is not), its excess at the target quantile of the runs that break it."""
    runs = [r for r in mc["per_run"] if r.get("status") == "ok"]
    kept = sum(bool(r["keeps_all"]) for r in runs)
    names = sorted({k for r in runs for k in r.get("excess", {})})
    need = {}
    for k in names:
        vals = np.array([_excess(r, k) for r in runs])
        broken = vals[vals > 0]
        if broken.size == 0:
            continue
        q = float(np.quantile(vals, target, method="higher"))
        need[k] = q if q > 0 else float(np.quantile(broken, target, method="higher"))
    lo, hi = wilson_interval(kept, len(runs))
    return {
        "runs": len(runs),
        "failed": mc["failed"],
        "kept": kept,
        "share_kept": kept / len(runs) if runs else float("nan"),
        "share_interval_95": [lo, hi],
        "excess_at_target": need,
    }


def robust_plan(
    scenario: Scenario | str,
    settings: RobustSettings | None = None,
    *,
    flight_settings: Any = None,
    client: Any = None,
    progress: Progress | None = None,
) -> tuple[Any, Any]:
    """The robust plan and the nominal one, ``(robust, nominal)``.

    ``settings``: the scenario's ``[robust]`` table by default (or its defaults);
    ``flight_settings``: the Monte Carlo's ``MonteCarloSettings``; ``client``: a Dask
    client to fly on. The robust plan's ``summary["robust"]`` records the status
    (``"target reached"``, ``"iteration limit"``, ``"only the formation or separation is
    broken"``, ``"re-plan not verified"``), every round, the back-offs, the achieved share
    with its interval and the energy the margin costs against the nominal plan.
    """
    from gpmform.sim import MonteCarloSettings, monte_carlo

    say = progress or (lambda msg: None)
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    rs = settings or scn.robust or RobustSettings()
    fs = flight_settings or MonteCarloSettings()
    nominal = plan(scn, progress=progress)
    current, backoff = nominal, dict(scn.solver.backoff)
    rounds: list[dict[str, Any]] = []
    replans = 0
    status = "iteration limit"
    if nominal.status != "verified":  # a plan that is not verified is nothing to calibrate
        status = "nominal plan not verified"
    while status == "iteration limit":
        it = len(rounds)
        say(f"robust: round {it}: flying {rs.runs} closed-loop runs from seed {rs.seed}")
        mc = monte_carlo(current, rs.runs, rs.seed, settings=fs, client=client)
        row = _round(mc, rs.target)
        row["backoff"] = {k: v[0] for k, v in sorted(backoff.items())}
        rounds.append(row)
        say(
            f"robust: round {it}: {row['share_kept']:.0%} of runs keep every constraint "
            f"(target {rs.target:.0%})"
        )
        if row["runs"] == 0:
            status = "no run completed"
            break
        if row["share_kept"] >= rs.target:
            status = "target reached"
            break
        grow = {k: v for k, v in row["excess_at_target"].items() if _adjustable(k)}
        if not grow:
            broken = [k for k in row["excess_at_target"] if k in _FIXED]
            status = "only the formation or separation is broken" if broken else status
            break
        if replans == rs.max_iterations:
            break
        tried = dict(backoff)
        for k, v in grow.items():  # add to what it had; a relative one is read as absolute
            tried[k] = (_absolute(current, k, backoff.get(k, (0.0, False))) + rs.growth * v, False)
        say("robust: re-planning with " + ", ".join(f"{k} {tried[k][0]:.3g}" for k in grow))
        again = plan(_with_backoff(scn, tried), progress=progress, warm=current)
        replans += 1
        if again.status != "verified":  # the last verified plan and its back-offs stay
            status = "re-plan not verified"
            break
        current, backoff = again, tried
    e_nom, e_rob = nominal.summary["energy"], current.summary["energy"]
    current.summary["robust"] = {
        "status": status,
        "target": rs.target,
        "runs": rs.runs,
        "seed": rs.seed,
        "iterations": replans,
        "backoff": {k: v[0] for k, v in sorted(backoff.items())},
        "share_kept": rounds[-1]["share_kept"] if rounds else float("nan"),
        "share_interval_95": rounds[-1]["share_interval_95"] if rounds else [math.nan] * 2,
        "nominal_electrical_Wh": e_nom["electrical_Wh"],
        "electrical_Wh": e_rob["electrical_Wh"],
        "energy_cost_Wh": e_rob["electrical_Wh"] - e_nom["electrical_Wh"],
        "nominal_objective": nominal.summary["objective"],
        "rounds": rounds,
    }
    return current, nominal


def _with_backoff(scn: Scenario, backoff: dict[str, tuple[float, bool]]) -> Scenario:
    """``scn`` with ``solver.backoff``, in its source too (the plan folder's scenario.toml
    keeps the margins a re-plan from the folder needs)."""
    import copy

    source = copy.deepcopy(scn.source)
    table = {k: ({"relative": v} if rel else v) for k, (v, rel) in sorted(backoff.items())}
    source.setdefault("solver", {})["backoff"] = table
    return replace(scn, solver=replace(scn.solver, backoff=backoff), source=source, source_text="")


def _absolute(p: Any, name: str, had: tuple[float, bool]) -> float:
    """A back-off as an absolute value (a relative one times its bound's half-width)."""
    value, relative = had
    if not relative:
        return value
    from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES

    kind, short = name.split(".", 1)
    if kind == "state":
        b = p.state_bounds[STATE_NAMES.index(short)]
    else:
        b = p.control_bounds[CONTROL_NAMES.index(short)]
    return value * 0.5 * float(np.ptp(b))
