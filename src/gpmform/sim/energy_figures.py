"""The sweep's energy-versus-duration figure: electrical Wh of every variant over its
flight time, verified plans marked apart from the others."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from gpmform._files import atomic_path

__all__ = ["ENERGY_FIGURE", "fig_energy_vs_duration", "write_energy_figure"]

ENERGY_FIGURE = "energy_vs_duration.png"


def fig_energy_vs_duration(result: dict[str, Any]) -> Figure:
    """Total electrical energy [Wh] and the seed's index J over the flight time [s].

    ``result`` is the content of ``sweep.json``; errors and failed solves are left out
    (their count is in the title).
    """
    # a failed solve's last iterate is not a plan: only solved variants are drawn
    rows = [
        r
        for r in result["variants"]
        if r.get("electrical_Wh") is not None and r["status"] in ("verified", "unverified")
    ]
    rows.sort(key=lambda r: r["duration_s"])
    t = np.array([r["duration_s"] for r in rows], dtype=float)
    e = np.array([r["electrical_Wh"] for r in rows], dtype=float)
    j = np.array([r["objective"] for r in rows], dtype=float)
    ok = np.array([r["status"] == "verified" for r in rows], dtype=bool)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, e, color="tab:blue", lw=1.2, label="electrical energy, all vehicles")
    ax.plot(t[ok], e[ok], "o", color="tab:blue", ms=5, label="verified plan")
    ax.plot(t[~ok], e[~ok], "x", color="tab:red", ms=7, label="solved, not verified")
    if e.size:
        k = int(np.argmin(e))
        ax.annotate(
            f"min {e[k]:.2f} Wh at {t[k]:g} s",
            (t[k], e[k]),
            xytext=(0, 14),
            textcoords="offset points",
            ha="center",
            fontsize=8,
        )
    ax.set_xlabel("flight time [s]")
    ax.set_ylabel("electrical energy [Wh]")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(t, j, color="0.4", ls="--", lw=1, label="seed index J")
    ax2.set_ylabel("seed index J [N$^2$ s]", color="0.4")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="upper left")
    left_out = len(result["variants"]) - len(rows)
    note = f" ({left_out} variant(s) not solved, left out)" if left_out else ""
    ax.set_title(f"energy against flight time{note}", fontsize=10)
    return fig


def write_energy_figure(result: dict[str, Any], out: str | Path) -> Path:
    """Write :func:`fig_energy_vs_duration` to ``OUT/energy_vs_duration.png``."""
    path = Path(out) / ENERGY_FIGURE
    with atomic_path(path) as tmp:
        fig_energy_vs_duration(result).savefig(tmp, dpi=120, format="png")
    return path
