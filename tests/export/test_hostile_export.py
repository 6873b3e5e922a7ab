"""Hostile exports: a failing export leaves the earlier one as it was, an absurd --spacing
and a damaged plan get one line naming the option or file and exit 2."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest

from gpmform.cli import main
from gpmform.export import ExportError, export

ORIGIN = "47.397742,8.545594,488"
HAS_ROSBAGS = importlib.util.find_spec("rosbags") is not None


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _one_error_line(capsys, *names: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gpmform: error: "), err
    assert "Traceback" not in err[0] and "unexpected" not in err[0], err
    for n in names:
        assert n in err[0], err
    return err[0]


def _no_leftovers(parent: Path) -> None:
    assert not [p.name for p in parent.iterdir() if p.name.startswith(".")]


def _argv(plan, fmt: str, out: Path, *extra: str) -> list[str]:
    return ["export", str(plan.path), "--format", fmt, "--out", str(out), "-q", *extra]


@pytest.mark.parametrize("spacing", ["1e-300", "0.01", "nan", "-3", "1e6"])
def test_absurd_spacing_is_exit_2_and_keeps_the_earlier_export(
    tiny_plan, tmp_path, capsys, spacing
):
    out = tmp_path / "qgc"
    assert main(_argv(tiny_plan, "qgc", out, "--origin", ORIGIN)) == 0
    before = _snapshot(out)
    assert main(_argv(tiny_plan, "qgc", out, "--origin", ORIGIN, "--spacing", spacing)) == 2
    _one_error_line(capsys, "--spacing", "[0.1, 100000] m")
    assert _snapshot(out) == before
    _no_leftovers(tmp_path)


def test_spacing_that_gives_too_many_waypoints_names_spacing():
    from gpmform.export.qgc import MAX_WAYPOINTS, waypoint_times

    t = np.linspace(0.0, 100.0, 11)
    p = np.zeros((11, 3))
    p[:, 0] = np.linspace(0.0, 1e5, 11)  # a 100 km path
    with pytest.raises(
        ExportError, match=rf"^--spacing 0\.1 m .* above the limit of {MAX_WAYPOINTS}"
    ):
        waypoint_times(t, p, 0.1)
    assert waypoint_times(t, p, 1.0)[-1] == 10


FOLDER_FORMATS = [
    ("crazyswarm", "gpmform.export.crazyswarm", ()),
    ("qgc", "gpmform.export.qgc", ("--origin", ORIGIN)),
    ("px4", "gpmform.export.px4", ("--rate", "2")),
]


@pytest.mark.parametrize(("fmt", "module", "extra"), FOLDER_FORMATS)
def test_a_folder_export_failing_half_way_keeps_the_earlier_one(
    tiny_plan, tmp_path, monkeypatch, fmt, module, extra
):
    out = tmp_path / fmt
    assert main(_argv(tiny_plan, fmt, out, *extra)) == 0
    before = _snapshot(out)
    import importlib

    mod = importlib.import_module(module)
    real = mod.write_text
    calls = []

    def failing_second(path, text):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(path, text)

    monkeypatch.setattr(mod, "write_text", failing_second)
    with pytest.raises(OSError):
        export(tiny_plan, fmt, out, origin=ORIGIN, tolerance_m=0.01)
    assert len(calls) == 2
    assert _snapshot(out) == before
    _no_leftovers(tmp_path)


@pytest.mark.skipif(not HAS_ROSBAGS, reason="rosbag2 export needs rosbags (gpmform[export])")
def test_a_rosbag_failing_half_way_keeps_the_earlier_bag(tiny_plan, tmp_path, monkeypatch):
    import gpmform.export.rosbag as rb

    out = tmp_path / "bag"
    export(tiny_plan, "rosbag2", out, rate_hz=2)
    before = _snapshot(out)
    real, calls = rb._whole_plan, []

    def failing_second(*a):
        calls.append(a)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(*a)

    monkeypatch.setattr(rb, "_whole_plan", failing_second)
    with pytest.raises(OSError):
        export(tiny_plan, "rosbag2", out, rate_hz=2)
    assert _snapshot(out) == before
    _no_leftovers(tmp_path)
    monkeypatch.undo()
    res = export(tiny_plan, "rosbag2", out, rate_hz=3)  # and a good one replaces it
    assert sorted(p.name for p in res.files) == ["bag.mcap", "metadata.yaml"]
    assert all(p.parent == out for p in res.files) and _snapshot(out) != before
    _no_leftovers(tmp_path)


def test_a_replaced_export_lists_its_final_paths(tiny_plan, tmp_path):
    out = tmp_path / "cf"
    export(tiny_plan, "crazyswarm", out, tolerance_m=0.02)
    res = export(tiny_plan, "crazyswarm", out, tolerance_m=0.01)
    assert [p.parent for p in res.files[: tiny_plan.n_vehicles]] == [out] * tiny_plan.n_vehicles
    assert all(p.is_file() and p.is_relative_to(out) for p in res.files)
    _no_leftovers(tmp_path)


def test_an_earlier_export_moved_aside_by_a_killed_writer_comes_back(
    tiny_plan, tmp_path, monkeypatch
):
    import gpmform.export.qgc as qgc

    out = tmp_path / "qgc"
    export(tiny_plan, "qgc", out, origin=ORIGIN)
    before = _snapshot(out)
    out.rename(tmp_path / ".qgc.old-abc123")  # killed between its two renames

    def full(path, text):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(qgc, "write_text", full)
    with pytest.raises(OSError):
        export(tiny_plan, "qgc", out, origin=ORIGIN)
    assert _snapshot(out) == before
    _no_leftovers(tmp_path)


@pytest.mark.parametrize(
    ("fmt", "extra"),
    [("csv", ()), ("crazyswarm", ()), ("qgc", ("--origin", ORIGIN)), ("px4", ("--rate", "2"))]
    + ([("rosbag2", ("--rate", "2"))] if HAS_ROSBAGS else []),
)
@pytest.mark.parametrize("key", ["controls", "phase_x_points"])
def test_a_damaged_plan_is_exit_2_and_keeps_the_earlier_export(
    tiny_plan, tmp_path, capsys, fmt, extra, key
):
    bad_dir = tmp_path / "bad-plan"
    shutil.copytree(tiny_plan.path, bad_dir)
    data = dict(np.load(bad_dir / "plan.npz", allow_pickle=False))
    data[key] = np.array(data[key], copy=True)
    data[key].reshape(-1)[5 * data[key].shape[-1]] = np.inf
    np.savez(bad_dir / "plan.npz", **data)
    out = tmp_path / ("out.csv" if fmt == "csv" else fmt)
    assert main(_argv(tiny_plan, fmt, out, *extra)) == 0
    before = _snapshot(out) if out.is_dir() else out.read_bytes()
    argv = _argv(tiny_plan, fmt, out, *extra)
    argv[1] = str(bad_dir)
    assert main(argv) == 2
    _one_error_line(capsys, "plan.npz")
    assert (_snapshot(out) if out.is_dir() else out.read_bytes()) == before
    _no_leftovers(tmp_path)


def test_a_failed_plan_is_not_exported(tiny_plan, tmp_path, capsys):
    """A failed solve's folder keeps its last iterate for the report, but no exporter hands
    it to a flight stack."""
    import json

    d = tmp_path / "failed"
    shutil.copytree(tiny_plan.path, d)
    s = json.loads((d / "summary.json").read_text())
    s.update(status="failed", solver_status="Maximum_Iterations_Exceeded")
    (d / "summary.json").write_text(json.dumps(s))
    out = tmp_path / "x.csv"
    assert main(["export", str(d), "--format", "csv", "--out", str(out), "-q"]) == 2
    _one_error_line(capsys, "the solve failed", "Maximum_Iterations_Exceeded")
    assert not out.exists()
