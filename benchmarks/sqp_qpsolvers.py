"""gpmform's SQP on a formation's transformed problem, one QP solver per run.

    python benchmarks/sqp_qpsolvers.py [--scenario tests/data/tiny.toml] [--budget 60]
        [--qpsol planner piqp osqp nlpsol ipqp qpoases] [--eps 1e-7]

For each configuration: one SQP solve (CasADi ``sqpmethod``) of the scenario's first
planning mesh from the planner's obstacle-aware guess, stopped by the wall budget.
``planner`` is what ``gpmform plan --solver sqp`` uses: the exact Lagrangian Hessian
without convexification and IPOPT solving each (possibly nonconvex) QP. The others are the
engine's default SQP (exact Hessian with eigenvalue clipping) with one QP solver each.
Prints SQP iterations, QP calls and the wall time in the QP solver, the NLP objective, the
largest constraint violation and whether the end point passes the dense-grid
verification, beside IPOPT on the same NLP. Note that one qpOASES QP cannot be
interrupted by the budget.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from gpmform import ocp  # noqa: E402
from gpmform.options import stage_options  # noqa: E402
from gpmform.planning import (  # noqa: E402
    _sample,
    build_model,
    first_problem,
)
from gpmform.scenario import load_scenario  # noqa: E402
from gpmform.verify import verify_samples  # noqa: E402


def qp_options(name: str, eps: float) -> dict:
    quiet = {"error_on_fail": False}
    if name == "planner":  # the planner's SQP: exact Hessian, no clipping, IPOPT per QP
        return stage_options("first", "sqp")
    if name == "piqp":
        return {
            "qpsol": "piqp",
            "qpsol_options": {"piqp": {"eps_abs": eps, "eps_rel": eps}, **quiet},
        }
    if name == "osqp":
        osqp = {"verbose": False, "eps_abs": eps, "eps_rel": eps, "max_iter": 20000, "polish": True}
        return {"qpsol": "osqp", "qpsol_options": {"osqp": osqp, **quiet}}
    if name == "nlpsol":  # IPOPT solving each QP
        inner = {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": eps}
        return {
            "qpsol": "nlpsol",
            "qpsol_options": {"nlpsol": "ipopt", "nlpsol_options": inner, **quiet},
        }
    if name == "ipqp":
        return {
            "qpsol": "ipqp",
            "qpsol_options": {"linear_solver": "mumps", "print_iter": False, **quiet},
        }
    return {}  # qpoases: gpmform's default cold QP solver


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="tests/data/tiny.toml")
    ap.add_argument("--budget", type=float, default=60.0, help="wall budget per SQP solve, s")
    ap.add_argument("--qpsol", nargs="+", default=["planner", "piqp", "osqp", "nlpsol", "ipqp"])
    ap.add_argument("--eps", type=float, default=1e-7, help="QP tolerance (PIQP, OSQP, IPOPT)")
    args = ap.parse_args()
    scn = load_scenario(args.scenario)
    model = build_model(scn)
    prob = first_problem(model)
    rows = []
    for name in ["ipopt", *args.qpsol]:
        if name == "ipopt":
            tr = ocp.Transcription(prob, "ipopt", {"tol": 1e-7, "mu_init": 1e-3})
        else:
            opts = {**qp_options(name, args.eps), "max_wall_time_s": args.budget}
            tr = ocp.Transcription(prob, "sqpmethod", opts)
        t0 = time.perf_counter()
        sol = tr.solve()
        wall = time.perf_counter() - t0
        st = tr._solver.stats()
        checks, _ = verify_samples(model, *_sample(model, scn, sol))
        failed = [c.name for c in checks if not c.passed]
        rows.append(
            (
                name,
                sol.status,
                sol.stats["iterations"],
                st.get("n_call_QP", "—"),
                st.get("t_wall_QP", float("nan")),
                wall,
                sol.stats["objective"],
                sol.stats["constraint_violation"],
                "yes" if not failed else "no: " + ", ".join(failed),
            )
        )
        print(f"... {name}: {sol.status}, {wall:.1f} s", flush=True)
    print(f"\n{scn.name}: {tr.nz} variables x {tr.n_constraints} constraints\n")
    print(
        "| solver | status | iterations | QP calls | QP s | wall s | J | max violation | verified |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.1f} | {r[5]:.1f} | {r[6]:.6g} | "
            f"{r[7]:.1e} | {r[8]} |"
        )


if __name__ == "__main__":
    main()
