"""The independent plan-folder checker (tests/corpus/csvcheck.py) on a real plan and on
copies of it with one deliberate fault each: every fault must produce its violation line.

One plan of tests/data/tiny.toml per module (``gpmform plan`` in a subprocess, about 5 s).
"""

from __future__ import annotations

import ast
import csv
import importlib.util
import json
import math
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

HERE = Path(__file__).parent
TINY = HERE.parent / "data" / "tiny.toml"
CHECKER = HERE / "csvcheck.py"


def _load_checker():
    spec = importlib.util.spec_from_file_location("csvcheck", CHECKER)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["csvcheck"] = mod  # before exec: its dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


cc = _load_checker()


def _gpmform() -> str:
    exe = Path(sys.executable).with_name("gpmform")
    found = str(exe) if exe.exists() else shutil.which("gpmform")
    if found is None:
        pytest.skip("the gpmform command is not installed")
    return found


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("csvcheck") / "tiny"
    cmd = [_gpmform(), "plan", str(TINY), "--out", str(out), "--no-figures", "--no-report", "-q"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    return out


# ---------------------------------------------------------------------- CSV editing
def _read(folder: Path) -> tuple[list[str], list[list[str]]]:
    with open(folder / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _broken(
    plan_dir: Path, tmp_path: Path, edit: Callable[[dict[str, list[list[str]]], dict], None]
) -> Path:
    """A copy of the plan folder whose trajectory.csv ``edit(blocks, col)`` changed in place
    (blocks: vehicle -> its rows as strings; col: column name -> index)."""
    out = tmp_path / "broken"
    shutil.copytree(plan_dir, out)
    header, rows = _read(out)
    blocks: dict[str, list[list[str]]] = {}
    for r in rows:
        blocks.setdefault(r[0], []).append(r)
    edit(blocks, {c: i for i, c in enumerate(header)})
    with open(out / "trajectory.csv", "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\r\n")
        w.writerow(header)
        for b in blocks.values():
            w.writerows(b)
    return out


def _get(row: list[str], col: dict, name: str) -> float:
    return float(row[col[name]])


def _set(row: list[str], col: dict, name: str, v: float) -> None:
    row[col[name]] = f"{v:.10g}"


def _kinds(lines: list[str]) -> set[str]:
    return {line.split(":", 1)[0] for line in lines}


def _only(lines: list[str], prefix: str) -> list[str]:
    return [line for line in lines if line.startswith(prefix)]


# ---------------------------------------------------------------------- the clean plan
def test_the_tiny_plan_passes(plan_dir):
    assert json.loads((plan_dir / "summary.json").read_text())["status"] == "verified"
    assert cc.check_plan_folder(plan_dir) == []


def test_the_cli_exits_0_on_a_good_folder_and_1_on_a_bad_one(plan_dir, tmp_path):
    def edit(blocks, col):
        _set(blocks["leader"][600], col, "z", 9.0)

    bad = _broken(plan_dir, tmp_path, edit)
    good = subprocess.run([sys.executable, str(CHECKER), str(plan_dir)], capture_output=True)
    assert good.returncode == 0, good.stdout
    assert good.stdout.decode().strip() == f"{plan_dir}: ok"
    run = subprocess.run(
        [sys.executable, str(CHECKER), str(plan_dir), str(bad)], capture_output=True, text=True
    )
    assert run.returncode == 1
    assert f"{bad}: ceiling: leader: z = 9 m" in run.stdout


def test_the_checker_does_not_import_gpmform(plan_dir):
    """The hard rule: only the standard library and NumPy, read from the source and
    observed in a fresh interpreter."""
    tree = ast.parse(CHECKER.read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "relative import"
            roots.add(node.module.split(".")[0])
    assert roots <= set(sys.stdlib_module_names) | {"numpy"}, roots
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('csvcheck', {str(CHECKER)!r})\n"
        "m = importlib.util.module_from_spec(spec); sys.modules['csvcheck'] = m\n"
        "spec.loader.exec_module(m)\n"
        f"assert m.check_plan_folder({str(plan_dir)!r}) == []\n"
        "print(sorted(k for k in sys.modules if k.split('.')[0] in ('gpmform', 'casadi')))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"


def test_the_keepout_radius_is_the_documented_ellipse_bound(plan_dir):
    """tiny: one peak (80, 4), h = 25 m, sigma = 12 m, ceiling 8 m, base A = 0.2 m: B =
    A sqrt(5^2 + eps^2), R = sigma sqrt(ln(h / (h_c - B))) (no neighbour adds to it)."""
    import tomllib

    scn = tomllib.loads((plan_dir / "scenario.toml").read_text())
    (ko,) = cc.keepouts(scn)
    bound = 0.2 * math.sqrt(25.0 + 1e-6)
    r_ell = 12.0 * math.sqrt(math.log(25.0 / (8.0 - bound)))
    assert (ko.x_m, ko.y_m, ko.peak_index) == (80.0, 4.0, 0)
    # the sampled surface adds at most one radial step of the polar grid to R_ell
    assert r_ell <= ko.radius_m <= r_ell + max(3 * r_ell, r_ell + 36.0) / 239 + 1e-9


# ---------------------------------------------------------------------- broken copies
def test_a_speed_beyond_the_limit_at_one_sample(plan_dir, tmp_path):
    def edit(blocks, col):
        _set(blocks["leader"][400], col, "vx", 5.5)  # limits.velocity_mps = 5 (default)

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    (speed,) = _only(lines, "speed:")
    assert speed.startswith("speed: leader: |vx| = 5.5 m/s > limits.velocity_mps = 5")
    assert "at t = 20.000 s (1 of 1201 samples)" in speed
    # the velocity no longer matches the position's central difference there
    assert _kinds(lines) == {"speed", "finite-difference"}
    (fd,) = _only(lines, "finite-difference:")
    assert fd.startswith("finite-difference: leader: central difference dx/dt")
    assert "vs vx = 5.5" in fd


def test_a_follower_moved_into_the_keepout_margin(plan_dir, tmp_path):
    """follower2 at one sample put 1 m outside the cylinder (R_s = 2 m), high enough above
    the peak's flank for the terrain clearance and below the ceiling."""
    r_ell = 12.0 * math.sqrt(math.log(25.0 / (8.0 - 0.2 * math.sqrt(25.0 + 1e-6))))

    def edit(blocks, col):
        rows = blocks["follower2"]
        k = min(
            range(len(rows)),
            key=lambda j: math.hypot(_get(rows[j], col, "x") - 80, _get(rows[j], col, "y") - 4),
        )
        x, y = _get(rows[k], col, "x"), _get(rows[k], col, "y")
        d = math.hypot(x - 80.0, y - 4.0)
        f = (r_ell + 1.0) / d  # radially inward, to 1 m outside the (lower bound of) R
        _set(rows[k], col, "x", 80.0 + (x - 80.0) * f)
        _set(rows[k], col, "y", 4.0 + (y - 4.0) * f)
        _set(rows[k], col, "z", 7.6)  # terrain <= 25 exp(-(14.5/12)^2) + 1.0 = 6.8 m

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    (keep,) = _only(lines, "keepout:")
    assert keep.startswith("keepout: follower2: ")
    assert "from keep-out terrain.peaks[0]" in keep
    assert "< limits.safety_distance_m = 2" in keep and "(1 of 1201 samples)" in keep
    clearance = float(keep.split(": ")[2].split(" m from")[0])
    assert 0.9 <= clearance <= 1.0 + 1e-6
    assert _kinds(lines) == {"keepout", "finite-difference", "formation"}


def test_a_follower_too_close_to_another_vehicle(plan_dir, tmp_path):
    def edit(blocks, col):
        a, b = blocks["follower1"][100], blocks["follower2"][100]  # t = 5 s
        _set(a, col, "x", _get(b, col, "x") + 1.0)  # formation.min_separation_m = 3
        _set(a, col, "y", _get(b, col, "y"))
        _set(a, col, "z", _get(b, col, "z"))

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    (sep,) = _only(lines, "separation:")
    assert sep.startswith("separation: follower1-follower2: distance = 1 m < ")
    assert "formation.min_separation_m = 3" in sep and "at t = 5.000 s (1 of 1201" in sep
    assert _kinds(lines) == {"separation", "finite-difference", "formation"}


def test_a_position_jump_breaks_the_finite_difference(plan_dir, tmp_path):
    """5 cm on one sample: 0.5 m/s in the central differences on either side, a formation
    error of 0.05 m (inside its 0.1 m), nothing else."""

    def edit(blocks, col):
        row = blocks["follower1"][700]
        _set(row, col, "x", _get(row, col, "x") + 0.05)

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    assert _kinds(lines) == {"finite-difference"}, lines
    (fd,) = lines
    assert fd.startswith("finite-difference: follower1: central difference dx/dt")
    assert "(2 of 1199 samples)" in fd


def test_z_above_the_ceiling(plan_dir, tmp_path):
    def edit(blocks, col):
        _set(blocks["follower2"][300], col, "z", 8.5)  # limits.ceiling_m = 8

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    (ceil,) = _only(lines, "ceiling:")
    assert ceil.startswith("ceiling: follower2: z = 8.5 m > limits.ceiling_m = 8")
    assert "at t = 15.000 s (1 of 1201 samples)" in ceil
    assert _kinds(lines) == {"ceiling", "finite-difference", "formation"}


def test_a_follower_below_the_terrain_clearance(plan_dir, tmp_path):
    """follower1's first sample 0.3 m above the exact terrain (docs/model.md section 3,
    a..g = 1, L = 100 m, A = 0.2 m), against the 0.5 m clearance."""

    def edit(blocks, col):
        row = blocks["follower1"][0]
        xs, ys = _get(row, col, "x") / 100.0, _get(row, col, "y") / 100.0
        r = math.hypot(xs, ys)
        u = math.sin(ys + 1) + math.sin(xs) + math.cos(r) + math.cos(ys) + math.sin(r)
        peak = 25.0 * math.exp(-(((xs * 100 - 80) / 12) ** 2) - ((ys * 100 - 4) / 12) ** 2)
        _set(row, col, "z", 0.2 * abs(u) + peak + 0.3)

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    (ground,) = _only(lines, "terrain:")
    assert ground.startswith("terrain: follower1: height above the terrain = 0.3 m < ")
    assert "limits.ground_clearance_m = 0.5" in ground and "at t = 0.000 s" in ground
    assert _kinds(lines) == {"terrain", "finite-difference", "formation"}


def test_the_leader_short_of_the_goal(plan_dir, tmp_path):
    def edit(blocks, col):
        for rows in blocks.values():  # the whole formation ends 0.2 m short
            _set(rows[-1], col, "x", _get(rows[-1], col, "x") - 0.2)

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path, edit))
    goal = _only(lines, "goal:")
    assert [g.split(":")[1].strip() for g in goal] == ["leader", "follower1", "follower2"]
    assert "0.2 m from mission.goal_m [160.0, 0.0, 2.0]" in goal[0]
    assert _kinds(lines) == {"goal", "finite-difference"}


def test_yaw_beyond_its_bound_and_yaw_wrapped_by_a_turn(plan_dir, tmp_path):
    def turn(blocks, col):  # the same attitude, one full turn on: still inside the bound
        for rows in blocks.values():
            for row in rows:
                _set(row, col, "psi", _get(row, col, "psi") + 2 * math.pi)

    assert cc.check_plan_folder(_broken(plan_dir, tmp_path / "turn", turn)) == []

    def edit(blocks, col):
        _set(blocks["follower1"][500], col, "psi", math.radians(70.0))  # yaw_deg = 60

    lines = cc.check_plan_folder(_broken(plan_dir, tmp_path / "yaw", edit))
    (yaw,) = _only(lines, "yaw:")
    assert yaw.startswith("yaw: follower1: |psi| = 70 deg > limits.yaw_deg = 60")
    assert _kinds(lines) == {"yaw", "finite-difference"}


def test_an_unverified_status(plan_dir, tmp_path):
    out = tmp_path / "unverified"
    shutil.copytree(plan_dir, out)
    summary = json.loads((out / "summary.json").read_text())
    summary["status"] = "failed"
    (out / "summary.json").write_text(json.dumps(summary))
    assert cc.check_plan_folder(out) == ["status: summary.json status is 'failed', not 'verified'"]
    assert cc.check_plan_folder(out, require_verified=False) == []


def test_unknown_tolerance_keys_are_refused(plan_dir):
    with pytest.raises(ValueError, match="unknown tolerance keys"):
        cc.check_plan_folder(plan_dir, tol={"speed": 1.0})
