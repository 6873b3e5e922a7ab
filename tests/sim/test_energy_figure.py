"""The sweep's energy-versus-duration figure: solved variants only, both measures, their
least values, and the free-duration variant a duration sweep adds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gpmform.scenario import load_scenario
from gpmform.sim.energy_figures import curve_minimum, fig_energy_vs_duration
from gpmform.sim.sweep import parse_vary, variant_sources

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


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


def test_free_duration_variant_drawn_on_both_curves():
    rows = [
        {"status": "verified", "duration_s": t, "electrical_Wh": wh, "objective": j}
        for t, wh, j in ((280.0, 58.8, 4.20e4), (320.0, 64.5, 4.73e4), (360.0, 70.6, 5.27e4))
    ]
    rows.append({"status": "verified", "duration_s": 280.0, "electrical_Wh": 58.8,
                 "objective": 4.2e4, "free_duration": True,
                 "objective_weights": {"electrical": 1.0}})  # fmt: skip
    fig = fig_energy_vs_duration({"variants": rows})
    ax, ax2 = fig.axes
    assert np.array_equal(ax.lines[0].get_xdata(), [280.0, 320.0, 360.0])  # fixed ones only
    stars = [ln for a in (ax, ax2) for ln in a.lines if ln.get_marker() == "*"]
    assert [float(np.ravel(s.get_xdata())[0]) for s in stars] == [280.0, 280.0]
    assert "free duration (electrical energy least): 280.0 s" in ax.get_legend_handles_labels()[1]
    note = ax.texts[0].get_text()
    assert "least electrical: 58.8 Wh at 280 s (at the end of the range)" in note


def test_curve_minimum_interior_or_at_the_end():
    t = np.array([16.0, 18.0, 20.0, 22.0])
    assert curve_minimum(t, np.array([2.74, 2.70, 2.72, 2.79])) == (1, True)
    assert curve_minimum(t, np.array([2.6, 2.70, 2.72, 2.79])) == (0, False)


def test_a_duration_sweep_adds_one_free_variant():
    src = load_scenario(TINY).source
    vs = variant_sources(src, [parse_vary("mission.duration_s=40:80:3")])
    assert [o for o, _ in vs][-1] == {"mission.duration_s": {"min": 40.0, "max": 80.0}}
    assert len(vs) == 4
    # with another key varied too, or a single duration, no free variant
    two = [parse_vary("mission.duration_s=40,80"), parse_vary("solver.order=5,6")]
    assert len(variant_sources(src, two)) == 4
    assert len(variant_sources(src, [parse_vary("mission.duration_s=60")])) == 1
