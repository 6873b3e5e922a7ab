"""The formation frame's cost, measured in one run on one machine: the seed planned
transformed with ``formation.frame = "world"``, transformed with ``"heading"``, and joint
with ``"heading"`` (warm-started from the heading transformed plan).

Prints each plan's status, J, IPOPT iterations, solve and build time, and the ratios
heading / world (transformed) and joint / transformed (heading). With ``--repeat N`` the
two transformed plans are solved N times, alternately; it prints the ratio of each
back-to-back pair with their median, and the ratio of each one's fastest solve (the
machine's speed drifts between runs).

    PYTHONPATH=src python benchmarks/formation_frame.py [scenario.toml] [--no-joint] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from gpmform.planning import plan  # noqa: E402
from gpmform.scenario import load_scenario  # noqa: E402


def _with_frame(scn, frame: str):
    return replace(scn, formation=replace(scn.formation, frame=frame))


def _row(name: str, p) -> dict:
    s = p.summary
    print(
        f"{name:24s} {s['status']:10s} J {s['objective']:12.4f}  {s['iterations']:4d} its  "
        f"solve {s['solve_time_s']:7.2f} s  build {s['build_time_s']:6.2f} s  "
        f"{s['nodes']} nodes, {s['nlp_constraints']} rows"
    )
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="seed")
    ap.add_argument("--no-joint", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="solves of each transformed plan")
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    best: dict[str, dict] = {}
    pairs: list[float] = []
    for _ in range(max(args.repeat, 1)):
        pair = {}
        for frame in ("world", "heading"):
            s = pair[frame] = _row(f"transformed / {frame}", plan(_with_frame(base, frame)))
            if frame not in best or s["solve_time_s"] < best[frame]["solve_time_s"]:
                best[frame] = s
        pairs.append(pair["heading"]["solve_time_s"] / pair["world"]["solve_time_s"])
    world, heading = best["world"], best["heading"]
    if len(pairs) > 1:  # back-to-back pairs share the machine's state of the moment
        print(
            f"heading / world per pair: {', '.join(f'x{r:.2f}' for r in pairs)}; "
            f"median x{float(np.median(pairs)):.2f}"
        )
    print(
        f"heading / world (fastest of each): solve time "
        f"x{heading['solve_time_s'] / world['solve_time_s']:.2f}, "
        f"iterations x{heading['iterations'] / world['iterations']:.2f}, "
        f"J {100 * (heading['objective'] / world['objective'] - 1):+.3f} %"
    )
    if not args.no_joint:
        joint = _row("joint / heading", plan(_with_frame(base, "heading"), formulation="joint"))
        t_joint = joint["timings_s"]["total_s"]
        t_tr = heading["timings_s"]["total_s"]
        print(
            f"joint / transformed (heading): J gap "
            f"{100 * (heading['objective'] - joint['objective']) / joint['objective']:+.3f} %, "
            f"total time x{t_joint / t_tr:.2f} (the joint includes its transformed start)"
        )


if __name__ == "__main__":
    main()
