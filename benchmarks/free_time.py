"""Free flight time against a fixed one, in one process.

    python benchmarks/free_time.py                      # tests/data/tiny.toml
    python benchmarks/free_time.py --scenario seed --range 250 500
    python benchmarks/free_time.py --first-preset       # also the free plan without its start

Plans the scenario at the fixed duration with the seed's objective and with the electrical
one, then free within the range with each objective. A free final time enters every node
function as an input (``ocp.transcription._with_globals``), so the structured derivatives
hold; the free plan starts with one adaptive-barrier solve (the ``free-time`` preset) and
re-lays the mesh for the duration it chose (``planning._free_time_start``). With
``--first-preset`` the free electrical plan is also solved the way it was before that
start: the first solve's monotone barrier from mu 3e-6, on the guess duration's mesh
(``--timeout`` bounds it). The table gives build and solve times, the wall time and its
ratio to the fixed plan with the same objective, iterations (the start's included), the
chosen duration and both energies.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time
import tomllib
import warnings
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from gpmform import ocp, plan  # noqa: E402
from gpmform.formation import build_model  # noqa: E402
from gpmform.planning import first_problem  # noqa: E402
from gpmform.scenario import scenario_from_dict, seed_toml_text  # noqa: E402

TINY = Path(__file__).parents[1] / "tests" / "data" / "tiny.toml"


def _scenario(text: str, mission: dict, objective: str, options: dict | None = None):
    d = tomllib.loads(text)
    d.setdefault("mission", {}).update(mission)
    d.setdefault("solver", {})["objective"] = objective
    if options:
        d["solver"]["options"] = options
    return scenario_from_dict(d)


def _run(args: tuple) -> dict:
    """One plan (in a child process for the bounded case): its summary and wall time."""
    text, mission, objective, old_path = args
    warnings.simplefilter("ignore")
    scn = _scenario(text, mission, objective)
    if old_path:  # no free-time start: the first preset on the guess duration's mesh
        import gpmform.planning as planning

        def _no_start(model, prob, name, user, say):
            return prob, model, 0

        planning._free_time_start = _no_start
        scn = _scenario(text, mission, objective, {"mu_strategy": "monotone", "mu_init": 3e-6})
    how = ocp.Transcription(first_problem(build_model(scn)), "ipopt").derivatives_reason
    t0 = time.perf_counter()
    p = plan(scn)
    return {"summary": p.summary, "wall": time.perf_counter() - t0, "how": how or "structured"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(TINY), help="a TOML path or 'seed'")
    ap.add_argument("--range", nargs=2, type=float, default=None, metavar=("MIN", "MAX"))
    ap.add_argument(
        "--first-preset", action="store_true", help="also the free plan without its start"
    )
    ap.add_argument("--timeout", type=float, default=900.0, help="bound of --first-preset [s]")
    args = ap.parse_args()
    text = seed_toml_text() if args.scenario == "seed" else Path(args.scenario).read_text()
    base = tomllib.loads(text)
    t_fixed = float(base.get("mission", {}).get("duration_s", 350.0))
    lo, hi = args.range or (0.5 * t_fixed, 1.5 * t_fixed)
    free = {"duration_s": {"min": lo, "max": hi}}
    cases = [
        ("fixed, seed J", {"duration_s": t_fixed}, "seed", False),
        ("fixed, electrical", {"duration_s": t_fixed}, "electrical", False),
        ("free, seed J", free, "seed", False),
        ("free, electrical", free, "electrical", False),
    ]
    if args.first_preset:
        cases.append(("free, electrical, first preset, no start", free, "electrical", True))
    print(f"fixed at {t_fixed:g} s; free in [{lo:g}, {hi:g}] s")
    print(
        "| case | derivatives | build s | solve s | wall s | wall / fixed | its | T s | J | Wh "
        "| status |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    fixed_wall: dict[str, float] = {}
    ctx = mp.get_context("fork")
    for name, mission, objective, old in cases:
        with ctx.Pool(1) as pool:  # a fresh process per case; the bounded one can be cut
            job = pool.apply_async(_run, ((text, mission, objective, old),))
            try:
                r = job.get(timeout=args.timeout if old else None)
            except mp.TimeoutError:
                print(f"| {name} | | | | > {args.timeout:.0f} | | | | | | not finished |")
                continue
        s, wall = r["summary"], r["wall"]
        fixed_wall.setdefault(objective, wall)
        ratio = wall / fixed_wall[objective]
        print(
            f"| {name} | {r['how']} | {s['build_time_s']:.1f} | {s['solve_time_s']:.1f} | "
            f"{wall:.1f} | {ratio:.1f} | {s['iterations']} | {s['duration_s']:.1f} | "
            f"{s['objective']:.1f} | {s['energy']['electrical_Wh']:.3f} | {s['status']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
