"""The seed's plans with gpmform's SQP against IPOPT, in one run.

    python benchmarks/sqp_seed.py                       # transformed and joint, both solvers
    python benchmarks/sqp_seed.py --formulations transformed
    python benchmarks/sqp_seed.py --scenario seed --formulations transformed
    python benchmarks/sqp_seed.py --engine sqpmethod    # CasADi's SQP in every stage

For each formulation the seed is planned with ``gpmform.plan(..., solver=...)`` by IPOPT
and by SQP (the planner's presets: gpmform's SQP in every stage, the joint one damped from
its first QP; ``--engine sqpmethod``: CasADi's SQP), and by IPOPT at ``--reference-tol`` (1e-8) as
the reference J: the planner's IPOPT stops at 1e-7, where J is still a few 1e-6 above the
NLP's optimum. The table gives each plan's status, SQP/NLP iterations, the solve time of
the stage (the transformed plan's solve; the joint stage's solve, after its transformed
start), J and J's relative difference to the reference, and per formulation the time
ratio SQP / IPOPT (the planner's IPOPT). Times are wall-clock seconds in one process.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gpmform  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed-world")
    forms = ["transformed", "joint"]
    ap.add_argument("--formulations", nargs="+", default=forms, choices=forms)
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "sqp"], choices=["ipopt", "sqp"])
    ap.add_argument(
        "--reference-tol",
        type=float,
        default=1e-8,
        help="IPOPT tolerance of the reference J (0: no reference run)",
    )
    ap.add_argument(
        "--engine",
        choices=["sqpmethod", "gpmform"],
        default=None,
        help="SQP engine (default: the planner's preset)",
    )
    args = ap.parse_args()
    base = gpmform.load_scenario(args.scenario)
    runs = [(s, s) for s in args.solvers]
    if args.reference_tol > 0:
        runs.append(("reference", "ipopt"))
    rows: dict[tuple[str, str], tuple[dict, float, float]] = {}
    for form in args.formulations:
        for name, solver in runs:
            t0 = time.perf_counter()
            scn = base
            if solver == "sqp" and args.engine:
                scn = base.with_solver(options={**base.solver.options, "engine": args.engine})
            if name == "reference":
                scn = base.with_solver(options={**base.solver.options, "tol": args.reference_tol})
            p = gpmform.plan(scn, formulation=form, solver=solver)
            wall = time.perf_counter() - t0
            # summary["solve_time_s"]: the transformed plan's solve, or the joint stage's
            # without its transformed start
            rows[form, name] = (p.summary, p.summary["solve_time_s"], wall)
            print(f"done {form}/{name}: {p.summary['status']} in {wall:.1f} s", flush=True)
    print(
        f"\nmachine: {platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, load {os.getloadavg()[0]:.1f}\n"
    )
    print(
        "| formulation | solver | status | solver status | its | stage solve s | wall s | J "
        "| J / reference - 1 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (form, name), (s, t, wall) in rows.items():
        ref = rows.get((form, "reference"))
        dj = f"{s['objective'] / ref[0]['objective'] - 1:+.1e}" if ref else "-"
        label = f"ipopt, tol {args.reference_tol:g}" if name == "reference" else name
        print(
            f"| {form} | {label} | {s['status']} | {s['solver_status']} | "
            f"{s['iterations']} | {t:.2f} | {wall:.1f} | {s['objective']:.10g} | {dj} |"
        )
    for form in args.formulations:
        a, b = rows.get((form, "ipopt")), rows.get((form, "sqp"))
        if a and b:
            dj = abs(b[0]["objective"] - a[0]["objective"]) / abs(a[0]["objective"])
            print(f"\n{form}: SQP / IPOPT stage solve time {b[1] / a[1]:.1f}x, |dJ|/J {dj:.1e}")


if __name__ == "__main__":
    main()
