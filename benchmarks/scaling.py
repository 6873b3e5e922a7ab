"""Scale study: solve time and memory against the number of followers and the mesh size.

    python benchmarks/scaling.py [--followers 5 11 23 47] [--joint-followers 5 11]
                                 [--frame heading|world] [--shape triangle|line]
                                 [--screen-rows auto|on|off] [--figure scaling.png]
                                 [--nodes 50 100 200 400 800] [--global-nodes 25 50 100]

Each case runs in a fresh Python process (``--case``), so its peak resident memory
(``ru_maxrss``) is its own. Cases:

* followers: the seed scenario with formation rows of 6, 12, 24, 48 and 96 vehicles
  (5, 11, 23, 47, 95 followers; or ``--shape line``, abreast), spacing 2 m so that every
  size fits the same gaps between the peaks, ``solver.screen_rows`` as ``--screen-rows``
  (default: the scenario's, ``"auto"``); the whole ``gpmform.plan`` (guess, mesh
  refinement, verification) for the transformed formulation, and for the joint one where
  asked (its NLP has 12 states and 4 controls per vehicle and a separation row per pair of
  vehicles per node), with the
  formation in ``--frame`` (the seed's ``heading`` by default, or ``world``).
* nodes: one NLP solve of the transformed seed problem from the obstacle-aware guess on
  a fixed multi-interval mesh (order 6 segments, the planner's grading at both ends and
  boundaries at the wind's corners) of about N nodes; and, for contrast, on one global
  Legendre-Gauss interval of N nodes (the single-interval GPM of the seed paper, whose
  collocation blocks are dense).

The growth exponent is the least-squares slope of log(time) against log(size) (of
vehicles, for the followers study); each followers row also gives its solve time over the
smallest size's of the same run. ``--figure`` draws the followers' solve times on log-log
axes with the fitted line. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROWS = {5: (1, 2, 3), 11: (1, 2, 3, 4, 2), 23: (1, 2, 3, 4, 5, 6, 3),
        47: (1, 2, 3, 4, 5, 6, 7, 8, 9, 3),
        95: (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 5)}  # fmt: skip


def case_followers(
    n_followers: int, formulation: str, frame: str, shape: str = "triangle", screen: str = ""
) -> dict:
    import tomllib

    import gpmform
    from gpmform.scenario import scenario_from_dict
    from gpmform.scenario.schema import seed_toml_text

    d = tomllib.loads(seed_toml_text())
    if shape == "line":
        d["formation"].pop("rows", None)
        d["formation"].update(shape="line", n_vehicles=n_followers + 1)
    else:
        d["formation"]["rows"] = list(ROWS[n_followers])
    if screen:
        d["solver"]["screen_rows"] = screen
    d["formation"]["frame"] = frame
    d["formation"]["spacing_m"] = 2.0
    d["formation"]["min_separation_m"] = 1.5  # below the 2 m slots (precheck demands it)
    scn = scenario_from_dict(d)
    t0 = time.perf_counter()
    p = gpmform.plan(scn, formulation=formulation)
    s = p.summary
    return {
        "status": s["status"],
        "nlp_variables": s["nlp_variables"],
        "nlp_constraints": s["nlp_constraints"],
        "iterations": s["iterations"],
        "build_s": s["build_time_s"],
        "solve_s": s["solve_time_s"],
        "wall_s": time.perf_counter() - t0,
        "objective": s["objective"],
    }


def case_nodes(n_nodes: int, kind: str) -> dict:
    from gpmform import ocp
    from gpmform.formation import build_model, build_transformed, guess_function
    from gpmform.options import stage_options
    from gpmform.planning import graded_breaks, initial_guess
    from gpmform.scenario import load_scenario

    scn = load_scenario("seed-world")
    model = build_model(scn)
    T = scn.mission.duration_s
    tg, xg, ug = initial_guess(model)
    if kind == "global":
        mesh = ocp.Mesh((0.0, 1.0), (n_nodes,))
    else:
        order = 6
        # the planner's grading, with fewer graded segments on small meshes
        grade = graded_breaks(T, T / 4, max_per_end=max(0, n_nodes // order // 8))
        breaks = [*scn.wind.breakpoints(), *grade]
        segments = max(1, n_nodes // order - len(breaks))
        mesh = ocp.Mesh.with_breaks(0.0, T, breaks, order, segments)
    prob = build_transformed(model, mesh)
    prob.phases[0].set_guess(function=guess_function(tg, xg, ug))
    t0 = time.perf_counter()
    tr = ocp.Transcription(prob, "ipopt", stage_options("first"))
    build = time.perf_counter() - t0
    sol = tr.solve()
    return {
        "status": sol.status,
        "nodes": mesh.n_nodes,
        "segments": mesh.n_segments,
        "nlp_variables": tr.nz,
        "nlp_constraints": tr.n_constraints,
        "iterations": sol.stats["iterations"],
        "build_s": build,
        "solve_s": sol.stats["solve_time_s"],
        "per_iteration_s": sol.stats["solve_time_s"] / max(1, sol.stats["iterations"]),
        "objective": sol.objective,
    }


def run_case(args: list[str], frame: str, extra: tuple[str, ...] = ()) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--frame", frame, *extra, "--case", *args],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        return {"status": "error: " + (out.stderr.strip().splitlines() or ["?"])[-1]}
    line = out.stdout.strip().splitlines()[-1]
    return json.loads(line)


def table(
    cases: list[list[str]], row, columns: int, frame: str, extra: tuple[str, ...] = ()
) -> list[tuple[list[str], dict]]:
    """Run each case, print its table row (``row(case, result)``) or its error; return
    the (case, result) pairs that ran."""
    done = []
    for case in cases:
        r = run_case(case, frame, extra)
        if "iterations" not in r:
            print(f"| {case[2]} | {case[1]} | {r['status']} |" + " |" * (columns - 3), flush=True)
            continue
        print(row(case, r), flush=True)
        done.append((case, r))
    return done


def _figure(fits: dict, path: str, title: str) -> None:
    """Solve time against vehicles on log-log axes, each formulation with its fitted line."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 4.0), layout="constrained")
    ax = fig.subplots()
    for form, (n, t, e) in fits.items():
        ax.loglog(n, t, "o", label=f"{form}: ~ N^{e:.2f}")
        c = np.polyfit(np.log(n), np.log(t), 1)
        ax.loglog(n, np.exp(np.polyval(c, np.log(n))), "-", lw=1, color="0.4")
    ax.set_xlabel("vehicles N")
    ax.set_ylabel("IPOPT solve time [s]")
    ax.set_title(f"gpmform.plan, {title}")
    ax.legend()
    fig.savefig(path, dpi=120)
    print(f"\nfigure: {path}")


def slope(x, y) -> float:
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    return float(np.polyfit(x, y, 1)[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", nargs="+")
    ap.add_argument("--followers", type=int, nargs="*", default=[5, 11, 23, 47])
    ap.add_argument("--joint-followers", type=int, nargs="*", default=[5, 11])
    ap.add_argument("--frame", choices=("heading", "world"), default="heading")
    ap.add_argument("--shape", choices=("triangle", "line"), default="triangle")
    ap.add_argument("--screen-rows", choices=("auto", "on", "off"), default="")
    ap.add_argument("--figure", help="write the followers' log-log figure here (PNG)")
    ap.add_argument("--nodes", type=int, nargs="*", default=[50, 100, 200, 400, 800])
    ap.add_argument("--global-nodes", type=int, nargs="*", default=[25, 50, 100])
    args = ap.parse_args(argv)
    if args.case:
        kind, size, form = args.case[0], int(args.case[1]), args.case[2]
        if kind == "followers":
            res = case_followers(size, form, args.frame, args.shape, args.screen_rows)
        else:
            res = case_nodes(size, form)
        res["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print(json.dumps(res))
        return 0

    print(
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}"
    )

    extra = ("--shape", args.shape) + (
        ("--screen-rows", args.screen_rows) if args.screen_rows else ()
    )
    first: dict[str, float] = {}

    def section(title: str, columns: str, groups, kind: str, row) -> dict[str, list]:
        """One table: a header, then the rows of every (label, sizes) group that ran."""
        print(f"\n### {title}\n")
        print(f"| {columns} |")
        print("|---" * (columns.count("|") + 1) + "|")
        return {
            label: table([[kind, str(n), label] for n in sizes], row, 11, args.frame, extra)
            for label, sizes in groups
        }

    def ratio(c, r) -> float:  # solve time over the smallest size's in this run
        return r["solve_s"] / first.setdefault(c[2], r["solve_s"])

    screen = args.screen_rows or "the scenario's"
    done = section(
        f"Followers (whole `gpmform.plan`, {args.shape}, spacing 2 m, frame {args.frame}, "
        f"screen_rows {screen})",
        "formulation | followers | status | NLP vars x cons | iterations | build s | "
        "solve s | / first | solve s / iteration | peak RSS MB | J",
        (("transformed", args.followers), ("joint", args.joint_followers)),
        "followers",
        lambda c, r: (
            f"| {c[2]} | {c[1]} | {r['status']} | {r['nlp_variables']} x "
            f"{r['nlp_constraints']} | {r['iterations']} | {r['build_s']:.2f} | "
            f"{r['solve_s']:.2f} | {ratio(c, r):.2f} | "
            f"{r['solve_s'] / max(1, r['iterations']):.4f} | "
            f"{r['max_rss_mb']:.0f} | {r['objective']:.1f} |"
        ),
    )
    fits = {}
    for form, rows in done.items():
        if len(rows) >= 2:
            vehicles = [int(c[1]) + 1 for c, _ in rows]
            e = slope(vehicles, [r["solve_s"] for _, r in rows])
            fits[form] = (vehicles, [r["solve_s"] for _, r in rows], e)
            print(f"\n{form}: solve time ~ vehicles^{e:.2f}")
    if args.figure and fits:
        _figure(fits, args.figure, f"{args.frame} frame, {args.shape}")
    done = section(
        "Mesh size (one NLP solve of the transformed seed problem)",
        "mesh | nodes | segments | NLP vars x cons | status | iterations | build s | "
        "solve s | solve s / iteration | peak RSS MB",
        (("multi", args.nodes), ("global", args.global_nodes)),
        "nodes",
        lambda c, r: (
            f"| {c[2]} | {r['nodes']} | {r['segments']} | {r['nlp_variables']} x "
            f"{r['nlp_constraints']} | {r['status']} | {r['iterations']} | "
            f"{r['build_s']:.2f} | {r['solve_s']:.2f} | {r['per_iteration_s']:.4f} | "
            f"{r['max_rss_mb']:.0f} |"
        ),
    )
    for kind, rows in done.items():
        if len(rows) < 2:
            continue
        nodes = [r["nodes"] for _, r in rows]
        print(
            f"\n{kind}: solve time ~ nodes^{slope(nodes, [r['solve_s'] for _, r in rows]):.2f}, "
            f"time per iteration ~ nodes^"
            f"{slope(nodes, [r['per_iteration_s'] for _, r in rows]):.2f}, "
            f"build ~ nodes^{slope(nodes, [r['build_s'] for _, r in rows]):.2f}\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
