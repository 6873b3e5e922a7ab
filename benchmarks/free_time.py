"""Free flight time against a fixed one: what the derivative fallback costs.

    python benchmarks/free_time.py                      # tests/data/tiny.toml
    python benchmarks/free_time.py --scenario seed --range 250 500

Plans the scenario three times in one process: fixed at the given duration with the seed's
objective, fixed with the electrical objective, and free within the range with the
electrical objective. A free final time multiplies every node function by an unknown, so
the NLP's structured derivatives (docs/architecture.md) fall back to CasADi's automatic
differentiation with ``expand``; the table shows the build and solve times, iterations,
the derivative path, the chosen duration and the energies.
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(TINY), help="a TOML path or 'seed'")
    ap.add_argument("--range", nargs=2, type=float, default=None, metavar=("MIN", "MAX"))
    args = ap.parse_args()
    text = seed_toml_text() if args.scenario == "seed" else Path(args.scenario).read_text()
    base = tomllib.loads(text)
    t_fixed = float(base.get("mission", {}).get("duration_s", 350.0))
    lo, hi = args.range or (0.5 * t_fixed, 1.5 * t_fixed)
    cases = [
        ("fixed, seed J", {"duration_s": t_fixed}, "seed"),
        ("fixed, electrical", {"duration_s": t_fixed}, "electrical"),
        ("free, electrical", {"duration_s": {"min": lo, "max": hi}}, "electrical"),
    ]
    print("| case | derivatives | build s | solve s | wall s | its | T s | J | Wh | status |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    warnings.simplefilter("ignore")
    for name, mission, objective in cases:
        d = tomllib.loads(text)
        d.setdefault("mission", {}).update(mission)
        d.setdefault("solver", {})["objective"] = objective
        scn = scenario_from_dict(d)
        tr = ocp.Transcription(first_problem(build_model(scn)), "ipopt")
        how = tr.derivatives_reason or "structured"
        t0 = time.perf_counter()
        p = plan(scn)
        wall = time.perf_counter() - t0
        s = p.summary
        print(
            f"| {name} | {how} | {s['build_time_s']:.1f} | {s['solve_time_s']:.1f} | "
            f"{wall:.1f} | {s['iterations']} | {s['duration_s']:.1f} | {s['objective']:.1f} | "
            f"{s['energy']['electrical_Wh']:.3f} | {s['status']} |"
        )


if __name__ == "__main__":
    main()
