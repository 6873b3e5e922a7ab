"""`gpmform sweep` refuses, before any task and without writing, what no variant could
plan: a word for an integer key, too many variants, a variant the planner's pre-solve
checks reject, a plan folder as --out."""

from __future__ import annotations

from pathlib import Path

import pytest

from gpmform.cli import main
from gpmform.sim.sweep import MAX_VARIANTS, SweepError, parse_vary

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _sweep(out: Path, *vary: str) -> int:
    args = ["sweep", str(TINY), "--out", str(out)]
    for v in vary:
        args += ["--vary", v]
    return main(args)


@pytest.mark.parametrize(
    ("vary", "message"),
    [
        (["solver.segments=abc"], "--vary solver.segments: 'abc' is not a number"),
        (["solver.refine_tol=1e-3:1e-2:100000"], "COUNT 100000 is above the limit"),
        (["solver.refine_tol=1e-3:1e-2:40", "wind.gust.v_max_mps=1:3:40"], "1600 variants"),
        (["solver.options.max_iter=abc"], "solver.options.max_iter"),
    ],
)
def test_refused_before_any_task_and_nothing_written(tmp_path, capsys, vary, message):
    out = tmp_path / "sw"
    assert _sweep(out, *vary) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_a_plan_folder_is_no_sweep_folder(tmp_path, capsys):
    out = tmp_path / "plan"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "verified"}')
    assert _sweep(out, "wind.gust.v_max_mps=1,2") == 2
    assert "is a plan folder" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


def test_the_count_limit_is_checked_before_the_values_are_made():
    with pytest.raises(SweepError, match="above the limit"):
        parse_vary(f"solver.refine_tol=0:1:{10**15}")  # linspace would need petabytes
    assert len(parse_vary(f"solver.refine_tol=0:1:{MAX_VARIANTS}")[1]) == MAX_VARIANTS


def test_an_unreachable_scheduler_leaves_no_folder(tmp_path):
    out = tmp_path / "sw"
    args = ["sweep", str(TINY), "--vary", "solver.refine_tol=1e-3,2e-3", "--out", str(out)]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:1"]) == 2  # after the 20 s connect
    assert not out.exists()
