"""The vehicle limit holds for every formation shape, and a scenario path that is not a
regular file is refused unread."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import pytest

from gpmform.scenario import ScenarioError, limits, load_scenario

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _with_formation(tmp_path: Path, lines: str) -> Path:
    text = TINY.read_text()
    text = re.sub(r"(?m)^rows = .*$", "", text)
    text = text.replace("[formation]", "[formation]\n" + lines, 1)
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("shape", ["line", "column", "vee", "echelon"])
def test_n_vehicles_above_the_limit_is_refused(tmp_path, shape):
    n = limits.MAX_VEHICLES + 1
    f = _with_formation(tmp_path, f'shape = "{shape}"\nn_vehicles = {n}')
    with pytest.raises(ScenarioError, match=r"formation.n_vehicles = 101 is above the limit"):
        load_scenario(f)
    ok = _with_formation(tmp_path, f'shape = "{shape}"\nn_vehicles = 4')
    assert load_scenario(ok).formation.vehicle_count == 4


def test_offsets_above_the_limit_are_refused(tmp_path):
    slots = ", ".join(f"[{-2.0 * (i + 1)}, 0.0, 0.0]" for i in range(limits.MAX_VEHICLES))
    f = _with_formation(tmp_path, f'shape = "offsets"\noffsets_m = [{slots}]')
    with pytest.raises(ScenarioError, match="formation.offsets_m has 100 slots"):
        load_scenario(f)


def test_the_dense_grid_limit_counts_the_shapes_vehicles(tmp_path):
    # 100 vehicles x (60 s x 1000 /s + 1) samples: above the 2e6 limit for a line as for rows
    f = _with_formation(tmp_path, 'shape = "line"\nn_vehicles = 100')
    f.write_text(f.read_text() + "\n[verification]\nsamples_per_second = 1000\n")
    with pytest.raises(ScenarioError, match="100 vehicles x"):
        load_scenario(f)


def test_a_fifo_is_refused_unread(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)

    def blocked(*_):
        raise TimeoutError("load_scenario blocked on the FIFO")

    old = signal.signal(signal.SIGALRM, blocked)
    signal.alarm(10)  # reading it would block on open(): fail instead of hanging
    try:
        with pytest.raises(ScenarioError, match="not a regular file"):
            load_scenario(fifo)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
