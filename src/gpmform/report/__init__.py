"""Outputs that read a finished plan: static figures (PNG), report.html, animations.

Nothing here solves or re-solves; every function takes a plan (or a plan folder written by
``gpmform plan``) and draws it. :func:`prepare` decimates and lays out what the PNG
figures (:mod:`.figures`, Matplotlib) and report.html (:mod:`.html`, :mod:`.plots`,
Plotly) draw, once per plan.
"""

from .animate import AnimationError, write_animation
from .figures import (
    FIGURE_FILES,
    fig_attitude,
    fig_controls,
    fig_formation_error,
    fig_height_above_ground,
    fig_positions,
    fig_topview,
    fig_view3d,
    fig_wind,
    write_figures,
)
from .html import read_montecarlo, write_report
from .outputs import plan_outputs
from .prep import ReportData, decimate, prepare

__all__ = [
    "AnimationError",
    "ReportData",
    "decimate",
    "prepare",
    "plan_outputs",
    "read_montecarlo",
    "write_animation",
    "write_report",
    "FIGURE_FILES",
    "fig_attitude",
    "fig_controls",
    "fig_formation_error",
    "fig_height_above_ground",
    "fig_positions",
    "fig_topview",
    "fig_view3d",
    "fig_wind",
    "write_figures",
]
