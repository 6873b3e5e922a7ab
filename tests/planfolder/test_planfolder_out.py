"""`gpmform plan --out` with input it refuses: nothing is left behind, and an --out that
cannot be resolved is one clear error."""

from __future__ import annotations

import re
from pathlib import Path

from gpmform.cli import main

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _bad_scenario(tmp_path: Path) -> Path:
    text = re.sub(r"(?m)^duration_s = .*$", "duration_s = -3.0", TINY.read_text(), count=1)
    assert "duration_s = -3.0" in text
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return f


def test_a_refused_scenario_leaves_no_folders_or_lock(tmp_path, capsys):
    bad = _bad_scenario(tmp_path)
    out = tmp_path / "new" / "a" / "b" / "out"
    assert main(["plan", str(bad), "--out", str(out), "--no-figures", "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "duration_s" in err[0], err
    assert not (tmp_path / "new").exists()


def test_a_refused_scenario_beside_a_folder_leaves_no_lock(tmp_path):
    bad = _bad_scenario(tmp_path)
    (tmp_path / "runs").mkdir()
    out = tmp_path / "runs" / "out"
    assert main(["plan", str(bad), "--out", str(out), "--no-figures", "--no-report"]) == 2
    assert list((tmp_path / "runs").iterdir()) == []


def test_an_out_in_a_symlink_loop_is_one_clear_error(tmp_path, capsys):
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    rc = main(["plan", str(TINY), "--out", str(tmp_path / "loop1"), "--no-figures"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0], err
