"""`gpmform export`: files where asked, one-line errors with exit 2."""

from __future__ import annotations

import numpy as np

from gpmform.cli import main


def test_export_writes_into_the_plan_folder_by_default(tiny_plan, capsys):
    assert main(["export", str(tiny_plan.path), "--format", "csv", "--rate", "5", "-q"]) == 0
    out = tiny_plan.path / "export" / "setpoints.csv"
    data = np.loadtxt(out, delimiter=",", skiprows=1, usecols=range(1, 14))
    assert data.shape[0] == tiny_plan.n_vehicles * (int(tiny_plan.t[-1] * 5) + 1)


def test_errors_are_one_line_exit_2(tiny_plan, tmp_path, capsys):
    cases = [
        ["export", str(tiny_plan.path), "--format", "qgc", "--out", str(tmp_path / "q")],
        ["export", str(tmp_path), "--format", "csv"],
        [
            "export",
            str(tiny_plan.path),
            "--format",
            "csv",
            "--rate",
            "-1",
            "--out",
            str(tmp_path / "a.csv"),
        ],
    ]
    for argv in cases:
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gpmform: error: "), err
