"""The sweep's energy-versus-duration figure: electrical Wh and the seed's index J of every
fixed-duration variant over its flight time, verified plans marked apart from the others,
the least value of each measure, and the free-duration plan (the optimiser's own choice of
flight time) on both curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from gpmform._files import atomic_path

__all__ = ["ENERGY_FIGURE", "curve_minimum", "fig_energy_vs_duration", "write_energy_figure"]

ENERGY_FIGURE = "energy_vs_duration.png"


def _solved(r: dict[str, Any]) -> bool:
    # a failed solve's last iterate is not a plan: only solved variants are drawn
    return r.get("electrical_Wh") is not None and r["status"] in ("verified", "unverified")


def curve_minimum(t: np.ndarray, v: np.ndarray) -> tuple[int, bool]:
    """Index of the least value of a swept curve and whether it is interior (neither the
    shortest nor the longest duration solved)."""
    k = int(np.argmin(v))
    return k, 0 < k < v.size - 1


def _objective_name(weights: dict[str, float] | None) -> str:
    w = {k: v for k, v in (weights or {}).items() if v}
    if list(w) == ["seed"]:
        return "seed index J"
    if list(w) == ["electrical"]:
        return "electrical energy"
    return " + ".join(f"{v:g} {k}" for k, v in w.items()) or "objective"


def fig_energy_vs_duration(result: dict[str, Any]) -> Figure:
    """Total electrical energy [Wh] and the seed's index J over the flight time [s].

    ``result`` is the content of ``sweep.json``; errors and failed solves are left out
    (their count is in the title). Each curve's least value is annotated, with "interior"
    or "at the end of the range"; a free-duration variant is drawn as a star on both.
    """
    variants = result["variants"]
    rows = [r for r in variants if _solved(r) and not r.get("free_duration")]
    free = [r for r in variants if _solved(r) and r.get("free_duration")]
    rows.sort(key=lambda r: r["duration_s"])
    t = np.array([r["duration_s"] for r in rows], dtype=float)
    e = np.array([r["electrical_Wh"] for r in rows], dtype=float)
    j = np.array([r["objective"] for r in rows], dtype=float)
    ok = np.array([r["status"] == "verified" for r in rows], dtype=bool)
    fig = Figure(figsize=(7.5, 4.4), layout="constrained")
    ax = fig.add_subplot()
    ax2 = ax.twinx()
    ax.plot(t, e, color="tab:blue", lw=1.2, label="electrical energy, all vehicles")
    ax.plot(t[ok], e[ok], "o", color="tab:blue", ms=5, label="verified plan")
    ax.plot(t[~ok], e[~ok], "x", color="tab:red", ms=7, label="solved, not verified")
    ax2.plot(t, j, color="0.4", ls="--", lw=1, marker=".", label="seed index J")
    notes = []
    for what, v, unit in (("electrical", e, "Wh"), ("J", j, "N$^2$ s")):
        if v.size:
            k, inside = curve_minimum(t, v)
            where = "interior" if inside else "at the end of the range"
            notes.append(f"least {what}: {v[k]:.4g} {unit} at {t[k]:g} s ({where})")
    if notes:
        ax.text(0.98, 0.03, "\n".join(notes), transform=ax.transAxes, ha="right", va="bottom",
                fontsize=8, bbox={"fc": "white", "ec": "0.7", "alpha": 0.9})  # fmt: skip
    for r in free:
        name = _objective_name(r.get("objective_weights"))
        ax.plot(
            r["duration_s"], r["electrical_Wh"], "*", color="tab:orange", ms=13, mec="k",
            label=f"free duration ({name} least): {r['duration_s']:.1f} s",
        )  # fmt: skip
        ax2.plot(r["duration_s"], r["objective"], "*", color="tab:orange", ms=13, mec="k")
        ax.axvline(r["duration_s"], color="tab:orange", lw=0.8, ls=":")
    ax.set_xlabel("flight time [s]")
    ax.set_ylabel("electrical energy [Wh]")
    ax2.set_ylabel("seed index J [N$^2$ s]", color="0.4")
    ax.grid(alpha=0.3)
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="upper left")
    left_out = len(variants) - len(rows) - len(free)
    note = f" ({left_out} variant(s) not solved, left out)" if left_out else ""
    ax.set_title(f"energy against flight time{note}", fontsize=10)
    return fig


def write_energy_figure(result: dict[str, Any], out: str | Path) -> Path:
    """Write :func:`fig_energy_vs_duration` to ``OUT/energy_vs_duration.png``."""
    path = Path(out) / ENERGY_FIGURE
    with atomic_path(path) as tmp:
        fig_energy_vs_duration(result).savefig(tmp, dpi=120, format="png")
    return path
