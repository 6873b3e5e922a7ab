"""Free flight time against a fixed one, in one process.

    python benchmarks/free_time.py                      # tests/data/tiny.toml
    python benchmarks/free_time.py --scenario seed-world --range 250 500
    python benchmarks/free_time.py --before             # also the free plan as before

Plans the scenario at the fixed duration with the seed's objective and with the electrical
one, then free within the range with each objective. A free final time enters every node
function as an input (``ocp.transcription._with_globals``), so the structured derivatives
hold; the free plan starts with one solve of the ``free-time`` preset and
re-lays the mesh for the duration it chose (``planning._free_time_start``). With
``--before`` the free electrical plan is also solved without that start (the first
solve's preset on the guess duration's mesh), once with the structured derivatives and
once with CasADi's AD as before (``--timeout`` bounds each). The table gives build and
solve times, the wall time and its ratio to the fixed plan with the same objective,
iterations (the start's + the rest), the chosen duration and both energies.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time
import tomllib
import warnings
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("OMP_NUM_THREADS", "1")

from gpmform import ocp, plan  # noqa: E402
from gpmform.formation import build_model  # noqa: E402
from gpmform.planning import first_problem  # noqa: E402
from gpmform.scenario import BUILTIN_SCENARIOS, scenario_from_dict, seed_toml_text  # noqa: E402

TINY = Path(__file__).parents[1] / "tests" / "data" / "tiny.toml"


def _scenario(text: str, mission: dict, objective: str, options: dict | None = None):
    d = tomllib.loads(text)
    d.setdefault("mission", {}).update(mission)
    d.setdefault("solver", {})["objective"] = objective
    if options:
        d["solver"]["options"] = options
    return scenario_from_dict(d)


def _without_start(before: bool) -> None:
    """The free plan as it was solved before its start (in this child process only): the
    first solve's preset on the guess duration's mesh; ``before`` also with CasADi's AD."""
    import gpmform.planning as planning

    def no_start(model, prob, name, user, say, *rest):
        start = {"duration_s": float("nan"), "iterations": 0, "build_time_s": 0.0,
                 "solve_time_s": 0.0}  # fmt: skip
        solved = SimpleNamespace(success=True)  # no start solve, so none that failed
        return prob, model, start, planning.stage_options("first", name, user), solved

    planning._free_time_start = no_start
    if before:
        init = ocp.Transcription.__init__

        def with_ad(self, *a, **k):
            k.setdefault("derivatives", "casadi")
            init(self, *a, **k)

        ocp.Transcription.__init__ = with_ad


def _run(args: tuple) -> dict:
    """One plan in a child process: its summary, wall time and derivative path."""
    text, mission, objective, mode = args
    warnings.simplefilter("ignore")
    if mode != "new":
        _without_start(before=mode == "before")
    scn = _scenario(text, mission, objective)
    how = ocp.Transcription(first_problem(build_model(scn)), "ipopt").derivatives_reason
    t0 = time.perf_counter()
    p = plan(scn)
    return {"summary": p.summary, "wall": time.perf_counter() - t0, "how": how or "structured"}


def _its(summary: dict) -> str:
    """Iterations in all, with the free-time start's first: "60 + 99"."""
    start = summary.get("free_time_start", {}).get("iterations", 0)
    rest = summary["iterations"] - start
    return f"{start} + {rest}" if start else str(rest)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(TINY), help="a TOML path, 'seed' or 'seed-world'")
    ap.add_argument("--range", nargs=2, type=float, default=None, metavar=("MIN", "MAX"))
    ap.add_argument("--before", action="store_true", help="also the free plan as before")
    ap.add_argument("--timeout", type=float, default=900.0, help="bound of --before's [s]")
    args = ap.parse_args()
    builtin = args.scenario in BUILTIN_SCENARIOS
    text = seed_toml_text(args.scenario) if builtin else Path(args.scenario).read_text()
    base = tomllib.loads(text)
    t_fixed = float(base.get("mission", {}).get("duration_s", 350.0))
    lo, hi = args.range or (0.5 * t_fixed, 1.5 * t_fixed)
    free = {"duration_s": {"min": lo, "max": hi}}
    cases = [
        ("fixed, seed J", {"duration_s": t_fixed}, "seed", "new"),
        ("fixed, electrical", {"duration_s": t_fixed}, "electrical", "new"),
        ("free, seed J", free, "seed", "new"),
        ("free, electrical", free, "electrical", "new"),
    ]
    if args.before:
        cases += [
            ("free, electrical, first preset, no start", free, "electrical", "first"),
            ("free, electrical, as before: that and CasADi AD", free, "electrical", "before"),
        ]
    print(f"fixed at {t_fixed:g} s; free in [{lo:g}, {hi:g}] s")
    print(
        "| case | derivatives | build s | solve s | wall s | wall / fixed | its | T s | J | Wh "
        "| status |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    fixed_wall: dict[str, float] = {}
    ctx = mp.get_context("fork")
    for name, mission, objective, mode in cases:
        with ctx.Pool(1) as pool:  # a fresh process per case; the bounded ones can be cut
            job = pool.apply_async(_run, ((text, mission, objective, mode),))
            try:
                r = job.get(timeout=args.timeout if mode != "new" else None)
            except mp.TimeoutError:
                print(f"| {name} | | | | > {args.timeout:.0f} | | | | | | not finished |")
                continue
        s, wall = r["summary"], r["wall"]
        fixed_wall.setdefault(objective, wall)
        ratio = wall / fixed_wall[objective]
        print(
            f"| {name} | {r['how']} | {s['build_time_s']:.1f} | {s['solve_time_s']:.1f} | "
            f"{wall:.1f} | {ratio:.1f} | {_its(s)} | {s['duration_s']:.1f} | "
            f"{s['objective']:.1f} | {s['energy']['electrical_Wh']:.3f} | {s['status']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
