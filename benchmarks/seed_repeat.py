"""The seed's transformed first-mesh NLP solved repeatedly: spread of the time, and IPOPT options.

    python benchmarks/seed_repeat.py [--runs 5] [--timing] [--from-optimum]
        [--ipopt mumps_pivot_order=7 mu_init=1e-2 ...]

Builds the planner's first NLP of the seed scenario (transformed, 360 nodes) once and
solves it ``--runs`` times in this process with the planner's IPOPT options, overridden by
``--ipopt KEY=VALUE`` pairs; prints each run's iterations and solve time, then the median,
minimum and maximum. ``--timing`` prints IPOPT's own timing statistics of the last run
(linear algebra, function evaluations). ``--from-optimum`` then also starts from the
optimum's primal point at ``mu_init`` 1e-3, 1e-5 and 1e-7 (how many iterations the barrier
path itself costs). The machine's speed varies: compare options within one run of this
script, not across days.
"""

from __future__ import annotations

import argparse
import os
import statistics

os.environ.setdefault("OMP_NUM_THREADS", "1")

from gpmform import ocp  # noqa: E402
from gpmform.options import stage_options  # noqa: E402
from gpmform.planning import (  # noqa: E402
    build_model,
    first_problem,
)
from gpmform.scenario import load_scenario  # noqa: E402


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--scenario", default="seed-world")
    ap.add_argument("--ipopt", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--timing", action="store_true")
    ap.add_argument("--from-optimum", action="store_true")
    args = ap.parse_args(argv)
    scn = load_scenario(args.scenario)
    model = build_model(scn)
    prob = first_problem(model)
    opts = {**stage_options("first"), **dict(_pair(p) for p in args.ipopt)}
    tr = ocp.Transcription(prob, "ipopt", opts)
    print(
        f"NLP {tr.nz} x {tr.n_constraints}, build {tr.build_time_s:.2f} s, "
        f"compiled: {tr.compiled or tr.compiled_reason}; options {opts}"
    )
    times, sol = [], None
    for i in range(args.runs):
        if args.timing and i == args.runs - 1:
            tr = ocp.Transcription(
                prob, "ipopt", {**opts, "print_level": 5, "print_timing_statistics": "yes"}
            )
        sol = tr.solve()
        times.append(sol.stats["solve_time_s"])
        print(
            f"run {i + 1}: {sol.status}, {sol.stats['iterations']} iterations, "
            f"{times[-1]:.3f} s, J {sol.stats['objective']:.6f}",
            flush=True,
        )
    print(f"median {statistics.median(times):.3f} s, min {min(times):.3f}, max {max(times):.3f}")
    if args.from_optimum and sol is not None:
        for mu in (1e-3, 1e-5, 1e-7):
            restart = {
                **opts,
                **stage_options("refined"),
                "mu_init": mu,
            }  # as the planner's restarts
            s = ocp.Transcription(prob, "ipopt", restart).solve(guess=sol)
            print(
                f"from the optimum's primal point, mu_init {mu:g}: "
                f"{s.stats['iterations']} iterations, {s.stats['solve_time_s']:.2f} s"
            )
    return 0


def _pair(text: str) -> tuple[str, object]:
    key, sep, val = text.partition("=")
    if not sep:
        raise SystemExit(f"--ipopt expects KEY=VALUE pairs (got {text!r})")
    return key, _value(val)


if __name__ == "__main__":
    raise SystemExit(main())
