"""The plan folder: written whole, read back as the same record, guarded against a second
writer, an interrupted writer and folders it cannot read."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gpmform.planfolder import FORMAT_VERSION, Plan, PlanFolderError, read_plan, writing
from gpmform.scenario import load_scenario

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _plan(level: float = 5.0) -> Plan:
    """A hand-made plan (no solve): the tiny formation hovering at ``level`` metres."""
    scn = load_scenario(TINY)
    t = np.linspace(0.0, 4.0, 81)
    v = 3
    states = np.zeros((v, t.size, 12))
    states[:, :, 0] = np.linspace(0.0, 8.0, t.size)
    states[:, :, 2] = level
    controls = np.full((v, t.size, 4), 0.1)
    p = Plan.from_trajectory(scn, t, states, controls)
    p.states[:, :, 0:3] -= p.offsets[:, None, :]  # every vehicle in its slot
    p.formation_error = np.zeros_like(p.formation_error)
    p.summary.update(status="unverified", objective=float(level), solver="ipopt")
    return p


def test_round_trip_is_exact(tmp_path):
    p = _plan()
    files = p.write(tmp_path / "out")
    names = {f.name for f in files}
    assert names == {"summary.json", "scenario.toml", "plan.npz", "trajectory.csv"}
    back = read_plan(tmp_path / "out")
    for k in ("t", "states", "controls", "offsets", "formation_error"):
        np.testing.assert_array_equal(getattr(back, k), getattr(p, k), err_msg=k)
    assert back.vehicle_names == p.vehicle_names
    assert back.scenario.source == p.scenario.source
    assert back.summary["objective"] == 5.0
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["format_version"] == (
        FORMAT_VERSION
    )
    # trajectory.csv: one header, one row per vehicle and sample, the same numbers
    rows = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + p.n_vehicles * p.t.size
    last = rows[-1].split(",")
    assert last[0] == p.vehicle_names[-1]
    np.testing.assert_allclose([float(x) for x in last[2:14]], p.states[-1, -1], rtol=1e-9)


def test_same_plan_same_bytes(tmp_path):
    _plan().write(tmp_path / "a")
    _plan().write(tmp_path / "b")
    for name in ("summary.json", "scenario.toml", "plan.npz", "trajectory.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_a_rewrite_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "out"
    _plan(5.0).write(out)
    (out / "montecarlo.json").write_text("{}")  # belongs to the old plan
    _plan(6.0).write(out)
    assert read_plan(out).summary["objective"] == 6.0
    assert not (out / "montecarlo.json").exists()
    # nothing beside the folder: no staging leftovers, and the lock file went with the write
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "out") == []


def test_a_folder_of_other_things_is_not_replaced(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    with pytest.raises(PlanFolderError, match="holds no plan"):
        _plan().write(d)
    assert (d / "notes.txt").read_text() == "keep me"
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(PlanFolderError, match="not a folder"):
        _plan().write(f)


_CHILD = textwrap.dedent(
    """
    import os, signal, sys, time
    sys.path.insert(0, {tests!r})
    from planfolder.test_planfolder import _plan
    from gpmform.planfolder import writing

    mode, out = sys.argv[1], sys.argv[2]
    if mode == "kill":
        def die(plan, d):
            (d / "partial.png").write_bytes(b"half")
            os.kill(os.getpid(), signal.SIGKILL)
        _plan(7.0).write(out, outputs=[die])
    else:
        with writing(out):
            print("locked", flush=True)
            time.sleep(30)
    """
)


def _child(mode: str, out: Path) -> subprocess.Popen:
    code = _CHILD.format(tests=str(Path(__file__).parents[1]))
    return subprocess.Popen(
        [sys.executable, "-c", code, mode, str(out)], stdout=subprocess.PIPE, text=True
    )


def test_a_writer_killed_midway_leaves_the_old_plan_and_is_cleaned_up(tmp_path):
    out = tmp_path / "out"
    _plan(5.0).write(out)
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    proc = _child("kill", out)
    assert proc.wait(timeout=120) == -signal.SIGKILL
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before  # untouched
    assert any(p.name.startswith(".out.staging-") for p in tmp_path.iterdir())
    _plan(6.0).write(out)  # the next writer cleans what the killed one left
    assert read_plan(out).summary["objective"] == 6.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_old_plan_moved_aside_by_a_killed_writer_is_put_back(tmp_path):
    out = tmp_path / "out"
    _plan(5.0).write(out)
    os.rename(out, tmp_path / ".out.old-x1")  # killed between the swap's two renames
    with writing(out):
        pass
    assert read_plan(out).summary["objective"] == 5.0


def test_a_second_writer_stops_at_once(tmp_path):
    out = tmp_path / "out"
    proc = _child("lock", out)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(PlanFolderError, match="another gpmform process is writing"):
            _plan().write(out)
    finally:
        proc.kill()
        proc.wait()
    _plan().write(out)  # the lock went with the process


def test_unreadable_folders_give_one_clear_error(tmp_path):
    out = tmp_path / "out"
    _plan().write(out)
    s = out / "summary.json"
    text = s.read_text()
    s.write_text(text[: len(text) // 2])  # truncated JSON
    with pytest.raises(PlanFolderError, match="summary.json is not complete JSON"):
        read_plan(out)
    s.write_text(text.replace(f'"format_version": {FORMAT_VERSION}', '"format_version": 99'))
    with pytest.raises(PlanFolderError, match="format_version 99"):
        read_plan(out)
    s.write_text(text)
    (out / "plan.npz").write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(PlanFolderError, match="not a readable plan.npz"):
        read_plan(out)
    with pytest.raises(PlanFolderError, match="is not a folder"):
        read_plan(tmp_path / "nowhere")


def test_format_1_folders_load(tmp_path):
    """Format 1: scenario.json beside plan.npz, no format_version, no names in the npz."""
    p = _plan()
    out = tmp_path / "v1"
    out.mkdir()
    summary = {**p.summary, "vehicles": p.vehicle_names}
    (out / "summary.json").write_text(json.dumps(summary))
    (out / "scenario.json").write_text(json.dumps(p.scenario.source))
    arrays = {k: v for k, v in p.arrays().items() if k in ("t", "states", "controls")}
    np.savez(out / "plan.npz", **arrays, offsets=p.offsets, formulation=np.array("transformed"))
    back = read_plan(out)
    assert back.vehicle_names == p.vehicle_names
    np.testing.assert_array_equal(back.states, p.states)
    np.testing.assert_allclose(back.formation_error, p.formation_error, atol=1e-12)
    assert np.isnan(back.rotor_speeds).all()


def test_a_plan_travels_without_its_model(tmp_path):
    import pickle

    p = _plan()
    assert p.model is not None  # built
    q = pickle.loads(pickle.dumps(p))
    assert q._model is None and q.solution is None
    assert q.scenario.source == p.scenario.source
    np.testing.assert_array_equal(q.states, p.states)
    assert q.model.names == p.model.names  # rebuilt on use


def test_power_travels_in_plan_npz_and_the_figure_needs_no_model(tmp_path, monkeypatch):
    from gpmform.energy import power_samples
    from gpmform.report import energy as report_energy

    p = _plan()
    p.details["power"] = power_samples(p.model, p.t, p.states, p.controls)
    p.write(tmp_path / "out")
    back = read_plan(tmp_path / "out")
    assert set(back.details["power"]) == set(p.details["power"])
    for k, v in p.details["power"].items():
        np.testing.assert_array_equal(back.details["power"][k], v, err_msg=k)

    def refuse(*a, **k):  # a read plan draws its power from plan.npz
        raise AssertionError("power recomputed from the model")

    monkeypatch.setattr(report_energy, "power_samples", refuse)
    report_energy.fig_power(back)
    # a damaged power array is dropped (the reader computes power again), not drawn
    data = dict(np.load(tmp_path / "out" / "plan.npz"))
    data["power_shaft"] = data["power_shaft"][:, :3]
    np.savez(tmp_path / "out" / "plan.npz", **data)
    assert "power" not in read_plan(tmp_path / "out").details


def test_the_summary_is_typed_and_round_trips_through_summary_json(tmp_path):
    from gpmform.planfolder import PlanSummary

    p = _plan()
    assert isinstance(p.summary, PlanSummary)
    p.summary["a_newer_writers_key"] = {"kept": [1, 2]}  # not a field: kept in extra
    p.write(tmp_path / "out")
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk.pop("format_version") == FORMAT_VERSION
    assert on_disk == p.summary.to_dict()  # written from it, in its order
    assert list(on_disk) == list(p.summary)
    back = read_plan(tmp_path / "out").summary
    assert isinstance(back, PlanSummary) and back == p.summary
    assert back.status == "unverified" and back.objective == 5.0
    assert back.extra == {"a_newer_writers_key": {"kept": [1, 2]}}
    # an entry a plan lacks is absent from the mapping, None as an attribute
    assert back.energy is None and "energy" not in back and back.get("energy") is None
    with pytest.raises(KeyError):
        back["energy"]
    back["stop_note"] = "x"
    assert back.stop_note == "x" and back.pop("stop_note") == "x" and back.stop_note is None
