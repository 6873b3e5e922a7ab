"""The command line: help with examples, exit codes, one-line errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gpmform.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


@pytest.mark.parametrize(
    "cmd", [[], ["plan"], ["scenario"], ["scenario", "check"], ["scenario", "show"]]
)
def test_help_has_examples(cmd):
    r = run(*cmd, "--help")
    assert r.returncode == 0
    assert "example" in r.stdout


def test_scenario_show_is_a_valid_scenario(tmp_path):
    r = run("scenario", "show", "seed")
    assert r.returncode == 0
    f = tmp_path / "mine.toml"
    f.write_text(r.stdout)
    r = run("scenario", "check", str(f))
    assert r.returncode == 0, r.stderr
    assert "valid scenario 'seed'" in r.stdout


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[mission]\nduration_s = -3\n", "mission.duration_s must be > 0"),
        ("[mision]\n", "mision is not a known section"),
        (
            "[wind]\nweights = {steady = 0.7, gust = 0.7}\nsteady = {speed_mps = 1}\n"
            "gust = {v_max_mps = 1, t_start_s = 1, duration_s = 1}\n",
            "wind.weights",
        ),
        ("[mission\n", "not valid TOML"),
    ],
)
def test_bad_scenario_exit_2_one_line(tmp_path, text, needle):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    for cmd in (["scenario", "check", str(f)], ["plan", str(f), "--out", str(tmp_path / "o")]):
        r = run(*cmd)
        assert r.returncode == 2
        assert needle in r.stderr
        assert "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "summary.json").exists()


def test_start_inside_obstacle_exit_2(tmp_path):
    f = tmp_path / "inside.toml"
    f.write_text(
        TINY.read_text().replace("start_m = [0.0, 0.0, 2.0]", "start_m = [80.0, 4.0, 2.0]")
    )
    r = run("plan", str(f), "--out", str(tmp_path / "o"), "--quiet")
    assert r.returncode == 2
    assert "mission.start_m" in r.stderr and "Traceback" not in r.stderr


def test_plan_tiny_end_to_end(tmp_path):
    out = tmp_path / "out"
    r = run("plan", str(TINY), "--out", str(out), "--no-figures")
    summary = json.loads((out / "summary.json").read_text())
    assert r.returncode == (0 if summary["status"] == "verified" else 1)
    assert summary["status"] == "verified"
    assert "verified" in r.stdout
    assert "mesh 0" in r.stderr  # progress display
    # by default the scenario as given and the report are written beside the plan
    assert (out / "scenario.toml").read_text() == TINY.read_text()
    assert (out / "report.html").is_file()
    assert not list(out.glob("*.png"))  # --no-figures
    # planning into it again replaces the folder whole, and says so for a closed-loop study
    (out / "montecarlo.json").write_text("{}")
    again = run("plan", str(TINY), "--out", str(out), "--no-figures", "--no-report")
    assert again.returncode == 0 and not (out / "montecarlo.json").exists()
    assert "montecarlo.json belonged to the plan this one replaces" in again.stderr


def _tiny_with(tmp_path: Path, **solver) -> Path:
    """tests/data/tiny.toml with some [solver] keys replaced or added."""
    import tomllib

    import tomli_w

    d = tomllib.loads(TINY.read_text())
    d["solver"].update(solver)
    f = tmp_path / "tiny-variant.toml"
    f.write_bytes(tomli_w.dumps(d).encode())
    return f


def test_an_unverified_plan_names_the_scenario_key_to_change(tmp_path):
    """An order-3 tiny plan without refinement is unverified (exit 1): what stopped it is
    said with the scenario key (solver.max_mesh_iterations), not the engine's Python name
    (RefineOptions.max_iterations, which its warning named)."""
    f = _tiny_with(tmp_path, order=3, segments=16, max_mesh_iterations=0)
    r = run("plan", str(f), "--out", str(tmp_path / "o"), "--no-figures", "--no-report")
    assert r.returncode == 1, r.stderr
    assert "unverified" in r.stdout
    assert "refinement stopped at solver.max_mesh_iterations = 0" in r.stdout
    assert "RefineOptions" not in r.stdout + r.stderr


def test_the_wall_clock_budget_is_one_line_naming_the_key(tmp_path):
    """A budget far below the first mesh's solve (390 nodes): exit 1, the plan failed,
    and one line names solver.max_wall_s and its value."""
    f = _tiny_with(tmp_path, segments=60, max_wall_s=0.01)
    out = tmp_path / "o"
    r = run("plan", str(f), "--out", str(out), "--no-figures", "--no-report")
    assert r.returncode == 1, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["refinement_stopped_by"] == "wall-clock budget"
    named = [ln for ln in r.stdout.splitlines() if "solver.max_wall_s" in ln]
    assert named == [
        "  the plan's wall-clock budget solver.max_wall_s = 0.01 s ran out; raise "
        "solver.max_wall_s or leave it out"
    ]


def test_sqp_iterations_are_shown_with_verbose(tmp_path):
    """`plan -v` shows the SQP's line per iteration (the engine's log records); the
    default output does not (they only feed the heartbeat)."""
    f = _tiny_with(tmp_path, order=4, segments=3, max_mesh_iterations=0)
    r = run("plan", str(f), "--out", str(tmp_path / "o"), "--solver", "sqp", "--no-figures",
            "--no-report", "-v")  # fmt: skip
    iterations = [ln for ln in r.stderr.splitlines() if "] sqp " in ln]
    assert iterations and "sqp 0: NLP objective" in iterations[0], r.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(iterations) == summary["iterations"] + 1


def test_a_long_solve_prints_a_heartbeat(capsys):
    """While the plan runs, a line every interval without another one says the solve
    goes on, with the latest hidden detail (an SQP iteration without -v); the engine's
    records reach the lines only while listening, and the logger is left as it was."""
    import logging

    from gpmform.cli import _Progress

    logger = logging.getLogger("gpmform.ocp.sqp")
    progress = _Progress(quiet=False, verbose=False, interval=0.2)
    with progress.listening():
        progress("solving transformed problem with sqp (92 nodes)")
        logger.info("sqp %d: NLP objective %.3g", 7, 1.0)
        time.sleep(0.7)
    logger.info("sqp 8: not shown, nor remembered")
    err = capsys.readouterr().err.splitlines()
    assert "solving transformed problem" in err[0]
    beats = [ln for ln in err if "still solving" in ln]
    assert beats and all(ln.endswith("s since the last line") for ln in beats[1:]), err
    assert beats[0].endswith("s since the last line; latest: sqp 7: NLP objective 1"), err
    assert not any("sqp 8" in ln for ln in err)
    assert logging.getLogger("gpmform.ocp").propagate is True
    quiet = _Progress(quiet=True, verbose=False, interval=0.05)
    with quiet.listening():
        quiet("nothing")
        time.sleep(0.2)
    assert capsys.readouterr().err == ""
