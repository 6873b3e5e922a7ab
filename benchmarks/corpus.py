"""Plan a seeded corpus of random valid missions as a user would, and count what verifies.

    python benchmarks/corpus.py --count 200 --seed 1 --jobs 2 --out /tmp/corpus

Each mission (``tests/corpus/missions.py``) is written as TOML, checked with
``gpmform scenario check`` and planned with ``gpmform plan --no-figures --no-report``
in its own process (``--timeout`` seconds of wall time each); every verified plan is
re-checked from its ``trajectory.csv`` by ``tests/corpus/csvcheck.py``, which does not
import gpmform. Prints the share verified per class (frame, reconfiguration), the
failures by cause (the last line the planner printed), the plan-time distribution and
the cases above 10 x the median; ``--json FILE`` keeps every case's row.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "corpus"))

from missions import describe, mission  # noqa: E402

GPMFORM = [sys.executable, "-m", "gpmform.cli"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip() and "figure of merit" not in ln]
    return lines[-1][:300] if lines else ""


def run_case(seed: int, index: int, out: Path, timeout: float) -> dict:
    """Check and plan one mission; the row of the result table."""
    scn = mission(seed, index)
    case_dir = out / f"case-{index:04d}"
    case_dir.mkdir(parents=True, exist_ok=True)
    toml = case_dir / "scenario.toml"
    toml.write_bytes(tomli_w.dumps(scn).encode())
    row = {"index": index, **describe(scn)}
    chk = subprocess.run(
        [*GPMFORM, "scenario", "check", str(toml)], capture_output=True, text=True, env=_env()
    )
    if chk.returncode != 0:
        row.update(outcome="refused by check", message=_last_line(chk.stderr + chk.stdout))
        return row
    plan_dir = case_dir / "plan"
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            [*GPMFORM, "plan", str(toml), "--out", str(plan_dir), "--no-figures", "--no-report"],
            capture_output=True,
            text=True,
            env=_env(),
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        row.update(outcome=f"past {timeout:g} s", seconds=time.perf_counter() - t0, message="")
        return row
    row["seconds"] = time.perf_counter() - t0
    row["exit"] = p.returncode
    (case_dir / "plan.log").write_text(p.stdout + p.stderr)
    row["message"] = _last_line(p.stderr) if p.returncode else ""
    summary = plan_dir / "summary.json"
    if p.returncode == 2 or not summary.exists():
        row["outcome"] = "stopped before solving" if p.returncode == 2 else "crashed"
        row["message"] = _last_line(p.stderr + p.stdout)
        return row
    s = json.loads(summary.read_text())
    row["outcome"] = s["status"]
    row["J"] = s["objective"]
    row["iterations"] = s["iterations"]
    row["mesh_iterations"] = s["mesh_iterations"]
    failed = [c for c in s["verification"]["checks"] if not c["passed"]]
    if failed:
        row["failed_checks"] = {c["name"]: c["value"] for c in failed}
        row["message"] = row["message"] or "; ".join(
            f"{c['name']} {c['value']:.3g} {c['sense']} {c['limit']:g}" for c in failed
        )
    if s["status"] == "verified":
        try:
            from csvcheck import check_plan_folder
        except ImportError:  # the independent checker is not there
            row["csv_check"] = "skipped"
        else:
            problems = check_plan_folder(plan_dir)
            row["csv_check"] = "passed" if not problems else problems[:5]
    return row


def _share(rows: list[dict]) -> str:
    n = len(rows)
    v = sum(r["outcome"] == "verified" for r in rows)
    return f"{v}/{n} ({100.0 * v / n:.0f} %)" if n else "-"


def report(rows: list[dict]) -> None:
    classes = {
        "world": [r for r in rows if r["frame"] == "world"],
        "heading, rigid": [r for r in rows if r["frame"] == "heading" and not r["reconfiguring"]],
        "heading, scale_min < 1": [r for r in rows if r["reconfiguring"]],
        "all": rows,
    }
    print("| class | cases | verified | outcomes |")
    print("|---|---|---|---|")
    for name, rs in classes.items():
        outcomes: dict[str, int] = {}
        for r in rs:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
        text = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
        print(f"| {name} | {len(rs)} | {_share(rs)} | {text} |")
    times = sorted(r["seconds"] for r in rows if "seconds" in r)
    if times:
        med = statistics.median(times)
        q = statistics.quantiles(times, n=10) if len(times) > 1 else [times[0]] * 9
        print(
            f"\nplan time [s]: median {med:.1f}, p10 {q[0]:.1f}, p90 {q[-1]:.1f}, "
            f"max {times[-1]:.1f}; above 10 x the median: "
            f"{sum(t > 10 * med for t in times)}"
        )
    bad_csv = [r for r in rows if isinstance(r.get("csv_check"), list)]
    print(f"verified plans failing the independent CSV check: {len(bad_csv)}")
    print("\nnot verified:")
    for r in rows:
        if r["outcome"] != "verified":
            print(
                f"  case {r['index']:4d} {r['frame']:7s} {r['shape']:8s} "
                f"{'reconf ' if r['reconfiguring'] else ''}{r['solver']} {r['formulation']}"
                f"{' free-T' if r['free_time'] else ''}: {r['outcome']}: {r.get('message', '')}"
            )
    for r in bad_csv:
        print(f"  case {r['index']:4d}: CSV check: {r['csv_check']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--start", type=int, default=0, help="first case index")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1, help="cases planned at once")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall seconds per plan")
    ap.add_argument("--out", type=Path, default=Path("corpus-out"))
    ap.add_argument("--json", type=Path, help="write every case's row here")
    ap.add_argument("--only", type=int, nargs="*", help="just these case indices")
    args = ap.parse_args()
    indices = args.only or list(range(args.start, args.start + args.count))
    rows: list[dict] = []
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_case, args.seed, i, args.out, args.timeout) for i in indices]
        for fut in as_completed(futures):
            row = fut.result()
            rows.append(row)
            print(
                f"case {row['index']:4d}: {row['outcome']:22s} {row.get('seconds', 0):7.1f} s "
                f"{row['frame']} {row['shape']} {row.get('message', '')[:120]}",
                flush=True,
            )
    rows.sort(key=lambda r: r["index"])
    print(f"\n{len(rows)} cases, corpus seed {args.seed}, {args.jobs} at once\n")
    report(rows)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
