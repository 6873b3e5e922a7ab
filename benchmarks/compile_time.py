"""What compiling a scenario's per-node functions costs, and what it buys.

Takes the per-node functions of a scenario's first transcription (the dynamics, path
constraints, running cost and their per-node derivatives: what ``gpmform.ocp.compiled``
compiles), then for each optimisation level builds the library in an empty cache
(all cores, and one core) and times one evaluation of every function over all nodes,
against CasADi's interpreter in the same run.

    PYTHONPATH=src python benchmarks/compile_time.py [scenario] [--levels O0 Og O1]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import casadi as ca  # noqa: E402

from gpmform.ocp import compiled, structure  # noqa: E402
from gpmform.planning import plan  # noqa: E402


class _Captured(Exception):
    pass


def node_functions(scenario: str) -> tuple[list[ca.Function], list[int]]:
    """The functions the planner's first transcription of ``scenario`` compiles, and how
    many times each is evaluated per NLP evaluation (its nodes)."""
    got: list[ca.Function] = []
    calls: list[int] = []

    def capture(funs, n_calls=None):
        got.extend(funs)
        calls.extend(n_calls or [])
        raise _Captured

    original = structure.compile_functions
    structure.compile_functions = capture
    try:
        plan(scenario)
    except _Captured:
        pass
    finally:
        structure.compile_functions = original
    return got, calls


def eval_ms(funs: list[ca.Function], n: int, repeat: int = 5) -> float:
    """Fastest of ``repeat`` evaluations of every function mapped over ``n`` nodes [ms]."""
    rng = np.random.default_rng(0)
    calls = []
    for f in funs:
        args = [rng.uniform(0.1, 0.5, (f.size1_in(i), n)) for i in range(f.n_in())]
        calls.append((f.map(n), args))
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for fm, args in calls:
            fm(*args)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="seed")
    ap.add_argument("--levels", nargs="+", default=["O0", "Og", "O1"], help="without the dash")
    ap.add_argument("--nodes", type=int, default=354, help="nodes per evaluation")
    args = ap.parse_args()
    funs, calls = node_functions(args.scenario)
    sizes = sorted((f.n_instructions() for f in funs), reverse=True)
    print(f"{args.scenario}: {len(funs)} functions, largest {sizes[:4]} operations")
    if calls:
        build, saved = compiled.estimate(funs, calls)
        print(f"compiled.estimate: build {build:.1f} s, {saved:.1f} s saved per solve")
    interp = eval_ms(funs, args.nodes)
    print(f"interpreted: evaluation {interp:.1f} ms")
    flags = compiled.FLAGS
    all_jobs = compiled.jobs()
    print("| level | cores | build s | evaluation ms | interpreted / compiled |")
    print("|---|---|---|---|---|")
    for level in args.levels:
        compiled.FLAGS = (f"-{level}", *flags[1:])
        for n_jobs in sorted({all_jobs, 1}, reverse=True):
            compiled.jobs = lambda n_jobs=n_jobs: n_jobs
            with tempfile.TemporaryDirectory() as cache:
                os.environ["GPMFORM_CACHE_DIR"] = cache
                compiled._failed.clear()
                t0 = time.perf_counter()
                out, reason = compiled.compile_functions(funs)
                build = time.perf_counter() - t0
                if out is None:
                    print(f"| -{level} | {n_jobs} | failed: {reason} | | |")
                    continue
                ms = eval_ms(out, args.nodes)
            print(f"| -{level} | {n_jobs} | {build:.1f} | {ms:.1f} | {interp / ms:.2f} |")
    compiled.FLAGS = flags


if __name__ == "__main__":
    main()
