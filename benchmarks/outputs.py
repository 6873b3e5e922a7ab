"""What `gpmform plan` writes after the solve, timed against the solve, in one run.

    python benchmarks/outputs.py [--scenario seed] [--out DIR] [--repeat 1]
        [--figure-workers 1 2]

Plans the scenario once with :func:`gpmform.plan` (its wall time and the summary's
timings are the reference), then times each output written into ``--out`` (default: a
temporary folder): the data files (``Plan.write(..., figures=False)``), the PNG figures
(``report.write_figures``) and ``report.html`` (``report.write_report``, which reads the
folder back; the part spent reading is a row of its own). Prints one row per output with
its wall time, its ratio to the plan's wall time, the CPU seconds of this process and its
worker processes (a fair measure when other jobs share the cores) and the bytes written,
then the total, with the load average at the start. ``--repeat N`` writes each output N times and
reports the median (the first write also pays for imports; the median of 3 does not).
``--figure-workers 1 2`` times the figures once per worker count instead of once with the
default (``report.figures.default_workers``), to see whether drawing in parallel pays.

Each output is one entry of :data:`OUTPUTS`: a name and a callable ``(plan, out) ->
list of files``, so a new writer is timed by adding one line.
"""

from __future__ import annotations

import argparse
import functools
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
    return list(plan.write(out))


def _figures(plan: Any, out: Path, **options: Any) -> list[Path]:
    from gpmform.report import write_figures

    return list(write_figures(plan, out, **options))


def _report(plan: Any, out: Path) -> list[Path]:
    from gpmform.report import write_report

    return [write_report(plan, out / "report.html")]


#: (name, writer) in the order `gpmform plan` writes them (each from the plan in memory).
OUTPUTS: list[tuple[str, Callable[[Any, Path], list[Path]]]] = [
    ("data files (Plan.write)", _data_files),
    ("PNG figures (write_figures)", _figures),
    ("report.html (write_report)", _report),
]


def _whole(plan: Any, out: Path) -> list[Path]:
    """What `gpmform plan` does after the solve: the folder with every output, the figures
    drawn in worker processes while the data files and report.html are written."""
    from gpmform.report import plan_outputs

    return list(plan.write(out / "folder", outputs=plan_outputs()))


def _read_back(plan: Any, out: Path) -> list[Path]:
    from gpmform import read_plan

    read_plan(out)
    return []


#: Parts of an output above, timed on their own (not added to the total).
PARTS: list[tuple[str, Callable[[Any, Path], list[Path]]]] = [
    ("reading the folder back (read_plan; not part of gpmform plan)", _read_back),
]


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (figure workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _timed(write: Callable[[Any, Path], list[Path]], plan: Any, out: Path, repeat: int):
    """Median wall and CPU seconds of ``repeat`` calls, and the files of the last."""
    walls, cpus, files = [], [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), _cpu_s()
        files = write(plan, out)
        walls.append(time.perf_counter() - t0)
        cpus.append(_cpu_s() - c0)
    return statistics.median(walls), statistics.median(cpus), files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="seed-world")
    ap.add_argument("--out", help="folder to write into (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1, help="writes per output (median)")
    ap.add_argument("--figure-workers", type=int, nargs="+", metavar="N",
                    help="time the figures with each of these worker counts")  # fmt: skip
    args = ap.parse_args(argv)
    outputs = list(OUTPUTS)
    if args.figure_workers:
        i = next(k for k, (name, _) in enumerate(outputs) if name.startswith("PNG"))
        outputs[i : i + 1] = [
            (f"PNG figures, {n} process{'es' if n > 1 else ''}",
             functools.partial(_figures, workers=n))
            for n in args.figure_workers
        ]  # fmt: skip

    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), _cpu_s()
    plan = gpmform.plan(args.scenario)
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    s = plan.summary
    print(
        f"{args.scenario}: {s['status']}, J {s['objective']:.2f}, {s['iterations']} iterations; "
        f"plan() {wall:.2f} s (solver {s['solve_time_s']:.2f} s, build {s['build_time_s']:.2f} s)"
    )
    with tempfile.TemporaryDirectory(prefix="gpmform-outputs-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        rows = [(name, *_timed(write, plan, out, args.repeat)) for name, write in outputs]
        parts = [(name, *_timed(write, plan, out, args.repeat)) for name, write in PARTS]
        counted = [r for r in rows if not r[0].startswith("PNG figures, ")]
        print(
            f"\n{platform.machine()}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, "
            f"load average {load:.1f} at the start"
        )
        print("| output | wall s | / plan() | CPU s | MB written |")
        print("|---|---|---|---|---|")
        print(f"| plan() (guess, build, solve, verify) | {wall:.2f} | 1.00 | {cpu:.2f} | |")
        for name, dt, dc, files in rows + parts:
            size = f"{sum(f.stat().st_size for f in files) / 1e6:.2f}" if files else ""
            print(f"| {name} | {dt:.2f} | {dt / wall:.2f} | {dc:.2f} | {size} |")
        if not args.figure_workers:
            total, total_cpu = sum(r[1] for r in counted), sum(r[2] for r in counted)
            print(f"| the three, one after another | {total:.2f} | {total / wall:.2f} | "
                  f"{total_cpu:.2f} | |")  # fmt: skip
            dt, dc, files = _timed(_whole, plan, out, args.repeat)
            size = sum(f.stat().st_size for f in files) / 1e6
            print(f"| **all outputs as `gpmform plan` writes them** | {dt:.2f} | "
                  f"{dt / wall:.2f} | {dc:.2f} | {size:.2f} |")  # fmt: skip
        for name, _, _, files in rows:
            sizes = ", ".join(f"{f.name} {f.stat().st_size / 1e6:.2f} MB" for f in files)
            print(f"{name}: {sizes}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
