"""A larger fuzz run of ``gpmform scenario check`` than CI's (see test_fuzz.py).

    PYTHONPATH=src python tests/scenario/run_fuzz.py --cases 3000 --seed 1
    PYTHONPATH=src python tests/scenario/run_fuzz.py --cases 300 --seed 1 --texts

Prints the counts (cases, clean refusals, accepted, tracebacks or other exits, hangs) and
every case with a problem (its keys, the outcome and the file it was written to).
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from hostile import CASES, hostile_texts, problems, run_check  # noqa: E402
from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import seed as hseed  # noqa: E402


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds before a case hangs")
    ap.add_argument("--texts", action="store_true", help="only the text-level attacks")
    args = ap.parse_args()
    signal.signal(signal.SIGALRM, _alarm)
    counts = {"cases": 0, "refused": 0, "accepted": 0, "tracebacks": 0, "hangs": 0, "other": 0}
    kinds: dict[str, int] = {}
    bad_dir = Path(tempfile.mkdtemp(prefix="gpmform-fuzz-"))

    @hseed(args.seed)
    @settings(
        max_examples=args.cases,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        phases=[Phase.generate],
    )
    @given(hostile_texts() if args.texts else CASES)
    def one(case):
        i = counts["cases"]
        counts["cases"] += 1
        kinds[case.kind] = kinds.get(case.kind, 0) + 1
        f = bad_dir / f"case-{i:05d}.toml"
        f.write_text(case.text, encoding="utf-8", errors="surrogateescape")
        signal.setitimer(signal.ITIMER_REAL, args.timeout)
        try:
            outcome = run_check(f)
        except _Hang:
            counts["hangs"] += 1
            print(f"HANG {f} {case.keys}", flush=True)
            return
        except BaseException as exc:  # noqa: BLE001 - counted and shown
            counts["tracebacks"] += 1
            print(f"RAISED {f} {case.keys}: {type(exc).__name__}: {str(exc)[:200]}", flush=True)
            return
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        bad = problems(outcome, case, args.timeout)
        if bad:
            counts["other"] += 1
            print(f"PROBLEM {f} {case.keys}: {bad}", flush=True)
        else:
            f.unlink()
            counts["refused" if outcome.code == 2 else "accepted"] += 1

    one()
    print(" ".join(f"{k} {v}" for k, v in counts.items()), "| kinds:", kinds)
    return 0 if counts["cases"] == counts["refused"] + counts["accepted"] else 1


if __name__ == "__main__":
    sys.exit(main())
