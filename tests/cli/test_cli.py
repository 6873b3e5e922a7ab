"""The command line: help with examples, exit codes, one-line errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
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
