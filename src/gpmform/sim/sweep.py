"""Parameter sweeps: plan (and optionally fly) a scenario for each value of one or more fields.

``--vary wind.gust.v_max_mps=2:8:7`` means 7 values evenly from 2 to 8 (``start:stop:count``);
``--vary solver.order=5,6,7`` lists values. Several ``--vary`` make the Cartesian product.
Varying ``mission.duration_s`` (alone, over several numbers) adds one variant whose duration
is free over the swept range (``mission.duration_s = {min, max}``: the optimiser chooses
it, for the scenario's ``solver.objective``) and writes ``energy_vs_duration.png`` with it
on the curve. Every variant is
validated before anything is submitted; each variant is one Dask task
(plan, verify and, with ``runs > 0``, a serial Monte Carlo of its own on that worker).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from gpmform._files import write_text
from gpmform._json import finite_or_null
from gpmform.formation import build_model
from gpmform.planning import PlanningError, precheck
from gpmform.scenario import ScenarioError, scenario_from_dict

from .cluster import dask_client, map_tasks
from .energy_figures import write_energy_figure
from .montecarlo import MonteCarloSettings, run_one, summarise_runs

__all__ = ["SweepError", "free_duration_range", "parse_vary", "sweep", "variant_sources"]


class SweepError(ValueError):
    """A malformed ``--vary`` or a variant that is not a valid scenario."""


#: variants of one sweep at most (each is a whole plan; checked before any is built)
MAX_VARIANTS = 1000


def parse_vary(spec: str) -> tuple[str, list[Any]]:
    """``"a.b.c=2:8:7"`` -> ("a.b.c", [2.0, 3.0, ..., 8.0]); ``"a.b=1,2,3"`` -> list."""
    if "=" not in spec:
        raise SweepError(f"--vary {spec!r}: expected KEY=START:STOP:COUNT or KEY=V1,V2,...")
    key, _, rhs = spec.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise SweepError(f"--vary {spec!r}: the key must be a dotted path like wind.gust.v_max_mps")
    n = 0
    try:
        if ":" in rhs:
            parts = rhs.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError
        else:
            values: list[Any] = [_scalar(v) for v in rhs.split(",") if v.strip()]
            if not values:
                raise ValueError
    except ValueError:
        raise SweepError(
            f"--vary {spec!r}: give START:STOP:COUNT (numbers, COUNT >= 1) or V1,V2,..."
        ) from None
    if n > MAX_VARIANTS:
        raise SweepError(
            f"--vary {spec!r}: COUNT {n} is above the limit of {MAX_VARIANTS} plans per sweep"
        )
    if n:
        values = [float(v) for v in np.linspace(a, b, n)]
    return key, values


def _scalar(text: str) -> Any:
    t = text.strip()
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(t.lower(), t)


def _set(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = d
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise SweepError(f"--vary {key}: {'.'.join(parts[: i + 1])} is not a table")
        node = nxt
    old = node.get(parts[-1])
    if isinstance(old, int) and not isinstance(old, bool):
        try:
            whole = float(value).is_integer()
        except (TypeError, ValueError):
            raise SweepError(
                f"--vary {key}: {value!r} is not a number ({key} is {old} in the scenario)"
            ) from None
        if whole:
            value = int(value)
    node[parts[-1]] = value


DURATION_KEY = "mission.duration_s"


def free_duration_range(vary: list[tuple[str, list[Any]]]) -> tuple[float, float] | None:
    """The swept range of a sweep over ``mission.duration_s`` alone (two or more numbers),
    for its free-duration variant; else None."""
    if len(vary) != 1 or vary[0][0] != DURATION_KEY:
        return None
    values = vary[0][1]
    if len(values) < 2 or not all(isinstance(v, int | float) for v in values):
        return None
    lo, hi = float(min(values)), float(max(values))
    return (lo, hi) if hi > lo else None


def variant_sources(
    source: dict[str, Any], vary: list[tuple[str, list[Any]]]
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """All (overrides, scenario table) pairs of the product (and the free-duration variant
    of :func:`free_duration_range`), each validated.

    Raises
    ------
    SweepError
        A variant is not a valid scenario (the message names the key and value).
    """
    keys = [k for k, _ in vary]
    count = math.prod(len(v) for _, v in vary)
    if count > MAX_VARIANTS:
        raise SweepError(
            f"--vary: {count} variants, above the limit of {MAX_VARIANTS} plans per sweep; "
            "sweep fewer values"
        )
    combos = [dict(zip(keys, c, strict=True)) for c in itertools.product(*(v for _, v in vary))]
    if free := free_duration_range(vary):
        combos.append({DURATION_KEY: {"min": free[0], "max": free[1]}})
    out = []
    for over in combos:
        d = copy.deepcopy(source)
        for k, v in over.items():
            _set(d, k, v)
        try:
            scenario_from_dict(d)
        except ScenarioError as exc:
            raise SweepError(f"--vary {over}: {exc}") from None
        out.append((over, d))
    return out


def _refusal(d: dict[str, Any]) -> str:
    """Why `gpmform plan` would refuse this variant before solving ("" if it would not)."""
    try:
        precheck(build_model(scenario_from_dict(d)))
    except PlanningError as exc:
        return str(exc)
    return ""


def _check_out(out: Path) -> None:
    """``out`` can take the sweep: not a file or a plan folder, under a writable folder
    (checked before any task, so that no solve is lost to it)."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {str(out)!r} exists and is not a folder; choose another")
    if (out / "summary.json").exists():
        raise SweepError(f"--out {str(out)!r} is a plan folder; give a new or sweep folder")
    parent = next((p for p in (out, *out.absolute().parents) if p.exists()), Path("/"))
    if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        raise SweepError(f"--out {str(out)!r}: {str(parent)!r} is not writable; choose another")


def plan_variant(_shared: Any, item: tuple[int, dict, dict, int, int, MonteCarloSettings]) -> dict:
    """One sweep task: plan the variant, verify it, optionally fly ``runs`` realisations."""
    from gpmform.planning import plan

    from .montecarlo import task_payload

    index, over, source, runs, seed, settings = item
    t0 = time.perf_counter()
    p = plan(scenario_from_dict(source))
    res: dict[str, Any] = {
        "index": index,
        "overrides": over,
        "summary": p.summary,
        "plan": p,
        "source": source,
    }
    if runs > 0 and p.solution.success:
        payload = task_payload(p)
        recs = []
        for i in range(runs):
            try:
                recs.append(run_one(payload, (i, seed + i, settings)))
            except Exception as exc:  # noqa: BLE001 - reported with its seed, others kept
                recs.append({"run": i, "seed": seed + i, "status": "failed", "error": repr(exc)})
        mc = summarise_runs(p, recs, seed=seed, settings=settings)
        res["montecarlo"] = mc
    res["elapsed_s"] = time.perf_counter() - t0
    return res


def sweep(
    source: dict[str, Any],
    vary: list[tuple[str, list[Any]]],
    out: str | Path,
    *,
    runs: int = 0,
    seed: int = 0,
    settings: MonteCarloSettings | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Plan every variant through Dask; write ``OUT/variant-NNN/`` and ``OUT/sweep.json``.

    Returns the content of ``sweep.json``: one row per variant with its overrides, status,
    objective, shaft and electrical Wh, verification extremes and (with ``runs``) the Monte Carlo
    share within tolerance; failed variants carry their error. A variant the planner's
    pre-solve checks refuse is not sent and its row carries the reason; a sweep all of
    whose variants are refused is refused whole (:class:`SweepError`).
    """
    out = Path(out)
    _check_out(out)
    variants = variant_sources(source, vary)
    refusals = [_refusal(d) for _, d in variants]
    if all(refusals):
        raise SweepError(f"--vary {variants[0][0]}: {refusals[0]}")
    settings = settings or MonteCarloSettings()
    items = [
        (i, o, d, int(runs), int(seed), settings)
        for i, (o, d) in enumerate(variants)
        if not refusals[i]
    ]
    t0 = time.perf_counter()
    with dask_client(scheduler, workers, processes=processes, client=client) as c:
        sent = map_tasks(c, plan_variant, items, key_prefix="variant", on_done=progress)
    out.mkdir(parents=True, exist_ok=True)  # after the tasks: a failed start leaves nothing
    done = iter(sent)
    outcomes: list[dict[str, Any]] = [
        {"ok": False, "error": f"refused before solving: {why}"} if why else next(done)
        for why in refusals
    ]
    rows = []
    for i, ((over, d), o) in enumerate(zip(variants, outcomes, strict=True)):
        row: dict[str, Any] = {"variant": i, "overrides": over, "dir": f"variant-{i:03d}"}
        vdir = out / row["dir"]
        if not o["ok"]:
            vdir.mkdir(exist_ok=True)  # the variant's scenario, to reproduce the error
            write_text(vdir / "scenario.toml", tomli_w.dumps(d))
            row.update(status="error", error=o["error"])
            rows.append(row)
            continue
        r = o["result"]
        s = r["summary"]
        mc_out = []
        if "montecarlo" in r:
            mc = r["montecarlo"]
            mc_out.append(lambda _p, f, mc=mc: [write_text(f / "montecarlo.json", _json(mc, 1))])
        r["plan"].write(vdir, outputs=mc_out)
        row.update(
            status=s["status"],
            free_duration=isinstance(over.get(DURATION_KEY), dict),
            objective=s["objective"],
            objective_weights=s["objective_weights"],
            shaft_Wh=s["energy"]["shaft_Wh"],
            electrical_Wh=s["energy"]["electrical_Wh"],
            duration_s=s["duration_s"],
            min_obstacle_clearance_m=s["min_obstacle_clearance_m"],
            min_terrain_clearance_m=s["min_terrain_clearance_m"],
            max_formation_error_m=s["max_formation_error_m"],
            solve_time_s=s["solve_time_s"],
        )
        if "montecarlo" in r:
            mc = r["montecarlo"]
            row["montecarlo"] = {
                "runs": mc["runs"],
                "failed": mc["failed"],
                "share_keeping_all_constraints": mc["share_keeping_all_constraints"],
                "share_formation_error_within_tolerance": mc[
                    "share_formation_error_within_tolerance"
                ],
                "max_formation_error_m": mc["distribution"]["max_formation_error_m"],
            }
        rows.append(row)
    result = {
        "vary": [{"key": k, "values": v} for k, v in vary],
        "runs_per_variant": int(runs),
        "seed": int(seed),
        "variants": rows,
        "timing": {"wall_s": time.perf_counter() - t0},
    }
    write_text(out / "sweep.json", _json(result, 2))
    if any(k == DURATION_KEY for k, _ in vary):
        write_energy_figure(result, out)
    return result


def _json(obj: Any, indent: int) -> str:
    return json.dumps(finite_or_null(obj), indent=indent, allow_nan=False)
