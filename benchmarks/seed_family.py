"""The seed's first NLP over a family of seed variants: iteration counts, not one lucky run.

    python benchmarks/seed_family.py [--formulation transformed|joint]
        [--ipopt KEY=VALUE ...] [--variants N]

IPOPT's iteration count on one problem reacts to rounding: removing redundant rows, which
leaves the seed's optimum equal to 2e-8, can move its count by 40 %. A solver option or a
formulation change is judged here instead: the same first NLP that ``gpmform.plan`` solves
(planner mesh, obstacle-aware guess, the planner's IPOPT options, overridden by ``--ipopt``)
on eight variants of the seed (three more random-wind seeds, formation spacing 6 and 10 m,
duration 330 and 380 s), one solve each. It prints each variant's status, iterations, solve
time and J, then the totals. Compare totals from runs made close together: a shared
machine's speed drifts between hours (benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import copy
import os
import tomllib

os.environ.setdefault("OMP_NUM_THREADS", "1")

from seed_repeat import _value  # noqa: E402  (benchmarks/ is the script's directory)

from gpmform import ocp  # noqa: E402
from gpmform.formation import build_joint, joint_guess_from_transformed  # noqa: E402
from gpmform.options import stage_options  # noqa: E402
from gpmform.planning import (  # noqa: E402
    build_model,
    first_problem,
    planning_mesh,
)
from gpmform.scenario.schema import scenario_from_dict, seed_toml_text  # noqa: E402

#: (section, key, value) changes of the seed; the first is the seed itself
VARIANTS: list[tuple[str, ...]] = [
    (),
    ("wind.random", "seed", 1),
    ("wind.random", "seed", 2),
    ("wind.random", "seed", 3),
    ("formation", "spacing_m", 10.0),
    ("formation", "spacing_m", 6.0),
    ("mission", "duration_s", 330.0),
    ("mission", "duration_s", 380.0),
]


def variant(change: tuple) -> dict:
    d = tomllib.loads(seed_toml_text("seed-world"))
    if change:
        section, key, value = change
        node = d
        for part in section.split("."):
            node = node[part]
        node[key] = value
    return copy.deepcopy(d)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--formulation", choices=["transformed", "joint"], default="transformed")
    ap.add_argument("--ipopt", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--variants", type=int, default=len(VARIANTS))
    args = ap.parse_args(argv)
    extra = {k: _value(v) for k, v in (p.split("=", 1) for p in args.ipopt)}
    base = stage_options("first")
    print(f"{args.formulation}, IPOPT options {base}, overridden by {extra}")
    print("| variant | status | iterations | solve s | ms/iteration | J |")
    print("|---|---|---|---|---|---|")
    total_it, total_t = 0, 0.0
    for change in VARIANTS[: args.variants]:
        scn = scenario_from_dict(variant(change))
        model = build_model(scn)
        prob = first_problem(model)
        opts = {**base, **extra}
        if args.formulation == "joint":  # from the transformed optimum, as the planner
            leader = ocp.Transcription(prob, "ipopt", base).solve()
            prob = build_joint(model, planning_mesh(scn))
            prob.phases[0].set_guess(function=joint_guess_from_transformed(model, leader.phase()))
            opts = {**stage_options("joint", "ipopt", scn.solver.options), **extra}
        sol = ocp.Transcription(prob, "ipopt", opts).solve()
        it, t = sol.stats["iterations"], sol.stats["solve_time_s"]
        total_it, total_t = total_it + it, total_t + t
        name = "seed" if not change else f"{change[0]}.{change[1]} = {change[2]}"
        print(
            f"| {name} | {sol.status} | {it} | {t:.2f} | {1e3 * t / it:.1f} | "
            f"{sol.stats['objective']:.4f} |",
            flush=True,
        )
    print(f"| **total** | | **{total_it}** | **{total_t:.2f}** | | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
