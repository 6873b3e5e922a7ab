"""Energy figures and table of a plan: power per vehicle over time, stacked by component,
and the per-vehicle watt-hours against the battery (``summary.json``'s ``energy``)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from gpmform._files import atomic_path
from gpmform.energy import COMPONENTS, power_samples

from .figures import PNG_SAVE

__all__ = ["energy_table_html", "fig_power", "write_power_figure"]


_COLORS = {
    "induced": "tab:blue",
    "profile": "tab:orange",
    "parasitic": "tab:green",
    "climb": "tab:purple",
    "acceleration": "tab:gray",
}


def fig_power(plan: Any) -> Figure:
    """Shaft power of every vehicle over time, one panel each, stacked by component
    (induced, profile, parasitic, climb; the kinetic-energy rate as a line, as it changes
    sign), with the electrical power drawn from the battery."""
    pw = getattr(plan, "details", {}).get("power")  # a fresh plan has them; a read one not
    if pw is None:
        pw = power_samples(plan.model, plan.t, plan.states, plan.controls)
    names = list(plan.vehicle_names)
    fig = Figure(figsize=(9.0, 1.9 * len(names) + 0.8), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    t = plan.t
    for i, (ax, name) in enumerate(zip(axes, names, strict=True)):
        stack = [np.maximum(pw[c][i], 0.0) for c in COMPONENTS[:4]]
        ax.stackplot(t, stack, colors=[_COLORS[c] for c in COMPONENTS[:4]],
                     labels=list(COMPONENTS[:4]), alpha=0.8)  # fmt: skip
        ax.plot(t, pw["acceleration"][i], color=_COLORS["acceleration"], lw=0.8,
                label="acceleration (d/dt kinetic energy)")  # fmt: skip
        ax.plot(t, pw["electrical"][i], color="k", lw=1.0, label="electrical")
        ax.set_ylabel(f"{name}\n[W]", fontsize=8)
        ax.grid(alpha=0.3)
        top = float(np.percentile(pw["electrical"][i], 99.5)) * 1.15
        ax.set_ylim(min(0.0, float(np.min(pw["acceleration"][i]))), top)
    axes[0].legend(fontsize=7, ncol=3, loc="lower right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("power per vehicle (momentum theory in the wind at each vehicle)", fontsize=10)
    return fig


def energy_table_html(summary: dict[str, Any]) -> str:
    """The energy table: shaft and electrical Wh per vehicle and the battery share used."""
    e = summary["energy"]
    rows = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{v['shaft_Wh']:.2f}</td>"
        f"<td>{v['electrical_Wh']:.2f}</td><td>{100 * v['battery_share']:.1f} %</td></tr>"
        for n, v in e["vehicles"].items()
    )
    return (
        "<table class='energy'><thead><tr><th>vehicle</th><th>shaft [Wh]</th>"
        "<th>electrical [Wh]</th><th>battery used</th></tr></thead><tbody>"
        f"{rows}<tr><th>all</th><th>{e['shaft_Wh']:.2f}</th><th>{e['electrical_Wh']:.2f}</th>"
        f"<th>reserve {100 * e['battery_reserve']:.0f} % of {e['battery_Wh']:g} Wh</th></tr>"
        f"</tbody></table><p>seed index J = {summary['objective']:.1f} N&sup2;&middot;s; "
        f"power reading: {html.escape(e['power_reading'])} (implied figure of merit "
        f"{e['implied_figure_of_merit']:.2f}). Shaft and electrical energy are the power "
        f"model's (momentum theory in the wind; docs/model.md).{_rotor_note(summary)}</p>"
        f"{_phase_table_html(summary)}"
    )


def _phase_table_html(summary: dict[str, Any]) -> str:
    """Each mission phase's span and energy (a plan with a take-off or landing), else ""."""
    rows = summary.get("phases")
    if not rows:
        return ""
    body = "".join(
        f"<tr><td>{html.escape(r['phase'])}</td><td>{r['t0_s']:.1f} to {r['tf_s']:.1f}</td>"
        f"<td>{r['shaft_Wh']:.3f}</td><td>{r['electrical_Wh']:.3f}</td></tr>"
        for r in rows
    )
    return (
        "<table class='energy'><thead><tr><th>phase</th><th>time [s]</th><th>shaft [Wh]</th>"
        f"<th>electrical [Wh]</th></tr></thead><tbody>{body}</tbody></table>"
    )


def _rotor_note(summary: dict[str, Any]) -> str:
    """The seed's k_d sum(w^3) figure, labelled as such (a summary without it: none)."""
    kd = summary.get("rotor_coefficient_energy_J")
    if kd is None or not np.isfinite(kd):
        return ""
    return (
        f" For comparison, the seed's rotor-coefficient figure k<sub>d</sub> &Sigma; "
        f"&omega;&sup3; integrates to {kd / 3600.0:.2f} Wh: not a shaft energy where the "
        "rotor data imply a figure of merit of 1 or more."
    )


def write_power_figure(plan: Any, out_dir: Any, *, dpi: int = 120) -> list[Path]:
    """Write ``power.png`` (:func:`fig_power`) into ``out_dir``; nothing for a plan
    without an energy table in its summary."""
    if "energy" not in plan.summary:
        return []
    path = Path(out_dir) / "power.png"
    with atomic_path(path) as tmp:
        fig_power(plan).savefig(tmp, format="png", dpi=dpi, **PNG_SAVE)
    return [path]
