"""Seed scenario: transformed vs joint formulation (and IPOPT vs SQP), measured.

    python benchmarks/seed_scenario.py                 # transformed + joint with IPOPT
    python benchmarks/seed_scenario.py --solvers ipopt sqp
    python benchmarks/seed_scenario.py --joint-cold     # + the joint without the warm start

Prints a Markdown table: NLP size, iterations, build and solve time, the seed's objective
J, verification status, and the ratios joint / transformed. Times are wall-clock seconds,
a single run each (the solve of each mesh iteration is reported by gpmform itself); compare
them only within one run.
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
    ap.add_argument("--solvers", nargs="+", default=["ipopt"], choices=["ipopt", "sqp"])
    ap.add_argument("--scenario", default="seed-world")
    forms = ["transformed", "joint"]
    ap.add_argument("--formulations", nargs="+", default=forms, choices=forms)
    ap.add_argument(
        "--joint-cold",
        action="store_true",
        help="also solve the joint problem from the obstacle-aware guess (about 30 s)",
    )
    args = ap.parse_args()
    rows = []
    for solver in args.solvers:
        for form in args.formulations:
            t0 = time.perf_counter()
            p = gpmform.plan(args.scenario, formulation=form, solver=solver)
            wall = time.perf_counter() - t0
            s = p.summary
            rows.append((form, solver, s, wall))
            print(f"done {form}/{solver}: {s['status']} in {wall:.1f} s", flush=True)
    print(
        f"\nmachine: {platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}\n"
    )
    print(
        "| formulation | solver | status | NLP vars | NLP cons | nodes | mesh its | "
        "NLP its | build s | solve s | wall s | J (seed) | J dense grid |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for form, solver, s, wall in rows:
        print(
            f"| {form} | {solver} | {s['status']} | {s['nlp_variables']} | "
            f"{s['nlp_constraints']} | {s['nodes']} | {s['mesh_iterations']} | "
            f"{s['iterations']} | {s['build_time_s']:.2f} | {s['solve_time_s']:.2f} | "
            f"{wall:.1f} | {s['objective']:.6g} | {s['objective_dense_grid']:.6g} |"
        )
    by = {(f, sv): s for f, sv, s, _ in rows}
    for solver in args.solvers:
        tr, jo = by.get(("transformed", solver)), by.get(("joint", solver))
        if tr and jo:
            chain = jo["solve_time_s"] + tr["solve_time_s"]  # the joint's start is a plan
            print(
                f"\n{solver}: joint/transformed NLP variables "
                f"{jo['nlp_variables'] / tr['nlp_variables']:.1f}x; solve time of the joint "
                f"stage (warm from the transformed optimum) "
                f"{jo['solve_time_s'] / tr['solve_time_s']:.1f}x, with that start "
                f"{chain / tr['solve_time_s']:.1f}x; objective gap "
                f"(transformed - joint)/joint = "
                f"{(tr['objective'] - jo['objective']) / jo['objective'] * 100:+.3f} %"
            )
    if args.joint_cold:
        tr = by.get(("transformed", "ipopt"))
        it, t, j, status = joint_cold(args.scenario)
        ratio = f", {t / tr['solve_time_s']:.1f}x the transformed solve" if tr else ""
        print(
            f"\njoint from the obstacle-aware guess (no transformed start), IPOPT with the "
            f"planner's options: {status}, {it} iterations, {t:.2f} s{ratio}, J {j:.6g}"
        )


class _GuessAsLeader:
    """The obstacle-aware guess in the shape of a leader solution (``interpolate``)."""

    def __init__(self, t, x, u):
        from gpmform.planning import guess_function

        self.t0, self.tf = float(t[0]), float(t[-1])
        self.interpolate = guess_function(t, x, u)


def joint_cold(scenario: str) -> tuple[int, float, float, str]:
    """The joint formulation solved on its own: the planner's mesh and IPOPT options, from
    every vehicle's share of the obstacle-aware guess (what the formulation costs without
    the transformed plan as its start)."""
    from gpmform import ocp
    from gpmform.formation import build_joint, joint_guess_from_transformed
    from gpmform.options import stage_options
    from gpmform.planning import build_model, initial_guess, planning_mesh
    from gpmform.scenario import load_scenario

    scn = load_scenario(scenario)
    model = build_model(scn)
    prob = build_joint(model, planning_mesh(scn))
    leader = _GuessAsLeader(*initial_guess(model))
    prob.phases[0].set_guess(function=joint_guess_from_transformed(model, leader))
    sol = ocp.Transcription(prob, "ipopt", stage_options("first")).solve()
    return sol.stats["iterations"], sol.stats["solve_time_s"], sol.stats["objective"], sol.status


if __name__ == "__main__":
    main()
