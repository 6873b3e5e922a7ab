"""Warm re-planning on one built NLP: the seed plan re-solved as the flight goes on.

    python benchmarks/replan.py [--scenario seed] [--every 5] [--count 8] [--sigma 0.2] [--seed 1]

Plans the scenario (transformed, IPOPT), builds a :class:`gpmform.Replanner` once, then
re-plans every ``--every`` seconds of mission time: the start moves along the current
plan, and the forecast changes by a steady correction drawn from N(0, sigma^2) per
horizontal axis (``numpy.random.default_rng(--seed)``). Each re-plan is verified on the
dense grid. Prints one row per re-plan and the median solve time of the warm ones (those
that start from the previous re-plan's multipliers).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import gpmform  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed-world")
    ap.add_argument("--every", type=float, default=5.0)
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--sigma", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    base = gpmform.plan(args.scenario)
    print(
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}"
    )
    print(
        f"\nbase plan: {base.status}, solve {base.summary['solve_time_s']:.2f} s, "
        f"wall {time.perf_counter() - t0:.2f} s, {base.summary['nodes']} nodes"
    )
    t1 = time.perf_counter()
    rp = gpmform.Replanner(base)
    print(
        f"re-plan NLP built once: {rp.build_time_s:.3f} s "
        f"(Replanner() {time.perf_counter() - t1:.3f} s; NLP {rp.transcription.nz} vars x "
        f"{rp.transcription.n_constraints} cons)\n"
    )
    print(
        "| # | t_now s | wind bias m/s | status | solver status | iterations | solve s | "
        "warm multipliers | J |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    warm_times = []
    for k in range(1, args.count + 1):
        t_now = k * args.every
        bias = (float(rng.normal(0, args.sigma)), float(rng.normal(0, args.sigma)), 0.0)
        q = rp.replan(t_now, wind_bias=bias)
        s = q.summary
        warm = s["replan"]["warm_multipliers"]
        solve = q.timings["replan_solve_s"]
        if warm:
            warm_times.append(solve)
        print(
            f"| {k} | {t_now:g} | ({bias[0]:+.2f}, {bias[1]:+.2f}) | {s['status']} | "
            f"{s['solver_status']} | {s['iterations']} | {solve:.3f} | {warm} | "
            f"{s['objective']:.1f} |",
            flush=True,
        )
    if warm_times:
        print(
            f"\nmedian warm re-plan solve: {statistics.median(warm_times):.3f} s "
            f"over {len(warm_times)} re-plans"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
