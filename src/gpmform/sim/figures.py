"""Monte Carlo figures: formation error envelopes over time, histogram of the worst errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from gpmform._files import atomic_path

__all__ = ["MONTE_CARLO_FIGURES", "fig_envelope", "fig_worst_errors", "write_monte_carlo_figures"]

MONTE_CARLO_FIGURES = ("montecarlo_formation_envelope.png", "montecarlo_worst_errors.png")


def _arr(v: Any) -> np.ndarray:
    return np.array([np.nan if x is None else x for x in v], dtype=float)


def fig_envelope(result: dict[str, Any]) -> Figure:
    """Mean, 95th percentile and max over runs of the worst follower's formation error."""
    t = np.asarray(result["t"], dtype=float)
    env = result["formation_error_envelope"]
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.fill_between(t, 0, _arr(env["max"]), color="tab:red", alpha=0.15, label="max")
    ax.plot(t, _arr(env["p95"]), color="tab:red", lw=1.2, label="95th percentile")
    ax.plot(t, _arr(env["mean"]), color="tab:blue", lw=1.2, label="mean")
    ax.axhline(result["formation_tolerance_m"], color="0.3", ls="--", lw=1, label="tolerance")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("formation error [m]")
    ax.set_title(
        f"{result['plan_scenario']}: worst follower's |p_L - p_i - offset_i| over "
        f"{result['completed']} runs (seed {result['seed']})",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return fig


def fig_worst_errors(result: dict[str, Any]) -> Figure:
    """Histogram of each run's maximum formation error."""
    vals = np.array(
        [r["max_formation_error_m"] for r in result["per_run"] if r.get("status") == "ok"],
        dtype=float,
    )
    vals = vals[np.isfinite(vals)]
    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    if vals.size:
        ax.hist(vals, bins=max(5, min(30, vals.size // 3)), color="tab:blue", alpha=0.8)
    tol = result["formation_tolerance_m"]
    ax.axvline(tol, color="0.3", ls="--", lw=1, label=f"tolerance {tol:g} m")
    share = result["share_formation_error_within_tolerance"]
    ax.set_xlabel("max formation error of a run [m]")
    ax.set_ylabel("runs")
    ax.set_title(f"{share:.0%} of {result['completed']} runs within tolerance", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def write_monte_carlo_figures(result: dict[str, Any], directory: str | Path) -> list[Path]:
    """Write :data:`MONTE_CARLO_FIGURES` into ``directory`` (atomically)."""
    out = Path(directory)
    written = []
    for name, make in zip(MONTE_CARLO_FIGURES, (fig_envelope, fig_worst_errors), strict=True):
        fig = make(result)
        path = out / name
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120, format="png")
        written.append(path)
    return written
