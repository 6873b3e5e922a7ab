"""Monte Carlo robustness of a plan: N closed-loop flights in N wind realisations, on Dask.

Run i of ``monte_carlo(plan, runs=N, seed=S)`` flies the wind drawn by
``numpy.random.default_rng(S + i)`` (so ``--runs 1 --seed S+i`` replays it alone). The
result (the content of ``montecarlo.json``) holds, over the completed runs, the mean, 5th
and 95th percentile, min and max of the worst formation error, the smallest obstacle and
terrain clearances, the worst tracking error and the shaft energy; the share of runs that
keep every constraint (and each one); one record per run with its seed and the wind it
met; and the envelope (mean, p95, max over runs) of the worst follower's formation error
at each time. Everything except ``timing`` depends on the seeds only.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gpmform._choices import SIMULATORS
from gpmform._json import finite_or_null
from gpmform.planfolder import Plan

from .cluster import dask_client, map_tasks
from .controller import TrackingGains
from .flight import fly
from .flight_wind import WindPerturbation, flight_wind

__all__ = [
    "METRICS",
    "MonteCarloSettings",
    "monte_carlo",
    "run_one",
    "summarise_runs",
    "write_monte_carlo",
]

#: Per-run metrics that get a distribution in the summary.
METRICS: tuple[str, ...] = (
    "max_formation_error_m",
    "max_tracking_error_m",
    "rms_tracking_error_m",
    "min_obstacle_clearance_m",
    "min_terrain_clearance_m",
    "energy_J",
    "shaft_Wh",
    "electrical_Wh",
    "terminal_error_m",
)


@dataclass(frozen=True)
class MonteCarloSettings:
    """How each run flies: wind perturbation ranges, controller gains, RK4 substeps, and
    the simulator: ``"builtin"``, or ``"rotorpy"`` to fly RotorPy too, in the same wind
    (:mod:`gpmform.sim.rotorpy_sim`), with per-vehicle numbers of both."""

    perturbation: WindPerturbation = field(default_factory=WindPerturbation)
    gains: TrackingGains = field(default_factory=TrackingGains)
    substeps: int = 1
    simulator: str = "builtin"

    def __post_init__(self) -> None:
        if self.simulator not in SIMULATORS:
            raise ValueError(f"simulator must be one of {', '.join(SIMULATORS)}")

    def as_dict(self) -> dict[str, Any]:
        out = {
            "perturbation": self.perturbation.as_dict(),
            "gains": self.gains.as_dict(),
            "substeps": self.substeps,
        }
        if self.simulator != "builtin":
            from .rotorpy_sim import SE3Gains

            out["simulator"] = self.simulator
            out["rotorpy_gains"] = SE3Gains().as_dict()
        return out


# ---------------------------------------------------------------------- one run (a task)
_PLANS: dict[str, Plan] = {}


def _plan_from(payload: dict[str, Any]) -> Plan:
    """The plan of a payload, built once per process (models hold CasADi functions)."""
    key = payload["key"]
    plan = _PLANS.get(key)
    if plan is None:
        if len(_PLANS) > 4:
            _PLANS.clear()
        plan = _PLANS[key] = payload["plan"]
    return plan


def run_one(payload: dict[str, Any], task: tuple[int, int, MonteCarloSettings]) -> dict[str, Any]:
    """Fly one realisation: ``task = (run index, run seed, settings)``.

    Returns the run's record (metrics, realised wind) and, under ``"_series"``, the worst
    follower's formation error at each sample (shape (M,)).
    """
    run, run_seed, settings = task
    plan = _plan_from(payload)
    t0 = time.perf_counter()
    rng = np.random.default_rng(run_seed)
    wind, realised = flight_wind(plan.model, rng, settings.perturbation)
    flight = fly(plan, wind, gains=settings.gains, substeps=settings.substeps)
    rec = {"run": run, "seed": run_seed, "status": "ok", **flight.metrics(), "wind": realised}
    rec["_series"] = flight.formation_error_max_t
    if settings.simulator == "rotorpy":
        from .rotorpy_sim import fly_rotorpy

        rec["simulators"] = {
            "builtin": _per_vehicle(plan, flight),
            "rotorpy": fly_rotorpy(plan, wind),
        }
    rec["_elapsed_s"] = time.perf_counter() - t0
    return rec


def _per_vehicle(plan: Plan, flight: Any) -> dict[str, dict[str, float]]:
    """Each vehicle's tracking error and share of saturated control steps in one flight."""
    e, sat = flight.tracking_error, flight.saturated
    return {
        name: {
            "max_tracking_error_m": float(e[i].max()),
            "rms_tracking_error_m": float(np.sqrt(np.mean(e[i] ** 2))),
            "saturated_fraction": float(sat[i].mean()),
        }
        for i, name in enumerate(plan.vehicle_names)
    }


def per_vehicle_summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per simulator and vehicle, the distribution of each per-vehicle number over runs."""
    runs = [r["simulators"] for r in records if r.get("status") == "ok" and "simulators" in r]
    out: dict[str, Any] = {}
    for sim in sorted({k for r in runs for k in r}):
        names = list(runs[0][sim])
        out[sim] = {
            n: {
                k: _dist(np.array([r[sim][n][k] for r in runs], dtype=float))
                for k in ("max_tracking_error_m", "rms_tracking_error_m", "saturated_fraction")
            }
            for n in names
        }
    return out


def task_payload(plan: Plan) -> dict[str, Any]:
    """The plan as a task argument, keyed so each worker rebuilds its model once."""
    h = hashlib.sha1(json.dumps(plan.scenario.source, sort_keys=True, default=str).encode())
    h.update(plan.formulation.encode())
    for a in (plan.t, plan.states, plan.controls):
        h.update(np.ascontiguousarray(a).tobytes())
    return {"plan": plan, "key": h.hexdigest()}


# ---------------------------------------------------------------------- the study
def monte_carlo(
    plan: Any,
    runs: int,
    seed: int = 0,
    *,
    settings: MonteCarloSettings | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
    task: Callable[..., dict[str, Any]] = run_one,
) -> dict[str, Any]:
    """Fly ``runs`` wind realisations of ``plan`` through Dask and summarise them.

    Parameters
    ----------
    plan : gpmform.Plan
    runs : int
        Number of realisations, >= 1.
    seed : int
        Run i uses seed ``seed + i``.
    settings : MonteCarloSettings, optional
    scheduler : str, optional
        Address of a running Dask scheduler; default a :class:`distributed.LocalCluster`.
    workers : int, optional
        Local cluster size.
    processes : bool
        Local workers as processes (default) or threads.
    client : distributed.Client, optional
        An existing client (overrides ``scheduler``/``workers``).
    progress : callable, optional
        ``progress(completed, total)``.
    task : callable
        The per-run function (``run_one``; tests substitute one that fails).

    Returns
    -------
    dict
        The content of ``montecarlo.json`` (see the module docstring).
    """
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1 (got {runs!r})")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer (got {seed!r})")
    settings = settings or MonteCarloSettings()
    payload = task_payload(plan)
    items = [(i, int(seed) + i, settings) for i in range(int(runs))]
    t0 = time.perf_counter()
    with dask_client(scheduler, workers, processes=processes, client=client) as c:
        n_workers = len(c.scheduler_info().get("workers", {}))
        outcomes = map_tasks(
            c, task, items, shared=payload, key_prefix=f"run-{payload['key'][:8]}-{seed}",
            on_done=progress,
        )  # fmt: skip
    wall = time.perf_counter() - t0
    records = []
    for (i, s, _), o in zip(items, outcomes, strict=True):
        if o["ok"]:
            records.append(o["result"])
        else:
            records.append(
                {"run": i, "seed": s, "status": "failed", "error": o["error"],
                 "traceback": o["traceback"]}
            )  # fmt: skip
    result = summarise_runs(plan, records, seed=int(seed), settings=settings)
    result["timing"] = {
        "wall_s": wall,
        "workers": n_workers,
        "runs_per_s": len(items) / wall if wall > 0 else float("nan"),
        "mean_run_s": float(
            np.mean([r["_elapsed_s"] for r in records if "_elapsed_s" in r] or [np.nan])
        ),
    }
    return result


def _dist(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {k: float("nan") for k in ("mean", "p5", "p95", "min", "max")}
    # an infinite value (a clearance with no keep-out to clear) is taken as it is, not
    # interpolated with (inf - inf is no number)
    how: Literal["linear", "nearest"] = "linear" if np.all(np.isfinite(values)) else "nearest"
    return {
        "mean": float(np.mean(values)),
        "p5": float(np.percentile(values, 5, method=how)),
        "p95": float(np.percentile(values, 95, method=how)),
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def non_finite_reason(rec: dict[str, Any]) -> str | None:
    """Why a flown run's numbers cannot be counted, or None if they can.

    A run is flown only if its trajectory and every metric are finite (an obstacle
    clearance of +inf, with no keep-out to clear, excepted): a diverged or NaN flight is
    a failure, never a statistic.
    """
    if rec.get("finite") is False:
        return "the closed-loop flight diverged: its states are not finite"
    bad = []
    for k in METRICS:
        v = float(rec.get(k, np.nan))
        if not (np.isfinite(v) or (k == "min_obstacle_clearance_m" and v == np.inf)):
            bad.append(f"{k} = {v}")
    series = rec.get("_series")
    if series is not None and not np.all(np.isfinite(np.asarray(series, dtype=float))):
        bad.append("the formation error over time")
    return f"the flight's numbers are not finite: {', '.join(bad)}" if bad else None


def _judged(rec: dict[str, Any]) -> dict[str, Any]:
    """``rec``, or a failed copy of it if its numbers are not finite."""
    if rec.get("status") != "ok":
        return rec
    why = non_finite_reason(rec)
    return rec if why is None else {**rec, "status": "failed", "error": why}


def summarise_runs(
    plan: Plan, records: list[dict[str, Any]], *, seed: int, settings: MonteCarloSettings
) -> dict[str, Any]:
    """Distributions, constraint shares, envelopes and per-run records (JSON-ready).

    A record with ``status`` ``"ok"`` whose numbers are not finite counts as failed
    (:func:`non_finite_reason`).
    """
    records = [_judged(r) for r in records]
    ok = [r for r in records if r.get("status") == "ok"]
    failed = [r for r in records if r.get("status") != "ok"]
    dists = {k: _dist(np.array([r[k] for r in ok], dtype=float)) for k in METRICS}
    tol = plan.scenario.formation.tolerance_m
    n = len(ok)
    share = lambda flags: float(np.mean(flags)) if n else float("nan")  # noqa: E731
    constraints = sorted({k for r in ok for k in r["keeps"]})
    bounds = sorted({k for r in ok for k in r.get("keeps_bound", {})})
    excess_keys = sorted({k for r in ok for k in r.get("excess", {})})
    if ok:
        series = np.stack([np.asarray(r["_series"], dtype=float) for r in ok])
        series = np.where(np.isfinite(series), series, np.nan)
        env = {
            "mean": np.nanmean(series, axis=0),
            "p95": np.nanpercentile(series, 95, axis=0),
            "max": np.nanmax(series, axis=0),
        }
    else:
        env = {k: np.full(plan.t.size, np.nan) for k in ("mean", "p95", "max")}
    clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in records]
    return {
        "plan_scenario": plan.scenario.name,
        "formulation": plan.formulation,
        "vehicles": plan.vehicle_names,
        "seed": seed,
        "runs": len(records),
        "completed": n,
        "failed": len(failed),
        "failures": [{"run": r["run"], "seed": r["seed"], "error": r["error"]} for r in failed],
        "settings": settings.as_dict(),
        "formation_tolerance_m": tol,
        "share_keeping_all_constraints": share([r["keeps_all"] for r in ok]),
        "share_keeping": {c: share([r["keeps"][c] for r in ok]) for c in constraints},
        # per state and control bound by name, and each family's and bound's worst excess
        # past its limit over the runs (> 0: broken by that much; SI units)
        "share_keeping_bound": {b: share([r["keeps_bound"][b] for r in ok]) for b in bounds},
        "worst_excess": {
            k: _dist(np.array([r["excess"][k] for r in ok], dtype=float)) for k in excess_keys
        },
        "share_formation_error_within_tolerance": share(
            [r["max_formation_error_m"] <= tol for r in ok]
        ),
        "distribution": dists,
        **({"per_vehicle": per_vehicle_summary(ok)} if any("simulators" in r for r in ok) else {}),
        "t": plan.t.tolist(),
        "formation_error_envelope": {k: _json_floats(v) for k, v in env.items()},
        "per_run": finite_or_null(clean),
    }


def _json_floats(a: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else float(f"{x:.6g}") for x in np.asarray(a, float)]


# ---------------------------------------------------------------------- output
def write_monte_carlo(
    result: dict[str, Any], directory: str | Path, *, figures: bool = True
) -> list[Path]:
    """Write ``montecarlo.json`` (and the two figures) into ``directory``."""
    from gpmform._files import write_text

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(finite_or_null(result), indent=1, allow_nan=False)
    written = [write_text(out / "montecarlo.json", text)]
    if figures:
        from .figures import write_monte_carlo_figures

        written.extend(write_monte_carlo_figures(result, out))
    return written
