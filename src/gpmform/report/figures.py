"""Static figures of a plan: the seed's Figs. 3-6, a 3D view, a top view, the wind and the
height above ground.

Every ``fig_*`` function takes a plan (or its :class:`~gpmform.report.prep.ReportData`)
and returns a :class:`matplotlib.figure.Figure` built without :mod:`matplotlib.pyplot`,
so nothing global (current figure, backend, rc state) leaks into the caller. They draw
what :func:`gpmform.report.prep.prepare` decimated (the attributes it reads are listed
there). :func:`write_figures` renders them all to PNG files, in worker processes where
the platform forks, each written to a temporary name in the output folder and moved into
place with :func:`os.replace`, so an interrupted run never leaves a half-written image.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from gpmform._files import atomic_path

from .prep import COLORS, SNAPSHOT_EVERY_S, ReportData, Series, prepare

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.axes3d import Axes3D

__all__ = [
    "FIGURE_FILES",
    "fig_attitude",
    "fig_controls",
    "fig_formation_error",
    "fig_height_above_ground",
    "fig_positions",
    "fig_topview",
    "fig_view3d",
    "fig_wind",
    "start_figures",
    "write_figures",
]

# Font sizes [pt], set explicitly on each artist (not through rcParams, which are global).
_FS_SUPTITLE = 13
_FS_LABEL = 11
_FS_TICK = 9.5
_FS_LEGEND = 9
_FS_NOTE = 8.5

_LEADER_COLOR = COLORS[0]
_HEADING_COLOR = "tab:orange"
_SNAPSHOT_COLOR = "navy"
_ZONE_COLOR, _ZONE_EDGE = "tab:purple", "indigo"
_BOUND_STYLE: dict[str, Any] = {"color": "tab:red", "linestyle": "--", "linewidth": 1.1}
_CONTROL_LABELS = (
    "U1 thrust [N]",
    "U2 pitch moment [N·m]",
    "U3 roll moment [N·m]",
    "U4 yaw moment [N·m]",
)
_CONTROL_UNITS = ("N", "N·m", "N·m", "N·m")
_ANGLE_LABELS = ("roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]")
_AXES_XYZ = ("x", "y", "z")
_LEGEND_COLUMNS = 6
# A bound is pulled into a panel's view only while the data keeps at least this fraction
# of its height (a ±0.67 N·m line next to a 1e-3 N·m signal would flatten it); bounds
# left out are named in a note in the panel.
_BOUND_MIN_DATA_FRACTION = 0.15
# matplotlib's "terrain" without its sea-level blues (the datum is land, not water)
TERRAIN_CMAP = ListedColormap(colormaps["terrain"](np.linspace(0.22, 1.0, 256)), "land")


# --------------------------------------------------------------------------- helpers


def _subtitle(d: ReportData) -> str:
    """'transformed / ipopt · verified · J = 1.23e+04' from whatever summary keys exist."""
    s = d.summary
    parts = []
    how = " / ".join(str(s[k]) for k in ("formulation", "solver") if s.get(k) is not None)
    if how:
        parts.append(how)
    if s.get("status") is not None:
        parts.append(f"status {s['status']}")
    obj = s.get("objective")
    if isinstance(obj, (int, float)) and math.isfinite(obj):
        parts.append(f"J = {obj:.4g}")
    return " · ".join(parts)


def _new_figure(
    d: ReportData, title: str, figsize: tuple[float, float], *, fixed: bool = False
) -> Figure:
    """A figure titled ``title`` and the plan's subtitle; ``fixed``: no layout engine
    (:func:`_time_axes` places the panels), else constrained layout."""
    fig = Figure(figsize=figsize, layout=None if fixed else "constrained")
    sub = _subtitle(d)
    text = f"{title}\n{sub}" if sub else title
    if fixed:
        fig.suptitle(text, fontsize=_FS_SUPTITLE, y=1.0 - 0.12 / figsize[1], va="top")
    else:
        fig.suptitle(text, fontsize=_FS_SUPTITLE)
    return fig


def _style(ax: Axes, ylabel: str | None = None, xlabel: str | None = None) -> None:
    ax.grid(True, alpha=0.35, linewidth=0.6)
    ax.tick_params(labelsize=_FS_TICK)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=_FS_LABEL)
    if xlabel:
        ax.set_xlabel(xlabel, fontsize=_FS_LABEL)
    if ax.get_yscale() == "linear":
        # plain "1e-3" offsets: mathtext parsing cost 15 % of a figure's drawing time
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 5), useMathText=False)
    ax.yaxis.get_offset_text().set_fontsize(_FS_TICK)


# Margins [in] of the stacked time panels: room for two title lines and a panel note on
# top, tick labels of up to six characters and the axis label on the left, the time axis
# and LEGEND_ROW_IN per legend row below. A fixed layout draws these figures in about 0.7x
# the CPU time of constrained layout (benchmarks/outputs.py), which measures every text
# twice to place it.
_TOP_IN, _LEFT_IN, _RIGHT_IN, _GAP_IN, _BOTTOM_IN, _LEGEND_ROW_IN = 0.85, 0.95, 0.25, 0.32, 0.6, 0.2


def _time_axes(
    fig: Figure, n: int, d: ReportData, *, legend_rows: int = 1, right_in: float = _RIGHT_IN
) -> list[Axes]:
    """``n`` panels stacked over one time axis, placed by fixed margins (see above)."""
    w, h = fig.get_size_inches()
    bottom = _BOTTOM_IN + (_LEGEND_ROW_IN * legend_rows + 0.05 if legend_rows else 0.0)
    panel = (h - _TOP_IN - bottom - _GAP_IN * (n - 1)) / n
    fig.subplots_adjust(left=_LEFT_IN / w, right=1.0 - right_in / w, top=1.0 - _TOP_IN / h,
                        bottom=bottom / h, hspace=_GAP_IN / panel)  # fmt: skip
    axs = list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    for ax in axs:
        ax.set_xlim(*d.t_span)
    axs[-1].set_xlabel("time t [s]", fontsize=_FS_LABEL)
    return axs


def _legend_rows(n_entries: int) -> int:
    return -(-n_entries // _LEGEND_COLUMNS)


def _bottom_legend(fig: Figure, handles: Sequence[Line2D], ncol: int) -> None:
    """One legend centred below all panels (outside them under constrained layout)."""
    where = (
        {"loc": "outside lower center"}
        if fig.get_layout_engine() is not None
        else {"loc": "lower center", "bbox_to_anchor": (0.5, 0.005)}
    )
    fig.legend(handles=list(handles), ncol=ncol, fontsize=_FS_LEGEND, frameon=False, **where)


def _data_view(y: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.nanmin(y)), float(np.nanmax(y))
    span = hi - lo
    if span <= 0.0:
        span = max(abs(hi), 1e-9)
    return lo - 0.08 * span, hi + 0.08 * span


def _bounded_panel(ax: Axes, y: np.ndarray, lo: float, hi: float, unit: str, fmt: str = ".3g"):
    """Draw dashed bounds; keep them in view unless they would flatten the data.

    A bound that would leave the data less than ``_BOUND_MIN_DATA_FRACTION`` of the
    panel's height stays out of the view, and a note in the panel gives its value.
    """
    d_lo, d_hi = _data_view(y)
    v_lo, v_hi = d_lo, d_hi
    finite = [(b, side) for b, side in ((lo, "lower"), (hi, "upper")) if np.isfinite(b)]
    off_view = []
    # nearest bound first: take it into the view while the data keeps enough of the height
    for b, side in sorted(finite, key=lambda bs: min(abs(bs[0] - d_lo), abs(bs[0] - d_hi))):
        ax.axhline(b, **_BOUND_STYLE, label="bound")
        n_lo, n_hi = min(v_lo, b), max(v_hi, b)
        if (d_hi - d_lo) >= _BOUND_MIN_DATA_FRACTION * (n_hi - n_lo):
            v_lo, v_hi = n_lo, n_hi
        else:
            off_view.append(f"{side} {b:{fmt}} {unit}")
    if (v_lo, v_hi) != (d_lo, d_hi):  # pad so dashed bounds do not sit on the frame
        pad = 0.05 * (v_hi - v_lo)
        v_lo, v_hi = v_lo - pad, v_hi + pad
    ax.set_ylim(v_lo, v_hi)
    if off_view:
        _note(ax, "bound off scale: " + ", ".join(off_view), color="tab:red")


def _note(ax: Axes, text: str, color: str = "0.25") -> None:
    """A small note above the panel's top right corner (never on the data)."""
    ax.set_title(text, loc="right", fontsize=_FS_NOTE, color=color, pad=3)


def _plot(ax: Axes, s: Series, **style: Any) -> None:
    ax.plot(s.t, s.y, **style)


def _vehicle_legend(
    fig: Figure,
    names: Sequence[str],
    colors: Sequence[str],
    lead: int | None,
    extra: Sequence[Line2D] = (),
) -> None:
    """One legend below all panels: a line per vehicle (``lead`` bold), then ``extra``."""
    handles = [
        Line2D([], [], color=c, linewidth=2.4 if i == lead else 1.3, label=n)
        for i, (n, c) in enumerate(zip(names, colors, strict=True))
    ]
    handles += list(extra)
    _bottom_legend(fig, handles, min(len(handles), _LEGEND_COLUMNS))


def _leader_legend(fig: Figure, label: str, extra: Sequence[Line2D] = ()) -> None:
    handles = [
        Line2D([], [], color=_LEADER_COLOR, linewidth=1.4, label=label),
        *extra,
        Line2D([], [], **_BOUND_STYLE, label="bound"),
    ]
    _bottom_legend(fig, handles, len(handles))


def _paths_lead_last(d: ReportData) -> list[int]:
    """Vehicle indices with the leader drawn last (on top)."""
    return [*d.followers, d.lead]


# --------------------------------------------------------------------------- figures


def fig_controls(plan: Any) -> Figure:
    """The seed's Fig. 3: the leader's U1..U4 against time, bounds dashed.

    Returns
    -------
    Figure with 4 stacked axes (U1 [N]; U2, U3, U4 [N·m]).
    """
    d = prepare(plan)
    fig = _new_figure(d, f"Controls of the {d.names[d.lead]} (seed Fig. 3)", (9.0, 8.5), fixed=True)
    axs = _time_axes(fig, 4, d)
    for j, ax in enumerate(axs):
        s = d.controls[j]
        _plot(ax, s, color=_LEADER_COLOR, linewidth=1.4, label=f"U{j + 1}")
        lo, hi = d.control_bounds[j]
        _bounded_panel(ax, s.y, lo, hi, _CONTROL_UNITS[j])
        _style(ax, _CONTROL_LABELS[j])
    _leader_legend(fig, f"{d.names[d.lead]} control")
    return fig


def fig_attitude(plan: Any) -> Figure:
    """The seed's Fig. 4: the leader's roll, pitch and yaw [deg] against time, bounds dashed.

    The yaw panel also draws the leader's ground-track heading atan2(v_y, v_x) [deg]
    (orange, where the leader moves), so yaw following the turns shows.
    """
    d = prepare(plan)
    fig = _new_figure(d, f"Attitude of the {d.names[d.lead]} (seed Fig. 4)", (9.0, 7.0), fixed=True)
    axs = _time_axes(fig, 3, d)
    for j, ax in enumerate(axs):
        s = d.attitude_deg[j]
        _plot(ax, s, color=_LEADER_COLOR, linewidth=1.4)
        y = s.y
        if j == 2 and d.heading_deg is not None:
            _plot(ax, d.heading_deg, color=_HEADING_COLOR, linewidth=1.1, label="heading")
            y = np.concatenate([y, d.heading_deg.y])
        lo, hi = d.attitude_bounds_deg[j]
        _bounded_panel(ax, y, lo, hi, "deg", fmt=".4g")
        _style(ax, _ANGLE_LABELS[j])
        if j == 2 and d.formation_frame == "heading":  # the band turns with the track
            _note(ax, f"yaw bounds {lo:.4g}..{hi:.4g} deg: about the reference heading")
    extra = [Line2D([], [], color=_HEADING_COLOR, linewidth=1.1,
                    label="ground-track heading atan2(v_y, v_x)")]  # fmt: skip
    _leader_legend(fig, f"{d.names[d.lead]} attitude", extra)
    return fig


def _formation_axes(d: ReportData) -> tuple[str, tuple[str, str, str]]:
    """The frame the formation error is drawn in and its axis names."""
    if d.formation_frame == "heading":
        return "in the leader's frame", ("fwd", "left", "up")
    return "in world axes", _AXES_XYZ


def fig_formation_error(plan: Any) -> Figure:
    """The seed's Fig. 5 (y) with x and z: each follower's deviation from its slot [m].

    ``world`` frame: p_leader - p_i - offset_i in world axes; ``heading`` frame:
    R_z(psi_L)^T (p_i - p_L) - r_i in the leader's frame (forward, left, up), with a fourth
    panel of each follower's horizontal speed minus the leader's [m/s] (a formation turning
    with its leader flies its outer followers faster). One line per follower in each
    panel, the ±tolerance band shaded. A reconfiguring formation adds a last panel with
    the formation scale s(t) (the errors are measured from the scaled slots s r_i).
    """
    d = prepare(plan)
    tol = d.formation_tolerance_m
    where, names = _formation_axes(d)
    turning = d.formation_frame == "heading"
    n_panels = (4 if turning else 3) + (d.scale is not None)
    fig = _new_figure(d, f"Formation error per axis {where} (seed Fig. 5: y)",
                      (9.0, 7.5 + 2.0 * (n_panels - 3)), fixed=True)  # fmt: skip
    axs = _time_axes(fig, n_panels, d,
                     legend_rows=_legend_rows(len(d.followers) + 1))  # fmt: skip
    for j, ax in enumerate(axs[:3]):
        ax.axhspan(-tol, tol, color="tab:green", alpha=0.12, linewidth=0, label="tolerance")
        for b in (-tol, tol):
            ax.axhline(b, color="tab:green", linestyle="--", linewidth=0.9)
        for i in d.followers:
            _plot(ax, d.formation_error[j][i], color=d.colors[i], linewidth=1.2, label=d.names[i])
        worst = float(d.formation_error_max[j])
        lim = max(1.25 * tol, 1.1 * worst)
        ax.set_ylim(-lim, lim)
        _note(ax, f"max |e_{names[j]}| = {worst:.3g} m (tolerance {tol:g} m)")
        _style(ax, f"e_{names[j]} [m]")
    if turning:
        ax = axs[3]
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        for i in d.followers:
            _plot(ax, d.speed_diff[i], color=d.colors[i], linewidth=1.2, label=d.names[i])
        worst = max((float(np.nanmax(np.abs(d.speed_diff[i].y))) for i in d.followers),
                    default=0.0)  # fmt: skip
        _note(ax, f"max |ΔV| = {worst:.3g} m/s")
        _style(ax, "ΔV_h [m/s]")
    if d.scale is not None:
        ax = axs[-1]
        _plot(ax, d.scale, color=d.colors[d.lead], linewidth=1.4)
        ax.axhline(1.0, color="0.5", linewidth=0.8)
        ax.set_ylim(0.0, 1.08)
        _note(ax, f"min s = {float(np.min(d.scale.y)):.3g}")
        _style(ax, "scale s")
    band = Line2D([], [], color="tab:green", alpha=0.5, linewidth=6, label=f"±{tol:g} m tolerance")
    _vehicle_legend(
        fig, [d.names[i] for i in d.followers], [d.colors[i] for i in d.followers], None, [band]
    )
    return fig


def fig_positions(plan: Any) -> Figure:
    """The seed's Fig. 6: x, y, z of every vehicle against time [m], the ceiling on z."""
    d = prepare(plan)
    fig = _new_figure(d, "Positions of all vehicles (seed Fig. 6)", (9.0, 8.0), fixed=True)
    axs = _time_axes(fig, 3, d, legend_rows=_legend_rows(len(d.names) + 2))
    for j, ax in enumerate(axs):
        for i, name in enumerate(d.names):
            lead = i == d.lead
            _plot(ax, d.positions[j][i], color=d.colors[i], linewidth=2.2 if lead else 1.0,
                  zorder=3 if lead else 2, label=name)  # fmt: skip
        _style(ax, f"{_AXES_XYZ[j]} [m]")
    z = np.concatenate([s.y for s in d.positions[2]])
    z_top, z_bot = float(np.nanmax(z)), min(0.0, float(np.nanmin(z)))
    extra = []
    if math.isfinite(d.ceiling_m):
        axs[2].axhline(d.ceiling_m, color="tab:red", linestyle="--", linewidth=1.2)
        extra.append(
            Line2D([], [], color="tab:red", linestyle="--", label=f"ceiling {d.ceiling_m:g} m")
        )
        z_top = max(z_top, d.ceiling_m)
    g = d.ground_under_leader
    if g is not None:
        axs[2].fill_between(g.t, min(float(g.y.min()), 0.0), g.y, color="tab:brown", alpha=0.25)
        extra.append(
            Line2D([], [], color="tab:brown", alpha=0.5, linewidth=6, label="terrain under leader")
        )
        z_bot = min(z_bot, float(g.y.min()))
    axs[2].set_ylim(z_bot, z_top + 0.08 * (z_top - z_bot))
    _vehicle_legend(fig, d.names, d.colors, d.lead, extra)
    return fig


def _view3d_terrain(ax: Axes3D, d: ReportData, n_grid: int) -> tuple[float, float]:
    """The terrain surface (``n_grid`` samples per side); returns its (min, max) height."""
    if d.terrain is None:
        return 0.0, 0.0
    gx, gy, gz = d.terrain
    mx, my = np.meshgrid(gx, gy)
    ax.plot_surface(mx, my, gz, cmap=TERRAIN_CMAP, rcount=n_grid, ccount=n_grid, alpha=0.6,
                    linewidth=0, antialiased=False, zorder=1)  # fmt: skip
    return float(gz.min()), float(gz.max())


def _view3d_keepouts(ax: Axes3D, d: ReportData, z_lo: float, z_hi: float) -> None:
    """Each keep-out as a translucent cylinder from ``z_lo`` to ``z_hi``, rings at both ends."""
    zz = np.array([z_lo, z_hi])
    for k in d.keepouts:
        cx, cy = k.ring
        ax.plot_surface(np.tile(cx, (2, 1)), np.tile(cy, (2, 1)),
                        np.repeat(zz[:, None], cx.size, axis=1), color="tab:red", alpha=0.18,
                        linewidth=0, zorder=2)  # fmt: skip
        for z in zz:
            ax.plot(cx, cy, np.full_like(cx, z), color="tab:red", linewidth=0.9, zorder=2)


def _view3d_zones(ax: Axes3D, d: ReportData, z_lo: float, z_hi: float) -> None:
    """Each no-fly zone as a translucent vertical prism from ``z_lo`` to ``z_hi``, its
    outline at both ends."""
    zz = np.array([z_lo, z_hi])
    for z in d.zones:
        cx, cy = z.ring
        ax.plot_surface(np.tile(cx, (2, 1)), np.tile(cy, (2, 1)),
                        np.repeat(zz[:, None], cx.size, axis=1), color=_ZONE_COLOR, alpha=0.2,
                        linewidth=0, zorder=2)  # fmt: skip
        for h in zz:
            ax.plot(cx, cy, np.full_like(cx, h), color=_ZONE_EDGE, linewidth=0.9, zorder=2)


def _zone_handles(d: ReportData, what: str) -> list[Line2D]:
    if not d.zones:
        return []
    return [Line2D([], [], color=_ZONE_COLOR, alpha=0.5, linewidth=6, label=f"no-fly zone{what}")]


def fig_view3d(plan: Any, *, n_grid: int = 60) -> Figure:
    """3D view: terrain surface, keep-out cylinders and no-fly prisms to the ceiling,
    every path, the formation's outline about every 50 s, start/goal.

    Parameters
    ----------
    n_grid : int
        Terrain samples drawn per side (at most the prepared grid's).
    """
    d = prepare(plan)
    x0, x1, y0, y1 = d.area
    fig = _new_figure(d, "3D view: paths over the terrain", (11.0, 7.5))
    # matplotlib types add_subplot as Axes whatever the projection
    ax = cast("Axes3D", fig.add_subplot(projection="3d", computed_zorder=False))
    g_lo, g_hi = _view3d_terrain(ax, d, n_grid)
    z_lo = min(g_lo, 0.0)
    path_top = max(float(p.p[:, 2].max()) for p in d.paths)
    ceiling = d.ceiling_m if math.isfinite(d.ceiling_m) else path_top
    _view3d_keepouts(ax, d, z_lo, ceiling)
    _view3d_zones(ax, d, z_lo, ceiling)
    for i in _paths_lead_last(d):
        p, lead = d.paths[i].p, i == d.lead
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=d.colors[i], linewidth=2.6 if lead else 1.0,
                zorder=4 if lead else 3)  # fmt: skip
    for ring in d.snapshot_outline:  # the formation's shape (rotated, scaled) every 50 s
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color=_SNAPSHOT_COLOR, linewidth=1.4,
                zorder=5)  # fmt: skip
    ax.scatter(*d.start_m, marker="o", s=60, color="tab:green", edgecolor="black", zorder=5)
    ax.scatter(*d.goal_m, marker="*", s=160, color="gold", edgecolor="black", zorder=5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z_lo, max(g_hi, ceiling, path_top))
    ax.set_box_aspect((1.0, (y1 - y0) / (x1 - x0), 0.35))
    ax.view_init(elev=32, azim=-120)
    ax.set_xlabel("x [m]", fontsize=_FS_LABEL, labelpad=8)
    ax.set_ylabel("y [m]", fontsize=_FS_LABEL, labelpad=8)
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("z [m]", fontsize=_FS_LABEL, labelpad=6, rotation=90)
    ax.tick_params(labelsize=_FS_TICK)
    extra = [
        Line2D([], [], color="tab:red", alpha=0.6, linewidth=6, label="keep-out (to ceiling)"),
        *_zone_handles(d, " (to ceiling)"),
        Line2D([], [], color=_SNAPSHOT_COLOR, label=_snapshot_label(d)),
        Line2D([], [], marker="o", linestyle="", color="tab:green", mec="black", label="start"),
        Line2D([], [], marker="*", linestyle="", color="gold", mec="black", ms=12, label="goal"),
    ]
    _vehicle_legend(fig, d.names, d.colors, d.lead, extra)
    return fig


def _topview_snapshots(ax: Axes, d: ReportData) -> None:
    """The formation's outline, its vehicles and the time label at each snapshot."""
    for tk, pk, ring in zip(d.snapshot_t, d.snapshot_p, d.snapshot_outline, strict=True):
        pts = pk[:, :2]
        if len(ring) > 3 and np.array_equal(ring[0], ring[-1]):
            ax.add_patch(Polygon(ring[:-1, :2], closed=True, fc="white", ec=_SNAPSHOT_COLOR,
                                 alpha=0.8, lw=1.6, zorder=5))  # fmt: skip
        else:
            ax.plot(ring[:, 0], ring[:, 1], color=_SNAPSHOT_COLOR, lw=1.6, zorder=5)
        ax.scatter(pts[:, 0], pts[:, 1], s=14, c=list(d.colors), zorder=6, ec="white",
                   linewidths=0.4)  # fmt: skip
        ax.annotate(
            f"{tk:.0f} s",
            xy=(pts[d.lead, 0], pts[d.lead, 1]),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=_FS_NOTE,
            color=_SNAPSHOT_COLOR,
            zorder=7,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
        )


def _snapshot_label(d: ReportData) -> str:
    extra = " and at its smallest scale" if d.scale is not None else ""
    return f"formation every {SNAPSHOT_EVERY_S:g} s{extra}"


def _topview_terrain(fig: Figure, ax: Axes, d: ReportData) -> None:
    """Filled height contours; over an elevation model on its hillshade, translucent,
    with contour lines."""
    if d.terrain is None:
        return
    if d.relief is None:
        cf = ax.contourf(*d.terrain, levels=20, cmap=TERRAIN_CMAP, alpha=0.85)
    else:
        gx, gy, _ = d.terrain
        ax.imshow(d.relief, extent=(gx[0], gx[-1], gy[0], gy[-1]), origin="lower",
                  cmap="gray", vmin=0.0, vmax=1.0, interpolation="bilinear", zorder=0)  # fmt: skip
        cf = ax.contourf(*d.terrain, levels=20, cmap=TERRAIN_CMAP, alpha=0.45, zorder=1)
        ax.contour(*d.terrain, levels=cf.levels, colors="0.25", linewidths=0.35, alpha=0.6,
                   zorder=1)  # fmt: skip
    cb = fig.colorbar(cf, ax=ax, shrink=0.85, pad=0.02)
    cb.set_label("terrain height [m]", fontsize=_FS_LABEL)
    cb.ax.tick_params(labelsize=_FS_TICK)


def _topview_zones(ax: Axes, d: ReportData) -> None:
    """Each no-fly polygon filled, its R_s outline dashed, its name at its centre."""
    for z in d.zones:
        ax.add_patch(Polygon(z.ring.T[:-1], closed=True, fc=_ZONE_COLOR, ec=_ZONE_EDGE,
                             alpha=0.35, lw=1.2, zorder=2))  # fmt: skip
        ax.add_patch(Polygon(z.outer_ring.T[:-1], closed=True, fill=False, ec=_ZONE_EDGE,
                             ls="--", lw=1.0, zorder=2))  # fmt: skip
        ax.annotate(z.name, xy=z.label_xy, ha="center", va="center", fontsize=_FS_NOTE,
                    color=_ZONE_EDGE, zorder=7,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                          "alpha": 0.7})  # fmt: skip


def _table_function(a: np.ndarray, b: np.ndarray) -> Callable[[Any], np.ndarray]:
    """Piecewise linear a -> b through the table (a increasing), extended linearly."""
    if b[-1] < b[0]:
        raise ValueError("the geodetic table must increase")

    def f(v: Any) -> np.ndarray:
        v = np.asarray(v, float)
        slope_lo = (b[1] - b[0]) / (a[1] - a[0])
        slope_hi = (b[-1] - b[-2]) / (a[-1] - a[-2])
        out = np.interp(v, a, b)
        out = np.where(v < a[0], b[0] + (v - a[0]) * slope_lo, out)
        return np.where(v > a[-1], b[-1] + (v - a[-1]) * slope_hi, out)

    return f


def _topview_geo_axes(ax: Axes, d: ReportData) -> None:
    """Longitude along the top and latitude along the right, through the site's
    conversion along the axes through the origin (at its height)."""
    from matplotlib.ticker import ScalarFormatter

    for table, side, label in ((d.geo_x, "top", "longitude [deg]"),
                               (d.geo_y, "right", "latitude [deg]")):  # fmt: skip
        if table is None:
            continue
        m, deg = table
        fns = (_table_function(m, deg), _table_function(deg, m))
        if side == "top":
            sec = ax.secondary_xaxis("top", functions=fns)
        else:
            sec = ax.secondary_yaxis("right", functions=fns)
        axis = sec.xaxis if side == "top" else sec.yaxis
        axis.set_major_formatter(ScalarFormatter(useOffset=False))
        sec.tick_params(labelsize=_FS_TICK)
        axis.set_label_text(label, fontsize=_FS_LABEL)


def fig_topview(plan: Any) -> Figure:
    """Top view: terrain height filled (on a hillshade over an elevation model), keep-out
    circles and R_s-inflated circles (dashed), no-fly polygons and their R_s outlines
    (dashed), every path, formation snapshots about every 50 s, start/goal; equal aspect;
    at a site, longitude and latitude on the top and right axes.

    Draws exactly two :class:`~matplotlib.patches.Circle` patches per keep-out.
    """
    d = prepare(plan)
    x0, x1, y0, y1 = d.area
    r_s = d.safety_distance_m
    fig = _new_figure(d, "Top view: paths, keep-outs and formation snapshots", (9.5, 9.0))
    ax = fig.add_subplot()
    _topview_terrain(fig, ax, d)
    for k in d.keepouts:
        ax.add_patch(
            Circle((k.x_m, k.y_m), k.radius_m, fc="tab:red", ec="darkred", alpha=0.35, lw=1.2)
        )
        ax.add_patch(Circle((k.x_m, k.y_m), k.outer_m, fill=False, ec="darkred", ls="--", lw=1.0))
    _topview_zones(ax, d)
    for i in _paths_lead_last(d):
        p, lead = d.paths[i].p, i == d.lead
        ax.plot(p[:, 0], p[:, 1], color=d.colors[i], linewidth=2.2 if lead else 0.9,
                zorder=4 if lead else 3)  # fmt: skip
    if d.wind_arrows is not None:
        wind_key = _topview_wind(ax, d)
    _topview_snapshots(ax, d)
    ax.plot(d.start_m[0], d.start_m[1], "o", ms=9, color="tab:green", mec="black", zorder=8)
    ax.plot(d.goal_m[0], d.goal_m[1], "*", ms=15, color="gold", mec="black", zorder=8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    _style(ax, "y [m]", "x [m]")
    _topview_geo_axes(ax, d)
    extra = [
        Line2D([], [], color="tab:red", alpha=0.5, linewidth=6, label="keep-out"),
        Line2D([], [], color="darkred", ls="--", label=f"keep-out + R_s ({r_s:g} m)"),
        *_zone_handles(d, ""),
        *(
            [Line2D([], [], color=_ZONE_EDGE, ls="--", label=f"no-fly + R_s ({r_s:g} m)")]
            if d.zones
            else []
        ),
        Line2D([], [], color=_SNAPSHOT_COLOR, label=_snapshot_label(d)),
        Line2D([], [], marker="o", linestyle="", color="tab:green", mec="black", label="start"),
        Line2D([], [], marker="*", linestyle="", color="gold", mec="black", ms=12, label="goal"),
    ]
    if d.wind_arrows is not None:  # a plain marker: a mathtext one failed in a forked worker
        extra.append(Line2D([], [], color=_WIND_COLOR, marker=">", ms=7,
                            linestyle="-", label=wind_key))  # fmt: skip
    _vehicle_legend(fig, d.names, d.colors, d.lead, extra)
    return fig


def fig_height_above_ground(plan: Any) -> Figure:
    """Each vehicle's height above the exact terrain under it [m] against time (the raster
    itself over an elevation model), with the ground clearance and, when set,
    ``limits.max_agl_m`` as dashed limits."""
    d = prepare(plan)
    fig = _new_figure(d, "Height above ground of every vehicle", (9.0, 5.5), fixed=True)
    (ax,) = _time_axes(fig, 1, d, legend_rows=_legend_rows(len(d.names) + 2))
    extra = []
    if not d.hag:
        _note(ax, "no terrain in this plan")
    else:
        for i in _paths_lead_last(d):
            lead = i == d.lead
            _plot(ax, d.hag[i], color=d.colors[i], linewidth=2.0 if lead else 1.0,
                  zorder=3 if lead else 2, label=d.names[i])  # fmt: skip
        y = np.concatenate([s.y for s in d.hag])
        lo, hi = float(np.nanmin(y)), float(np.nanmax(y))
        worst = int(np.nanargmin([np.nanmin(s.y) for s in d.hag]))
        _note(ax, f"min {lo:.3g} m ({d.names[worst]}), max {hi:.3g} m")
        for value, label, color in ((d.ground_clearance_m, "ground clearance", "tab:brown"),
                                    (d.max_agl_m, "max above ground", "tab:red")):  # fmt: skip
            if math.isfinite(value):
                ax.axhline(value, color=color, linestyle="--", linewidth=1.2)
                extra.append(Line2D([], [], color=color, linestyle="--",
                                    label=f"{label} {value:g} m"))  # fmt: skip
                lo, hi = min(lo, value), max(hi, value)
        pad = 0.08 * max(hi - lo, 1e-6)
        ax.set_ylim(min(lo - pad, 0.0), hi + pad)  # the ground (0) in view
    _style(ax, "height above ground [m]")
    _vehicle_legend(fig, d.names, d.colors, d.lead, extra)
    return fig


_WIND_COLOR = "0.35"


def _topview_wind(ax: Axes, d: ReportData) -> str:
    """The horizontal wind at flight height as arrows; returns their legend label."""
    assert d.wind_arrows is not None  # the caller draws the arrows there are
    gx, gy, u, v, t_s, h_m = d.wind_arrows
    speed = np.hypot(u, v)
    top = float(speed.max())
    span = max(d.area[1] - d.area[0], d.area[3] - d.area[2])
    # the strongest arrow spans about one grid cell
    scale = top / (span / gx.shape[0]) if top > 0 else 1.0
    ax.quiver(gx, gy, u, v, color=_WIND_COLOR, angles="xy", scale_units="xy", scale=scale,
              width=0.0025, alpha=0.8, zorder=2)  # fmt: skip
    return f"wind at {t_s:.0f} s, {h_m:.1f} m AGL ({float(speed.min()):.2g}-{top:.2g} m/s)"


def fig_wind(plan: Any) -> Figure:
    """Wind at the leader (world components) and the wind speed each vehicle met [m/s]
    against time."""
    d = prepare(plan)
    title = f"Wind at the {d.names[d.lead]} and at each vehicle"
    fig = _new_figure(d, title, (9.0, 6.5), fixed=True)
    axs = _time_axes(fig, 2, d, legend_rows=0, right_in=1.1)
    if d.wind is None:
        _note(axs[0], "the wind is not known for this plan (no scenario)")
    else:
        for j, c in enumerate(("tab:blue", "tab:orange", "tab:green")):
            _plot(axs[0], d.wind[j], color=c, linewidth=1.2, label=f"w_{_AXES_XYZ[j]}")
        axs[0].legend(fontsize=_FS_LEGEND, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        if d.vehicle_wind_speed:
            for i in _paths_lead_last(d):
                lead = i == d.lead
                _plot(axs[1], d.vehicle_wind_speed[i], color=d.colors[i],
                      linewidth=1.6 if lead else 0.9, label=d.names[i])  # fmt: skip
        else:
            _plot(axs[1], d.wind[3], color="black", linewidth=1.3, label="|w|")
        axs[1].legend(fontsize=_FS_LEGEND, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        axs[1].set_ylim(bottom=0.0)
    _style(axs[0], "wind component [m/s]")
    _style(axs[1], "wind speed |w| [m/s]")
    return fig


# --------------------------------------------------------------------------- writing

#: File name -> figure function, in the order :func:`write_figures` writes them.
FIGURE_FILES: dict[str, Callable[[Any], Figure]] = {
    "fig3_controls.png": fig_controls,
    "fig4_attitude.png": fig_attitude,
    "fig5_formation_error.png": fig_formation_error,
    "fig6_positions.png": fig_positions,
    "fig7_height_above_ground.png": fig_height_above_ground,
    "view3d.png": fig_view3d,
    "topview.png": fig_topview,
    "wind.png": fig_wind,
}
#: ``savefig`` options of every PNG: no date or version (the same plan gives the same
#: bytes); zlib level 3, faster than Pillow's default 6 for files a few % larger
#: (view3d.png: 40 ms and 299 kB, level 6: 66 ms and 275 kB)
PNG_SAVE: dict[str, Any] = {"metadata": {"Software": None}, "pil_kwargs": {"compress_level": 3}}


def _render(d: ReportData, name: str, path: Path, dpi: int) -> Path:
    """Draw figure ``name`` of ``d`` and write it atomically to ``path``."""
    fig = FIGURE_FILES[name](d)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, **PNG_SAVE)
    finally:
        fig.clear()
    return path


# the figures that take longest on the seed (0.4-0.55 s of CPU each, the others 0.25-0.45 s)
_COSTLY = ("view3d.png", "topview.png", "fig3_controls.png", "fig5_formation_error.png")
_WORKER_DATA: ReportData | None = None


def _worker_init(d: ReportData) -> None:
    global _WORKER_DATA
    _WORKER_DATA = d


def _worker_render(name: str, path: Path, dpi: int) -> Path:
    assert _WORKER_DATA is not None, "the figure worker was started without data"
    return _render(_WORKER_DATA, name, path, dpi)


def default_workers() -> int:
    """Processes :func:`write_figures` draws in: 2 where the platform forks (Linux), else 1.

    The seven figures cost the same CPU time in one process or two (about 2.6 s for the
    seed, benchmarks/outputs.py --figure-workers 1 2), so two halve the wall time where two
    cores are free and cost nothing where they are not; a forked worker starts in
    milliseconds and inherits the prepared data without pickling.
    """
    if not sys.platform.startswith("linux"):
        return 1
    return max(1, min(2, len(os.sched_getaffinity(0))))


def write_figures(
    plan: Any, out_dir: str | os.PathLike[str], *, dpi: int = 120, workers: int | None = None
) -> list[Path]:
    """Render every figure of ``plan`` to PNG in ``out_dir`` (created if missing).

    Parameters
    ----------
    plan : plan or ReportData
        See :mod:`gpmform.report.prep` for the attributes read.
    dpi : int
        Resolution of the PNG files.
    workers : int, optional
        Processes to draw in (forked; default :func:`default_workers`); 1 draws here.

    Each file is written to a temporary name in ``out_dir`` and moved into place with
    :func:`os.replace`; if a figure fails, the others are still written, the first
    failure (in the order of :data:`FIGURE_FILES`) propagates, and no partial file is left.

    Returns
    -------
    list of Path
        The files written, in the order of :data:`FIGURE_FILES`.
    """
    return start_figures(plan, out_dir, dpi=dpi, workers=workers).result()


class FigureJob:
    """Figures being drawn in worker processes; :meth:`result` waits for them."""

    def __init__(self, pool: Any, futures: dict[int, Any] | None, results: list | None):
        self._pool, self._futures, self._results = pool, futures, results

    def result(self) -> list[Path]:
        """The files written, in the order of :data:`FIGURE_FILES` (the first failure raises)."""
        if self._results is None:
            try:
                fs = self._futures
                assert fs is not None  # a job without its results has its futures
                self._results = [fs[k].exception() or fs[k].result() for k in sorted(fs)]
            finally:
                self._pool.shutdown()
        for r in self._results:
            if isinstance(r, BaseException):
                raise r
        return list(self._results)


def start_figures(
    plan: Any, out_dir: str | os.PathLike[str], *, dpi: int = 120, workers: int | None = None
) -> FigureJob:
    """Start drawing the figures of :func:`write_figures` and return at once (with more
    than one worker; one worker draws them here before returning), so the caller writes
    its other outputs meanwhile."""
    d = prepare(plan)
    if not (isinstance(dpi, int) and dpi > 0):
        raise ValueError(f"dpi must be a positive integer (got {dpi!r})")
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1 (got {workers!r})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(name, out / name) for name in FIGURE_FILES]
    if n == 1:
        return FigureJob(None, None, [_attempt(_render, d, name, path, dpi) for name, path in jobs])
    ctx = multiprocessing.get_context("fork")
    # the fork context starts every worker at the first submit, from this thread
    ex = ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init, initargs=(d,))
    # the costliest first, so the workers finish together
    order = sorted(range(len(jobs)), key=lambda k: jobs[k][0] not in _COSTLY)
    return FigureJob(ex, {k: ex.submit(_worker_render, *jobs[k], dpi) for k in order}, None)


def _attempt(fn: Callable[..., Path], *args: Any) -> Path | Exception:
    """``fn(*args)``, or the exception it raised (so the other figures are still drawn)."""
    try:
        return fn(*args)
    except Exception as exc:
        return exc
