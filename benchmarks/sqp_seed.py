"""The seed's plans with gpmform's SQP against IPOPT, in one run.

    python benchmarks/sqp_seed.py                       # transformed and joint, both solvers
    python benchmarks/sqp_seed.py --formulations transformed
    python benchmarks/sqp_seed.py --engine gpmform      # SQP: gpmform.ocp.sqp, not sqpmethod

For each formulation the seed is planned with ``gpmform.plan(..., solver=...)`` by IPOPT
and by SQP (the planner's: CasADi's sqpmethod; ``--engine gpmform``: gpmform.ocp.sqp,
with the planner's 600 s budget); the table gives each plan's status, SQP/NLP iterations,
the solve time of the stage (the transformed plan's solve; the joint stage's solve,
after its transformed start), the seed's J and, per formulation, the time ratio
SQP / IPOPT and the relative J difference. Times are wall-clock seconds in one process.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gpmform  # noqa: E402


def stage_time(p: gpmform.Plan) -> float:
    """Solve seconds of the plan's last stage: ``summary["solve_time_s"]`` is the
    transformed plan's solve, or the joint stage's without its transformed start."""
    return p.summary["solve_time_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed-world")
    forms = ["transformed", "joint"]
    ap.add_argument("--formulations", nargs="+", default=forms, choices=forms)
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "sqp"], choices=["ipopt", "sqp"])
    ap.add_argument(
        "--engine",
        choices=["sqpmethod", "gpmform"],
        default=None,
        help="SQP engine (default: the planner's preset)",
    )
    args = ap.parse_args()
    base = gpmform.load_scenario(args.scenario)
    rows: dict[tuple[str, str], tuple[dict, float, float]] = {}
    for form in args.formulations:
        for solver in args.solvers:
            t0 = time.perf_counter()
            scn = base
            if solver == "sqp" and args.engine:
                scn = base.with_solver(options={**base.solver.options, "engine": args.engine})
            p = gpmform.plan(scn, formulation=form, solver=solver)
            wall = time.perf_counter() - t0
            rows[form, solver] = (p.summary, stage_time(p), wall)
            print(f"done {form}/{solver}: {p.summary['status']} in {wall:.1f} s", flush=True)
    print(
        f"\nmachine: {platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}\n"
    )
    print("| formulation | solver | status | solver status | its | stage solve s | wall s | J |")
    print("|---|---|---|---|---|---|---|---|")
    for (form, solver), (s, t, wall) in rows.items():
        print(
            f"| {form} | {solver} | {s['status']} | {s['solver_status']} | "
            f"{s['iterations']} | {t:.2f} | {wall:.1f} | {s['objective']:.10g} |"
        )
    for form in args.formulations:
        a, b = rows.get((form, "ipopt")), rows.get((form, "sqp"))
        if a and b:
            dj = abs(b[0]["objective"] - a[0]["objective"]) / abs(a[0]["objective"])
            print(f"\n{form}: SQP / IPOPT stage solve time {b[1] / a[1]:.1f}x, |dJ|/J {dj:.1e}")


if __name__ == "__main__":
    main()
