"""Back-offs calibrated by Monte Carlo on the seed, checked in winds the calibration did not
use.

    python benchmarks/robust.py [--scenario seed] [--runs 100] [--seed 1] [--check-seed 1000]

Plans the scenario robustly (``gpmform.robust.robust_plan``: ``--runs`` closed-loop runs
per round from ``--seed``), then flies the nominal and the robust plan ``--runs`` times from
``--check-seed`` (other winds) and prints, for each, the share of runs keeping every
constraint with its 95 % Wilson interval, the families and bounds broken, and the
electrical energy.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from gpmform.robust import RobustSettings, robust_plan, wilson_interval  # noqa: E402
from gpmform.sim import dask_client, monte_carlo  # noqa: E402


def _row(name: str, p, mc: dict) -> None:
    ok = [r for r in mc["per_run"] if r.get("status") == "ok"]
    kept = sum(bool(r["keeps_all"]) for r in ok)
    lo, hi = wilson_interval(kept, len(ok))
    broken = {
        k: v for k, v in {**mc["share_keeping"], **mc["share_keeping_bound"]}.items() if v < 1.0
    }
    text = ", ".join(f"{k} {v:.0%}" for k, v in broken.items()) or "none"
    print(
        f"| {name} | {p.status} | {p.summary['energy']['electrical_Wh']:.3f} | {kept}/{len(ok)} "
        f"({kept / max(len(ok), 1):.0%}; {lo:.0%}-{hi:.0%}) | {text} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--check-seed", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"Machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    t0 = time.perf_counter()
    with dask_client(workers=args.workers, processes=True) as c:
        rs = RobustSettings(runs=args.runs, seed=args.seed)
        rob, nom = robust_plan(args.scenario, rs, client=c)
        r = rob.summary["robust"]
        print(f"robust: {r['status']} after {r['iterations']} re-plan(s); back-offs {r['backoff']}")
        for i, row in enumerate(r["rounds"]):
            lo, hi = row["share_interval_95"]
            print(f"  round {i}: kept {row['share_kept']:.0%} ({lo:.0%}-{hi:.0%}), "
                  f"excess at target {row['excess_at_target']}")  # fmt: skip
        print(f"\nchecked in other winds: {args.runs} runs from seed {args.check_seed}\n")
        print("| plan | status | electrical Wh | runs keeping every constraint | broken (kept) |")
        print("|---|---|---|---|---|")
        for name, p in (("nominal", nom), ("robust", rob)):
            _row(name, p, monte_carlo(p, args.runs, args.check_seed, client=c))
    print(f"\nenergy the margin costs: {r['energy_cost_Wh']:+.4f} Wh electrical; J nominal "
          f"{nom.summary['objective']:.2f}, robust {rob.summary['objective']:.2f}; "
          f"wall {time.perf_counter() - t0:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
