"""Closed-loop Monte Carlo throughput: runs per second with 1 and 2 Dask workers.

    python benchmarks/simulate_runs.py                 # tiny scenario (plans it first)
    python benchmarks/simulate_runs.py --seed-scenario # also the 350 s, 6-vehicle seed
    python benchmarks/simulate_runs.py --plan-dir out/seed --runs 100   # an existing plan

Each measurement starts a fresh distributed.LocalCluster (processes, one thread each); the
cluster start-up is outside the timed part (``monte_carlo`` is given the client).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from gpmform import read_plan as load_plan
from gpmform.planning import plan
from gpmform.sim import dask_client, monte_carlo

TINY = Path(__file__).parents[1] / "tests" / "data" / "tiny.toml"


def measure(fp, runs: int, workers: int, seed: int = 0) -> dict:
    with dask_client(workers=workers) as c:
        monte_carlo(fp, workers, seed=10_000, client=c)  # warm the workers (model build)
        t0 = time.perf_counter()
        r = monte_carlo(fp, runs, seed=seed, client=c)
        wall = time.perf_counter() - t0
    return {"workers": workers, "runs": runs, "wall_s": wall, "runs_per_s": runs / wall,
            "share_within_tol": r["share_formation_error_within_tolerance"]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--seed-scenario", action="store_true", help="also benchmark the seed")
    ap.add_argument("--plan-dir", help="benchmark this plan directory instead of planning")
    args = ap.parse_args()
    cases = []
    if args.plan_dir:
        cases.append((args.plan_dir, load_plan(args.plan_dir)))
    else:
        tmp = Path(tempfile.mkdtemp(prefix="gpmform-bench-"))
        plan(TINY).write(tmp / "tiny")
        cases.append(("tiny", load_plan(tmp / "tiny")))
        if args.seed_scenario:
            plan("seed-world").write(tmp / "seed")
            cases.append(("seed", load_plan(tmp / "seed")))
    print("| plan | workers | runs | wall [s] | runs/s |")
    print("|---|---|---|---|---|")
    for name, fp in cases:
        for w in (1, 2):
            m = measure(fp, args.runs, w)
            print(f"| {name} | {w} | {m['runs']} | {m['wall_s']:.1f} | {m['runs_per_s']:.2f} |")


if __name__ == "__main__":
    main()
