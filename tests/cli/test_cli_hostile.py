"""The hostile inputs of issue 17: each gives one line naming the key and exit 2 (or 130
for Ctrl-C, 1 for an unexpected error), from `scenario check` and from `plan` alike."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gpmform import cli
from gpmform.cli import main
from gpmform.scenario import seed_toml_text

SEED = seed_toml_text()


def _sub(pattern: str, line: str, text: str = SEED) -> str:
    out, n = re.subn(pattern, line, text, count=1, flags=re.M)
    assert n == 1, pattern
    return out


_RANDOM = r"^random = .*$"
CASES = {
    "v_max 1e308": (_sub(_RANDOM, "random = { v_max_mps = 1e308 }"), "wind.random.v_max_mps"),
    "f_max 1e308": (
        _sub(_RANDOM, "random = { v_max_mps = 4.1, f_max_hz = 1e308 }"),
        "wind.random.f_max_hz",
    ),
    "n_modes 2**63-1": (
        _sub(_RANDOM, "random = { v_max_mps = 4.1, n_modes = 9223372036854775807 }"),
        "wind.random.n_modes",
    ),
    "n_modes 1e9": (
        _sub(_RANDOM, "random = { v_max_mps = 4.1, n_modes = 1000000000 }"),
        "wind.random.n_modes",
    ),
    "n_modes 5000": (
        _sub(_RANDOM, "random = { v_max_mps = 4.1, n_modes = 5000 }"),
        "wind.random.n_modes = 5000 is above the limit of 1000",
    ),
    "inline tables 3000 deep": ("name = " + "{a = " * 3000 + "1" + "}" * 3000, "nested 3000 deep"),
    "arrays 3000 deep": ("name = " + "[" * 3000 + "1" + "]" * 3000, "nested 3000 deep"),
    "dotted header 100000 deep": ("[" + ".".join(["a"] * 100_000) + "]\nx = 1\n", "nested"),
    "max_iter -5": (
        SEED.replace("[solver]\n", "[solver]\noptions = { max_iter = -5 }\n"),
        "solver.options.max_iter",
    ),
    "unknown IPOPT option": (
        SEED.replace("[solver]\n", "[solver]\noptions = { max_iterz = 5 }\n"),
        "solver.options.max_iterz: No such IPOPT option",
    ),
    "100000 peaks": (
        SEED.replace(
            "peaks = [\n",
            "peaks = [\n"
            + "{ x_m = 5e3, y_m = 5e3, height_m = 5.0, sigma_x_m = 1.0, sigma_y_m = 1.0 },\n"
            * 100_000,
        ),
        "bytes, above the limit",
    ),
    "150 peaks": (
        SEED.replace(
            "peaks = [\n",
            "peaks = [\n"
            + "{ x_m = 5e3, y_m = 5e3, height_m = 5.0, sigma_x_m = 1.0, sigma_y_m = 1.0 },\n" * 145,
        ),
        "terrain.peaks has 150 entries, above the limit of 100",
    ),
    "roll limit below the start roll": (
        _sub(r"^roll_deg = .*$", "roll_deg = 30.0"),
        "mission.start_attitude_deg[0] (roll) = 60 deg is outside limits.roll_deg = 30 deg",
    ),
    "start velocity beyond Table 2": (
        _sub(r"^start_velocity_mps = .*$", "start_velocity_mps = [7.0, 0.0, 0.0]"),
        "mission.start_velocity_mps[0]",
    ),
    "start rate beyond Table 2": (
        _sub(r"^start_rates_degps = .*$", "start_rates_degps = [0.0, 200.0, 0.0]"),
        "mission.start_rates_degps[1] = 200 deg/s",
    ),
    "huge start attitude": (
        _sub(r"^start_attitude_deg = .*$", "start_attitude_deg = [1e300, 0.0, 0.0]"),
        "mission.start_attitude_deg[0]",
    ),
    "u1 below the weight": (
        _sub(r"^u1_N = .*$", "u1_N = [0.0, 4.0]"),
        "limits.u1_N: the thrust limit 4 N is not above the weight m g = 4.905 N",
    ),
    "mass 100 kg": (_sub(r"^mass_kg = .*$", "mass_kg = 100.0"), "vehicle.mass_kg = 100 kg"),
    "ceiling 1.5 m, start and goal at 1.4 m": (
        _sub(
            r"^ceiling_m = .*$",
            "ceiling_m = 1.5",
            _sub(
                r"^start_m = .*$",
                "start_m = [20.0, 20.0, 1.4]",
                _sub(r"^goal_m = .*$", "goal_m = [1200.0, 1200.0, 1.4]"),
            ),
        ),
        "limits.ceiling_m = 1.5 m: at the start there is no room",
    ),
    "samples_per_second 1e7": (
        _sub(r"^samples_per_second = .*$", "samples_per_second = 1e7"),
        "verification.samples_per_second",
    ),
    "segments 10**6": (_sub(r"^segments = .*$", "segments = 1000000"), "solver.segments"),
    "order 200": (_sub(r"^order = .*$", "order = 200"), "solver.order = 200 is above"),
    "weights as a table": (
        _sub(
            r"^weights = .*$", 'weights = { steady = 0.5, gust = "oops", ramp = 0.2, random = 0.2 }'
        ),
        "wind.weights.gust must be a finite number",
    ),
    "1e308 coordinates": (
        _sub(r"^goal_m = .*$", "goal_m = [1e308, 1200.0, 2.0]"),
        "mission.goal_m[0] = 1e+308",
    ),
    "1000-vehicle formation": (
        _sub(r"^rows = .*$", "rows = [" + ", ".join(str(i) for i in range(1, 46)) + "]"),
        "formation.rows has 1035 vehicles",
    ),
}


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("[")]  # progress lines
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("name", list(CASES))
def test_issue_case_is_refused_by_check(name, tmp_path, capsys):
    text, expected = CASES[name]
    f = tmp_path / "s.toml"
    f.write_text(text, encoding="utf-8")
    t0 = time.perf_counter()
    assert main(["scenario", "check", str(f), "-q"]) == 2
    line = _one_line(capsys)
    assert line.startswith("gpmform: error: ") and expected in line
    assert len(line) < 400
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.parametrize(
    "name", ["max_iter -5", "roll limit below the start roll", "u1 below the weight"]
)
def test_issue_case_is_refused_by_plan_before_solving(name, tmp_path, capsys):
    text, expected = CASES[name]
    f = tmp_path / "s.toml"
    f.write_text(text, encoding="utf-8")
    t0 = time.perf_counter()
    assert main(["plan", str(f), "--out", str(tmp_path / "out"), "-q"]) == 2
    assert expected in _one_line(capsys)
    assert time.perf_counter() - t0 < 10.0  # refused before any solve
    assert not (tmp_path / "out").exists()


def test_out_is_checked_before_solving(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    t0 = time.perf_counter()
    assert main(["plan", "--out", str(blocker / "sub"), "-q"]) == 2
    assert "--out" in _one_line(capsys)
    assert time.perf_counter() - t0 < 5.0


def test_truncated_summary_is_refused_by_simulate_report_animate(tmp_path, capsys):
    d = tmp_path / "plan"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"status": "verified", "x": 1})[:12])
    for argv in (
        ["simulate", str(d), "--runs", "1"],
        ["report", str(d)],
        ["animate", str(d), "--out", str(tmp_path / "a.gif")],
    ):
        assert main(argv) == 2, argv
        assert "summary.json" in _one_line(capsys)


def test_ctrl_c_inside_a_command_is_one_line_and_130(monkeypatch, capsys):
    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_cmd_scenario_check", interrupted)
    assert main(["scenario", "check", "seed"]) == 130
    assert _one_line(capsys) == "gpmform: error: interrupted"


def test_an_import_stopped_by_ctrl_c_is_an_interrupt(monkeypatch, capsys):
    def import_stopped(*args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("numpy failed to import") from None

    monkeypatch.setattr(cli, "_cmd_scenario_check", import_stopped)
    assert main(["scenario", "check", "seed"]) == 130


def test_an_unexpected_error_is_one_line_exit_1_and_v_shows_the_traceback(monkeypatch, capsys):
    def bug(*args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli, "_cmd_scenario_check", bug)
    assert main(["scenario", "check", "seed"]) == 1
    line = _one_line(capsys)
    assert "ZeroDivisionError" in line and "-v" in line
    assert main(["scenario", "check", "seed", "-v"]) == 1
    assert "Traceback" in capsys.readouterr().err


def _plan_process(tmp_path, *args):
    env = dict(os.environ, PYTHONPATH=str(Path(cli.__file__).parents[1]))
    return subprocess.Popen(
        [sys.executable, "-m", "gpmform.cli", "plan", "--out", str(tmp_path / "o"), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _assert_interrupted(p, err):
    # 130, or the interpreter itself ends by SIGINT after gpmform's line (CPython does so
    # when the interrupt passed through code run by exec during an import); a shell
    # reports both as 130
    assert p.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "gpmform: error: interrupted"


def test_sigint_during_the_imports_prints_one_line_and_exits_130(tmp_path):
    p = _plan_process(tmp_path, "-q")
    time.sleep(0.6)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    _assert_interrupted(p, err)
    assert err.strip() == "gpmform: error: interrupted"


def test_sigint_during_a_solve_prints_one_line_and_exits_130(tmp_path):
    # the joint stage runs for tens of seconds after its progress line, so the signal lands
    # inside a solve however fast the machine is
    p = _plan_process(tmp_path, "--formulation", "joint")
    lines = []
    for line in p.stderr:
        lines.append(line)
        if "solving joint problem" in line:
            break
    p.send_signal(signal.SIGINT)
    _, rest = p.communicate(timeout=60)
    _assert_interrupted(p, "".join(lines) + rest)
    assert rest.strip() == "gpmform: error: interrupted"
