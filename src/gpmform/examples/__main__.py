"""``python -m gpmform.examples NAME [--solver ipopt|sqp]``: solve one example, print JSON."""

from __future__ import annotations

import argparse
import json
import sys

from gpmform import ocp
from gpmform.examples import EXAMPLES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gpmform.examples",
        description="Solve a worked optimal-control example and print one JSON line.",
        epilog="example: python -m gpmform.examples brachistochrone --solver sqp",
    )
    ap.add_argument("name", choices=sorted(EXAMPLES))
    ap.add_argument("--solver", choices=ocp.SOLVERS, default="ipopt")
    args = ap.parse_args(argv)
    ex = EXAMPLES[args.name]
    try:
        sol = ocp.solve(ex.build(), args.solver, refine=ex.refine)
    except (ocp.ProblemError, ocp.SolverError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    st = sol.stats
    print(
        json.dumps(
            {
                "example": args.name,
                "solver": args.solver,
                "objective": sol.objective if sol.success else None,
                "last_objective": sol.stats.get("last_objective"),
                "reference_objective": ex.objective,
                "relative_error": ex.relative_error(sol.objective) if sol.success else None,
                "tolerance": ex.tolerance,
                "final_time": sol.final_time,
                "nodes": st["nodes"],
                "iterations": sum(h["iterations"] for h in st["refinement"]),
                "mesh_iterations": len(st["refinement"]),
                "solve_time_s": round(st["total_solve_time_s"], 4),
                "build_time_s": round(st["total_build_time_s"], 4),
                "status": sol.status,
            }
        )
    )
    return 0 if sol.success else 1


if __name__ == "__main__":
    sys.exit(main())
