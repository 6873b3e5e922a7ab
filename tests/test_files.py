"""Output files are written whole or not at all, with ordinary permissions."""

from __future__ import annotations

import os
import stat

import pytest

from gpmform._files import atomic_path


def test_a_written_file_gets_the_permissions_open_would_give(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "summary.json") as tmp:
            tmp.write_text("{}")
    finally:
        os.umask(old)
    mode = stat.S_IMODE((tmp_path / "summary.json").stat().st_mode)
    assert mode == 0o644  # mkstemp alone gives 0600: a report others could not read
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_an_error_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "trajectory.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.csv"]
