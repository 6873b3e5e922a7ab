"""Benchmark the worked examples under every solver; print a Markdown table.

For each example and solver, from the example's own cold guess: status, nodes of the final
mesh, NLP iterations summed over the mesh iterations, mesh iterations, build time and solve
time (totals over the mesh iterations, median of ``--repeat`` runs), the solve time over
IPOPT's in the same run, the objective (NaN for a failed solve) and its relative error to
the published value, and whether that error is within the example's tolerance.

Run: ``python benchmarks/ocp_examples.py [--repeat 3] [--solver ipopt --solver sqp]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys

from gpmform import ocp
from gpmform.examples import EXAMPLES


def run(name: str, solver: str, repeat: int) -> dict[str, object]:
    ex = EXAMPLES[name]
    builds, solves = [], []
    sol = None
    for _ in range(repeat):
        sol = ocp.solve(ex.build(), solver, refine=ex.refine)
        builds.append(sol.stats["total_build_time_s"])
        solves.append(sol.stats["total_solve_time_s"])
    assert sol is not None
    hist = sol.stats["refinement"]
    error = ex.relative_error(sol.objective)
    return {
        "example": name,
        "solver": solver,
        "status": sol.status,
        "nodes": sol.stats["nodes"],
        "nlp_iterations": sum(max(h["iterations"], 0) for h in hist),
        "mesh_iterations": len(hist),
        "build_s": statistics.median(builds),
        "solve_s": statistics.median(solves),
        "objective": sol.objective,
        "error": error,
        "within": bool(sol.success and error <= ex.tolerance),
    }


def table(rows: list[dict[str, object]]) -> str:
    head = (
        "| example | solver | status | nodes | NLP its | mesh its | build s | solve s "
        "| solve / IPOPT | objective | rel. error | within tol. |"
    )
    ipopt = {r["example"]: r["solve_s"] for r in rows if r["solver"] == "ipopt"}
    out = [head, "|" + "---|" * 12]
    for r in rows:
        ref = ipopt.get(r["example"])
        ratio = f"{r['solve_s'] / ref:.1f}" if ref else "—"
        out.append(
            f"| {r['example']} | {r['solver']} | {r['status']} | {r['nodes']} "
            f"| {r['nlp_iterations']} | {r['mesh_iterations']} | {r['build_s']:.3f} "
            f"| {r['solve_s']:.3f} | {ratio} | {r['objective']:.10g} | {r['error']:.1e} "
            f"| {'yes' if r['within'] else 'no'} |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per case (median reported)")
    ap.add_argument("--solver", action="append", choices=ocp.SOLVERS)
    ap.add_argument("--example", action="append", choices=sorted(EXAMPLES))
    args = ap.parse_args(argv)
    rows = [
        run(name, solver, args.repeat)
        for name in (args.example or list(EXAMPLES))
        for solver in (args.solver or list(ocp.SOLVERS))
    ]
    print(table(rows))
    return 0 if all(r["within"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
