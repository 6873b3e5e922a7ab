"""Static figures of a plan: the seed's Figs. 3-6, a 3D view, a top view and the wind.

Every ``fig_*`` function takes a plan and returns a :class:`matplotlib.figure.Figure`
built without :mod:`matplotlib.pyplot`, so nothing global (current figure, backend, rc
state) leaks into the caller. :func:`write_figures` renders them all to PNG files, each
written to a temporary name in the output folder and moved into place with
:func:`os.replace`, so an interrupted run never leaves a half-written image.

The plan is duck-typed; the attributes read are (V vehicles, M dense samples):

===========================  ====================  ==========================================
``t``                        ndarray (M,)          time [s]
``vehicle_names``            list of str, (V,)     "leader" is the leader (else vehicle 0)
``states``                   ndarray (V, M, 12)    x, y, z [m], v [m/s], phi, theta, psi [rad],
                                                   their rates [rad/s]
``controls``                 ndarray (V, M, 4)     U1 [N], U2 pitch, U3 roll, U4 yaw [N·m]
``formation_error``          ndarray (V, M, 3)     p_leader - p_i - offset_i [m]
``control_bounds``           ndarray (4, 2)        lower, upper of U1..U4
``state_bounds``             ndarray (12, 2)       lower, upper (may be +-inf)
``formation_tolerance_m``    float                 per-axis formation tolerance [m]
``terrain``                  object                ``height(x, y)``, ``height_grid(xl, yl, n)``
``keepouts``                 sequence              items with ``x_m, y_m, radius_m``
``ceiling_m``                float                 flight ceiling [m]
``safety_distance_m``        float                 R_s added to each keep-out radius [m]
``start_m``, ``goal_m``      ndarray (3,)          leader start and goal [m]
``wind_world``               ndarray (M, 3)        wind at the leader [m/s]
``summary``                  dict                  status, formulation, solver, objective
===========================  ====================  ==========================================
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from gpmform._files import atomic_path

__all__ = [
    "FIGURE_FILES",
    "fig_attitude",
    "fig_controls",
    "fig_formation_error",
    "fig_positions",
    "fig_topview",
    "fig_view3d",
    "fig_wind",
    "write_figures",
]

# Font sizes [pt], set explicitly on each artist (not through rcParams, which are global).
_FS_SUPTITLE = 13
_FS_TITLE = 11
_FS_LABEL = 11
_FS_TICK = 9.5
_FS_LEGEND = 9
_FS_NOTE = 8.5

_LEADER_COLOR = "black"
_BOUND_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.1}
_CONTROL_LABELS = (
    "U1 thrust [N]",
    "U2 pitch moment [N·m]",
    "U3 roll moment [N·m]",
    "U4 yaw moment [N·m]",
)
_CONTROL_UNITS = ("N", "N·m", "N·m", "N·m")
_ANGLE_LABELS = ("roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]")
_AXES_XYZ = ("x", "y", "z")
# A bound is pulled into a panel's view only while the data keeps at least this fraction
# of its height (a ±0.67 N·m line next to a 1e-3 N·m signal would flatten it); bounds
# left out are named in a note in the panel.
_BOUND_MIN_DATA_FRACTION = 0.15
_SNAPSHOT_EVERY_S = 50.0
# matplotlib's "terrain" without its sea-level blues (the datum is land, not water)
_TERRAIN_CMAP = ListedColormap(colormaps["terrain"](np.linspace(0.22, 1.0, 256)), "land")


# --------------------------------------------------------------------------- helpers


def _validated(plan: Any) -> tuple[np.ndarray, list[str]]:
    """Check the shapes figures rely on; return (t, names). Raise ValueError naming the field."""
    t = np.asarray(plan.t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"plan.t must be a 1-D time grid with >= 2 samples (got shape {t.shape})")
    if not np.all(np.diff(t) > 0):
        raise ValueError("plan.t must be strictly increasing")
    names = [str(n) for n in plan.vehicle_names]
    n_v, n_t = len(names), t.size
    expect = {
        "states": (n_v, n_t, 12),
        "controls": (n_v, n_t, 4),
        "formation_error": (n_v, n_t, 3),
        "control_bounds": (4, 2),
        "state_bounds": (12, 2),
        "wind_world": (n_t, 3),
    }
    for field, shape in expect.items():
        got = np.shape(getattr(plan, field))
        if got != shape:
            raise ValueError(
                f"plan.{field} must have shape {shape} for {n_v} vehicles and {n_t} samples "
                f"(got {got}); check plan.vehicle_names and plan.t"
            )
    return t, names


def _leader_index(names: Sequence[str]) -> int:
    return names.index("leader") if "leader" in names else 0


def _vehicle_colors(names: Sequence[str]) -> list[str]:
    lead = _leader_index(names)
    cycle = [f"C{k}" for k in range(10)]
    out, k = [], 0
    for i in range(len(names)):
        if i == lead:
            out.append(_LEADER_COLOR)
        else:
            out.append(cycle[k % len(cycle)])
            k += 1
    return out


def _subtitle(plan: Any) -> str:
    """'transformed / ipopt · verified · J = 1.23e+04' from whatever summary keys exist."""
    s = getattr(plan, "summary", None) or {}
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


def _new_figure(plan: Any, title: str, figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    sub = _subtitle(plan)
    fig.suptitle(f"{title}\n{sub}" if sub else title, fontsize=_FS_SUPTITLE)
    return fig


def _style(ax: Axes, ylabel: str | None = None, xlabel: str | None = None) -> None:
    ax.grid(True, alpha=0.35, linewidth=0.6)
    ax.tick_params(labelsize=_FS_TICK)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=_FS_LABEL)
    if xlabel:
        ax.set_xlabel(xlabel, fontsize=_FS_LABEL)
    if ax.get_yscale() == "linear":
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 5), useMathText=True)
    ax.yaxis.get_offset_text().set_fontsize(_FS_TICK)


def _time_axes(fig: Figure, n: int, t: np.ndarray) -> list[Axes]:
    axs = list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    for ax in axs:
        ax.set_xlim(t[0], t[-1])
    axs[-1].set_xlabel("time t [s]", fontsize=_FS_LABEL)
    return axs


def _data_view(y: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.nanmin(y)), float(np.nanmax(y))
    span = hi - lo
    if span <= 0.0:
        span = max(abs(hi), 1e-9)
    return lo - 0.08 * span, hi + 0.08 * span


def _bounded_panel(
    ax: Axes, t: np.ndarray, y: np.ndarray, lo: float, hi: float, unit: str, fmt: str = ".3g"
) -> None:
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
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=min(len(handles), 6),
        fontsize=_FS_LEGEND,
        frameon=False,
    )


def _flight_area(plan: Any, names: Sequence[str]) -> tuple[tuple[float, float], ...]:
    """(xlim, ylim) covering every path, start/goal and keep-out, with a margin [m]."""
    st = np.asarray(plan.states, float)
    xs = [st[:, :, 0].ravel(), [plan.start_m[0], plan.goal_m[0]]]
    ys = [st[:, :, 1].ravel(), [plan.start_m[1], plan.goal_m[1]]]
    r_s = float(plan.safety_distance_m)
    for k in plan.keepouts:
        r = k.radius_m + r_s
        xs.append([k.x_m - r, k.x_m + r])
        ys.append([k.y_m - r, k.y_m + r])
    x = np.concatenate([np.asarray(a, float) for a in xs])
    y = np.concatenate([np.asarray(a, float) for a in ys])
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    margin = max(0.06 * max(x1 - x0, y1 - y0), 10.0)
    return (x0 - margin, x1 + margin), (y0 - margin, y1 + margin)


def _snapshot_indices(t: np.ndarray, every_s: float = _SNAPSHOT_EVERY_S) -> np.ndarray:
    times = np.arange(t[0], t[-1] + 1e-9, every_s)
    if t[-1] - times[-1] > 0.25 * every_s:
        times = np.append(times, t[-1])
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    return np.unique(idx)


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise."""
    pts = sorted(map(tuple, np.asarray(points, float)))
    if len(pts) <= 2:
        return np.asarray(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1])


# --------------------------------------------------------------------------- figures


def fig_controls(plan: Any) -> Figure:
    """The seed's Fig. 3: the leader's U1..U4 against time, bounds dashed.

    Returns
    -------
    Figure with 4 stacked axes (U1 [N]; U2, U3, U4 [N·m]).
    """
    t, names = _validated(plan)
    lead = _leader_index(names)
    u = np.asarray(plan.controls, float)[lead]
    ub = np.asarray(plan.control_bounds, float)
    fig = _new_figure(plan, f"Controls of the {names[lead]} (seed Fig. 3)", (9.0, 8.5))
    axs = _time_axes(fig, 4, t)
    for j, ax in enumerate(axs):
        ax.plot(t, u[:, j], color=_LEADER_COLOR, linewidth=1.4, label=f"U{j + 1}")
        _bounded_panel(ax, t, u[:, j], ub[j, 0], ub[j, 1], _CONTROL_UNITS[j])
        _style(ax, _CONTROL_LABELS[j])
    fig.legend(
        handles=[
            Line2D([], [], color=_LEADER_COLOR, linewidth=1.4, label=f"{names[lead]} control"),
            Line2D([], [], **_BOUND_STYLE, label="bound"),
        ],
        loc="outside lower center",
        ncol=2,
        fontsize=_FS_LEGEND,
        frameon=False,
    )
    return fig


def fig_attitude(plan: Any) -> Figure:
    """The seed's Fig. 4: the leader's roll, pitch and yaw [deg] against time, bounds dashed."""
    t, names = _validated(plan)
    lead = _leader_index(names)
    ang = np.degrees(np.asarray(plan.states, float)[lead, :, 6:9])
    sb = np.degrees(np.asarray(plan.state_bounds, float)[6:9])
    fig = _new_figure(plan, f"Attitude of the {names[lead]} (seed Fig. 4)", (9.0, 7.0))
    axs = _time_axes(fig, 3, t)
    for j, ax in enumerate(axs):
        ax.plot(t, ang[:, j], color=_LEADER_COLOR, linewidth=1.4)
        _bounded_panel(ax, t, ang[:, j], sb[j, 0], sb[j, 1], "deg", fmt=".4g")
        _style(ax, _ANGLE_LABELS[j])
    fig.legend(
        handles=[
            Line2D([], [], color=_LEADER_COLOR, linewidth=1.4, label=f"{names[lead]} attitude"),
            Line2D([], [], **_BOUND_STYLE, label="bound"),
        ],
        loc="outside lower center",
        ncol=2,
        fontsize=_FS_LEGEND,
        frameon=False,
    )
    return fig


def fig_formation_error(plan: Any) -> Figure:
    """The seed's Fig. 5 (y) with x and z: p_leader - p_i - offset_i per follower [m].

    One line per follower in each of the 3 panels, the ±tolerance band shaded.
    """
    t, names = _validated(plan)
    lead = _leader_index(names)
    err = np.asarray(plan.formation_error, float)
    tol = float(plan.formation_tolerance_m)
    colors = _vehicle_colors(names)
    followers = [i for i in range(len(names)) if i != lead]
    fig = _new_figure(plan, "Formation error per axis (seed Fig. 5: y)", (9.0, 7.5))
    axs = _time_axes(fig, 3, t)
    for j, ax in enumerate(axs):
        ax.axhspan(-tol, tol, color="tab:green", alpha=0.12, linewidth=0, label="tolerance")
        for b in (-tol, tol):
            ax.axhline(b, color="tab:green", linestyle="--", linewidth=0.9)
        for i in followers:
            ax.plot(t, err[i, :, j], color=colors[i], linewidth=1.2, label=names[i])
        worst = float(np.max(np.abs(err[followers, :, j]))) if followers else 0.0
        lim = max(1.25 * tol, 1.1 * worst)
        ax.set_ylim(-lim, lim)
        _note(ax, f"max |e_{_AXES_XYZ[j]}| = {worst:.3g} m (tolerance {tol:g} m)")
        _style(ax, f"e_{_AXES_XYZ[j]} [m]")
    band = Line2D([], [], color="tab:green", alpha=0.5, linewidth=6, label=f"±{tol:g} m tolerance")
    _vehicle_legend(
        fig, [names[i] for i in followers], [colors[i] for i in followers], None, [band]
    )
    return fig


def fig_positions(plan: Any) -> Figure:
    """The seed's Fig. 6: x, y, z of every vehicle against time [m], the ceiling on z."""
    t, names = _validated(plan)
    lead = _leader_index(names)
    st = np.asarray(plan.states, float)
    colors = _vehicle_colors(names)
    fig = _new_figure(plan, "Positions of all vehicles (seed Fig. 6)", (9.0, 8.0))
    axs = _time_axes(fig, 3, t)
    for j, ax in enumerate(axs):
        for i in range(len(names)):
            ax.plot(
                t,
                st[i, :, j],
                color=colors[i],
                linewidth=2.2 if i == lead else 1.0,
                zorder=3 if i == lead else 2,
                label=names[i],
            )
        _style(ax, f"{_AXES_XYZ[j]} [m]")
    ceiling = float(plan.ceiling_m)
    extra = []
    axs[2].axhline(ceiling, color="tab:red", linestyle="--", linewidth=1.2)
    extra.append(Line2D([], [], color="tab:red", linestyle="--", label=f"ceiling {ceiling:g} m"))
    ground = np.asarray(plan.terrain.height(st[lead, :, 0], st[lead, :, 1]), float)
    axs[2].fill_between(t, np.minimum(ground.min(), 0.0), ground, color="tab:brown", alpha=0.25)
    extra.append(
        Line2D([], [], color="tab:brown", alpha=0.5, linewidth=6, label="terrain under leader")
    )
    z_top = max(ceiling, float(st[:, :, 2].max()))
    z_bot = min(0.0, float(ground.min()), float(st[:, :, 2].min()))
    axs[2].set_ylim(z_bot, z_top + 0.08 * (z_top - z_bot))
    _vehicle_legend(fig, names, colors, lead, extra)
    return fig


def fig_view3d(plan: Any, *, n_grid: int = 80) -> Figure:
    """3D view: terrain surface, keep-out cylinders to the ceiling, every path, start/goal.

    Parameters
    ----------
    n_grid : int
        Terrain samples per side (``n_grid`` x ``n_grid``).
    """
    t, names = _validated(plan)
    lead = _leader_index(names)
    st = np.asarray(plan.states, float)
    colors = _vehicle_colors(names)
    (x0, x1), (y0, y1) = _flight_area(plan, names)
    gx, gy, gz = plan.terrain.height_grid((x0, x1), (y0, y1), n_grid)
    gz = np.asarray(gz, float)
    ceiling = float(plan.ceiling_m)

    fig = _new_figure(plan, "3D view: paths over the terrain", (11.0, 7.5))
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.plot_surface(
        gx,
        gy,
        gz,
        cmap=_TERRAIN_CMAP,
        rcount=n_grid,
        ccount=n_grid,
        alpha=0.6,
        linewidth=0,
        antialiased=False,
        zorder=1,
    )
    z_lo = float(min(gz.min(), 0.0))
    th = np.linspace(0.0, 2.0 * np.pi, 49)
    for k in plan.keepouts:
        cx, cy = k.x_m + k.radius_m * np.cos(th), k.y_m + k.radius_m * np.sin(th)
        zz = np.array([z_lo, ceiling])
        ax.plot_surface(
            np.tile(cx, (2, 1)),
            np.tile(cy, (2, 1)),
            np.repeat(zz[:, None], th.size, axis=1),
            color="tab:red",
            alpha=0.18,
            linewidth=0,
            zorder=2,
        )
        for z in zz:
            ax.plot(cx, cy, np.full_like(cx, z), color="tab:red", linewidth=0.9, zorder=2)
    order = [i for i in range(len(names)) if i != lead] + [lead]
    for i in order:
        ax.plot(
            st[i, :, 0],
            st[i, :, 1],
            st[i, :, 2],
            color=colors[i],
            linewidth=2.6 if i == lead else 1.0,
            zorder=4 if i == lead else 3,
        )
    s, g = np.asarray(plan.start_m, float), np.asarray(plan.goal_m, float)
    ax.scatter(*s, marker="o", s=60, color="tab:green", edgecolor="black", zorder=5)
    ax.scatter(*g, marker="*", s=160, color="gold", edgecolor="black", zorder=5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    z_hi = float(max(gz.max(), ceiling, st[:, :, 2].max()))
    ax.set_zlim(z_lo, z_hi)
    ax.set_box_aspect((1.0, (y1 - y0) / (x1 - x0), 0.35))
    ax.view_init(elev=32, azim=-120)
    ax.set_xlabel("x [m]", fontsize=_FS_LABEL, labelpad=8)
    ax.set_ylabel("y [m]", fontsize=_FS_LABEL, labelpad=8)
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("z [m]", fontsize=_FS_LABEL, labelpad=6, rotation=90)
    ax.tick_params(labelsize=_FS_TICK)
    extra = [
        Line2D([], [], color="tab:red", alpha=0.6, linewidth=6, label="keep-out (to ceiling)"),
        Line2D([], [], marker="o", linestyle="", color="tab:green", mec="black", label="start"),
        Line2D([], [], marker="*", linestyle="", color="gold", mec="black", ms=12, label="goal"),
    ]
    _vehicle_legend(fig, names, colors, lead, extra)
    return fig


def fig_topview(plan: Any, *, n_grid: int = 160) -> Figure:
    """Top view: terrain height filled, keep-out circles and R_s-inflated circles (dashed),
    every path, formation snapshots about every 50 s, start/goal; equal aspect.

    Draws exactly two :class:`~matplotlib.patches.Circle` patches per keep-out.
    """
    t, names = _validated(plan)
    lead = _leader_index(names)
    st = np.asarray(plan.states, float)
    colors = _vehicle_colors(names)
    (x0, x1), (y0, y1) = _flight_area(plan, names)
    gx, gy, gz = plan.terrain.height_grid((x0, x1), (y0, y1), n_grid)
    r_s = float(plan.safety_distance_m)

    fig = _new_figure(plan, "Top view: paths, keep-outs and formation snapshots", (9.5, 9.0))
    ax = fig.add_subplot()
    cf = ax.contourf(gx, gy, gz, levels=20, cmap=_TERRAIN_CMAP, alpha=0.85)
    cb = fig.colorbar(cf, ax=ax, shrink=0.85, pad=0.02)
    cb.set_label("terrain height [m]", fontsize=_FS_LABEL)
    cb.ax.tick_params(labelsize=_FS_TICK)
    for k in plan.keepouts:
        ax.add_patch(
            Circle((k.x_m, k.y_m), k.radius_m, fc="tab:red", ec="darkred", alpha=0.35, lw=1.2)
        )
        ax.add_patch(
            Circle((k.x_m, k.y_m), k.radius_m + r_s, fill=False, ec="darkred", ls="--", lw=1.0)
        )
    order = [i for i in range(len(names)) if i != lead] + [lead]
    for i in order:
        ax.plot(
            st[i, :, 0],
            st[i, :, 1],
            color=colors[i],
            linewidth=2.2 if i == lead else 0.9,
            zorder=4 if i == lead else 3,
        )
    for m in _snapshot_indices(t):
        pts = st[:, m, :2]
        hull = _hull(pts)
        if len(hull) >= 3:
            ax.add_patch(
                Polygon(hull, closed=True, fc="white", ec="navy", alpha=0.8, lw=1.6, zorder=5)
            )
        ax.scatter(pts[:, 0], pts[:, 1], s=14, c=colors, zorder=6, ec="white", linewidths=0.4)
        ax.annotate(
            f"{t[m]:.0f} s",
            xy=(pts[lead, 0], pts[lead, 1]),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=_FS_NOTE,
            color="navy",
            zorder=7,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
        )
    s, g = np.asarray(plan.start_m, float), np.asarray(plan.goal_m, float)
    ax.plot(s[0], s[1], "o", ms=9, color="tab:green", mec="black", zorder=8)
    ax.plot(g[0], g[1], "*", ms=15, color="gold", mec="black", zorder=8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    _style(ax, "y [m]", "x [m]")
    extra = [
        Line2D([], [], color="tab:red", alpha=0.5, linewidth=6, label="keep-out"),
        Line2D([], [], color="darkred", ls="--", label=f"keep-out + R_s ({r_s:g} m)"),
        Line2D([], [], color="navy", label=f"formation every {_SNAPSHOT_EVERY_S:g} s"),
        Line2D([], [], marker="o", linestyle="", color="tab:green", mec="black", label="start"),
        Line2D([], [], marker="*", linestyle="", color="gold", mec="black", ms=12, label="goal"),
    ]
    _vehicle_legend(fig, names, colors, lead, extra)
    return fig


def fig_wind(plan: Any) -> Figure:
    """Wind at the leader: world components and magnitude [m/s] against time."""
    t, names = _validated(plan)
    w = np.asarray(plan.wind_world, float)
    fig = _new_figure(plan, f"Wind at the {names[_leader_index(names)]}", (9.0, 6.5))
    axs = _time_axes(fig, 2, t)
    for j, c in enumerate(("tab:blue", "tab:orange", "tab:green")):
        axs[0].plot(t, w[:, j], color=c, linewidth=1.2, label=f"w_{_AXES_XYZ[j]}")
    axs[0].legend(fontsize=_FS_LEGEND, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _style(axs[0], "wind component [m/s]")
    axs[1].plot(t, np.linalg.norm(w, axis=1), color="black", linewidth=1.3, label="|w|")
    axs[1].legend(fontsize=_FS_LEGEND, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    axs[1].set_ylim(bottom=0.0)
    _style(axs[1], "wind speed |w| [m/s]")
    return fig


# --------------------------------------------------------------------------- writing

#: File name -> figure function, in the order :func:`write_figures` writes them.
FIGURE_FILES: dict[str, Callable[[Any], Figure]] = {
    "fig3_controls.png": fig_controls,
    "fig4_attitude.png": fig_attitude,
    "fig5_formation_error.png": fig_formation_error,
    "fig6_positions.png": fig_positions,
    "view3d.png": fig_view3d,
    "topview.png": fig_topview,
    "wind.png": fig_wind,
}


def _save_atomic(fig: Figure, path: Path, dpi: int) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)


def write_figures(plan: Any, out_dir: str | os.PathLike[str], *, dpi: int = 120) -> list[Path]:
    """Render every figure of ``plan`` to PNG in ``out_dir`` (created if missing).

    Each file is written to a temporary name in ``out_dir`` and moved into place with
    :func:`os.replace`; if a figure fails, the exception propagates, the files already
    written stay, and no partial file is left.

    Returns
    -------
    list of Path
        The files written, in the order of :data:`FIGURE_FILES`.
    """
    _validated(plan)
    if not (isinstance(dpi, int) and dpi > 0):
        raise ValueError(f"dpi must be a positive integer (got {dpi!r})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in FIGURE_FILES.items():
        fig = make(plan)
        try:
            _save_atomic(fig, out / name, dpi)
        finally:
            fig.clear()
        written.append(out / name)
    return written
