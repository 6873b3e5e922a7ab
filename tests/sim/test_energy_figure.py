"""The sweep's energy-versus-duration figure draws solved variants only."""

from __future__ import annotations

import numpy as np

from gpmform.sim.energy_figures import fig_energy_vs_duration


def test_failed_variants_are_not_drawn():
    rows = [
        {"status": "failed", "duration_s": 250.0, "electrical_Wh": 50.0, "objective": 4e4},
        {"status": "verified", "duration_s": 300.0, "electrical_Wh": 61.5, "objective": 4.5e4},
        {"status": "unverified", "duration_s": 350.0, "electrical_Wh": 69.0, "objective": 5e4},
        {"status": "error"},
    ]
    fig = fig_energy_vs_duration({"variants": rows})
    ax = fig.axes[0]
    curve = ax.lines[0]
    assert np.array_equal(curve.get_xdata(), [300.0, 350.0])
    assert "2 variant(s) not solved" in ax.get_title()
