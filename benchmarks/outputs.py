"""What `gpmform plan` writes after the solve, timed against the solve, in one run.

    python benchmarks/outputs.py [--scenario seed] [--out DIR] [--repeat 1]

Plans the scenario once with :func:`gpmform.plan` (its wall time and the summary's
timings are the reference), then times each output written into ``--out`` (default: a
temporary folder): the data files (``Plan.write(..., figures=False)``), the PNG figures
(``report.write_figures``) and ``report.html`` (``report.write_report``, which reads the
folder back). Prints one row per output with its time, its ratio to the plan's wall time
and the bytes it wrote, then the total. ``--repeat N`` writes each output N times and
reports the median (the first write also pays for imports; the median of 3 does not).

Each output is one entry of :data:`OUTPUTS`: a name and a callable ``(plan, out) ->
list of files``, so a new writer is timed by adding one line.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gpmform  # noqa: E402


def _data_files(plan: Any, out: Path) -> list[Path]:
    return list(plan.write(out, figures=False))


def _figures(plan: Any, out: Path) -> list[Path]:
    from gpmform.report import write_figures

    return list(write_figures(plan, out))


def _report(plan: Any, out: Path) -> list[Path]:
    from gpmform.report import write_report

    return [write_report(out)]


#: (name, writer) in the order `gpmform plan` writes them; each writer reads what the
#: ones before it wrote (report.html reads the data files back).
OUTPUTS: list[tuple[str, Callable[[Any, Path], list[Path]]]] = [
    ("data files (Plan.write)", _data_files),
    ("PNG figures (write_figures)", _figures),
    ("report.html (write_report)", _report),
]


def _timed(write: Callable[[Any, Path], list[Path]], plan: Any, out: Path, repeat: int):
    times, files = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        files = write(plan, out)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed")
    ap.add_argument("--out", help="folder to write into (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1, help="writes per output (median)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    plan = gpmform.plan(args.scenario)
    wall = time.perf_counter() - t0
    s = plan.summary
    print(
        f"{args.scenario}: {s['status']}, J {s['objective']:.2f}, {s['iterations']} iterations; "
        f"plan() {wall:.2f} s (solver {s['solve_time_s']:.2f} s, build {s['build_time_s']:.2f} s)"
    )
    with tempfile.TemporaryDirectory(prefix="gpmform-outputs-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        rows = []
        for name, write in OUTPUTS:
            dt, files = _timed(write, plan, out, args.repeat)
            size = sum(f.stat().st_size for f in files)
            rows.append((name, dt, size, files))
        total = sum(r[1] for r in rows)
        print(f"\n{platform.machine()}, {os.cpu_count()} cores, Python {sys.version.split()[0]}")
        print("| output | s | / plan() | MB written |")
        print("|---|---|---|---|")
        print(f"| plan() (the solve: guess, build, solve, verify) | {wall:.2f} | 1.00 | |")
        for name, dt, size, _ in rows:
            print(f"| {name} | {dt:.2f} | {dt / wall:.2f} | {size / 1e6:.2f} |")
        print(f"| all outputs | {total:.2f} | {total / wall:.2f} | |")
        for name, _, _, files in rows:
            sizes = ", ".join(f"{f.name} {f.stat().st_size / 1e6:.2f} MB" for f in files)
            print(f"{name}: {sizes}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
