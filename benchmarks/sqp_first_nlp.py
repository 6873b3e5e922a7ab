"""gpmform's SQP against IPOPT on one NLP: the first one a plan solves (the seed's, by
default), back to back in one process.

    PYTHONPATH=src python benchmarks/sqp_first_nlp.py [scenario] [--repeat N]

IPOPT and gpmform's SQP (``gpmform.ocp.sqp``) run with the planner's first presets
(``gpmform.options``; the SQP's: the exact Hessian throughout, IPOPT per QP at tolerance
1e-8 from the first IPOPT preset's barrier start, warm QPs below a violation of 0.1,
tolerances 1e-7).
Prints each pair's iterations, QP solves, solve times and their ratio, and J of both
against IPOPT at tolerance 1e-10 (the NLP's optimum to about 1e-9), with the median
ratio. The NLP only: a plan's mesh refinement and verification are not timed here
(``benchmarks/sqp_seed.py`` times whole plans).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from gpmform import ocp  # noqa: E402
from gpmform.formation import build_model  # noqa: E402
from gpmform.options import stage_options  # noqa: E402
from gpmform.planning import first_problem  # noqa: E402
from gpmform.scenario import load_scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="seed")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    model = build_model(load_scenario(args.scenario))
    first = stage_options("first", "ipopt", {})
    sqp = stage_options("first", "sqp", {})
    tight = {**first, "tol": 1e-10, "acceptable_tol": 1e-10, "acceptable_iter": 0}
    ref = ocp.solve(first_problem(model), "ipopt", tight)
    print(f"reference: IPOPT at tol 1e-10, {ref.status}, J {ref.objective:.10f}")
    ratios = []
    for _ in range(max(args.repeat, 1)):
        ip = ocp.solve(first_problem(model), "ipopt", first)
        sq = ocp.solve(first_problem(model), "sqp", sqp)
        t_ip, t_sq = ip.stats["solve_time_s"], sq.stats["solve_time_s"]
        ratios.append(t_sq / t_ip)
        print(
            f"ipopt {ip.status} {ip.stats['iterations']} its {t_ip:.2f} s "
            f"J {ip.objective:.10f} ({(ip.objective / ref.objective - 1):+.1e}) | "
            f"sqp {sq.status} {sq.stats['iterations']} its, {sq.stats['qp_solves']} QPs "
            f"{t_sq:.2f} s J {sq.objective:.10f} ({(sq.objective / ref.objective - 1):+.1e}) "
            f"| x{t_sq / t_ip:.2f}",
            flush=True,
        )
    print(
        f"SQP / IPOPT per pair: {', '.join(f'x{r:.2f}' for r in ratios)}; "
        f"median x{float(np.median(ratios)):.2f}"
    )


if __name__ == "__main__":
    main()
