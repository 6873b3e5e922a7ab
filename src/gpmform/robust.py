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
    return name.startswith(("state.", "control.")) or name in BACKOFF_FAMILIES


def _round(mc: dict[str, Any], target: float) -> dict[str, Any]:
    """One calibration round's numbers: kept share, and each name's excess at the target
    quantile over the flown runs."""
    runs = [r for r in mc["per_run"] if r.get("status") == "ok"]
    kept = sum(bool(r["keeps_all"]) for r in runs)
    names = sorted({k for r in runs for k in r.get("excess", {})})
    quantile = {
        k: float(np.quantile([r["excess"][k] for r in runs], target, method="higher"))
        for k in names
    }
    lo, hi = wilson_interval(kept, len(runs))
    return {
        "runs": len(runs),
        "failed": mc["failed"],
        "kept": kept,
        "share_kept": kept / len(runs) if runs else float("nan"),
        "share_interval_95": [lo, hi],
        "excess_at_target": {k: v for k, v in quantile.items() if v > 0},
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
    status = "iteration limit"
    for it in range(rs.max_iterations + 1):
        say(f"robust: round {it}: flying {rs.runs} closed-loop runs from seed {rs.seed}")
        mc = monte_carlo(current, rs.runs, rs.seed, settings=fs, client=client)
        row = _round(mc, rs.target)
        row["backoff"] = {k: v[0] for k, v in sorted(backoff.items())}
        rounds.append(row)
        say(
            f"robust: round {it}: {row['share_kept']:.0%} of runs keep every constraint "
            f"(target {rs.target:.0%})"
        )
        if row["share_kept"] >= rs.target:
            status = "target reached"
            break
        grow = {k: v for k, v in row["excess_at_target"].items() if _adjustable(k)}
        if not grow:
            broken = [k for k in row["excess_at_target"] if k in _FIXED]
            status = "only the formation or separation is broken" if broken else status
            break
        if it == rs.max_iterations:
            break
        for k, v in grow.items():  # add to what it had; a relative one is read as absolute
            had = backoff.get(k, (0.0, False))
            base = _absolute(current, k, had)
            backoff[k] = (base + rs.growth * v, False)
        say("robust: re-planning with " + ", ".join(f"{k} {v[0]:.3g}" for k, v in grow.items()
                                                     for v in [backoff[k]]))  # fmt: skip
        current = plan(replace(scn, solver=replace(scn.solver, backoff=backoff)), progress=progress)
        if current.status != "verified":
            status = "re-plan not verified"
            break
    last = rounds[-1]
    e_nom, e_rob = nominal.summary["energy"], current.summary["energy"]
    current.summary["robust"] = {
        "status": status,
        "target": rs.target,
        "runs": rs.runs,
        "seed": rs.seed,
        "iterations": len(rounds) - 1,
        "backoff": {k: v[0] for k, v in sorted(backoff.items())},
        "share_kept": last["share_kept"],
        "share_interval_95": last["share_interval_95"],
        "nominal_electrical_Wh": e_nom["electrical_Wh"],
        "electrical_Wh": e_rob["electrical_Wh"],
        "energy_cost_Wh": e_rob["electrical_Wh"] - e_nom["electrical_Wh"],
        "nominal_objective": nominal.summary["objective"],
        "rounds": rounds,
    }
    return current, nominal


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
