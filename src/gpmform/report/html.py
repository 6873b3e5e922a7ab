"""``report.html``: one self-contained, offline, interactive page of a plan directory.

:func:`write_report` reads what ``gpmform plan`` wrote into ``DIR`` (see
:mod:`gpmform.report.plandir`) and writes ``DIR/report.html`` with Plotly's JavaScript
embedded (no network needed to open it):

- a header with the status and the key numbers of ``summary.json``;
- the verification table with pass/fail marks;
- a 3D view: terrain surface, keep-out cylinders (and the R_s margin at the ceiling), the
  ceiling (toggle in the legend), every vehicle's path, start and goal, and the formation
  with the wind arrow at the leader, moved by a time slider and a play button;
- linked 2D plots over time (zooming one zooms all; the slider's time is marked on each, a
  click on any of them moves the 3D view to that time): the wind at the leader, the
  leader's controls U1..U4 (the seed's Fig. 3), its attitude (Fig. 4), the formation
  errors (Fig. 5) and the positions (Fig. 6);
- the Monte Carlo envelopes when ``DIR/montecarlo.json`` is present.

``montecarlo.json`` schema read here (written by ``gpmform simulate``; everything optional,
anything unreadable is named in a note instead of failing the report)::

    {
      "t": [...],                              # (K,) time [s]; else the plan's t is used
      "formation_error_envelope": {            # any key ending in "_envelope" is plotted
        "mean": [...], "p95": [...], "max": [...]   # (K,) each, [m]; a (V, K) list of
      },                                            # lists is reduced by max over rows
      "runs": 100,                             # top-level numbers are listed in a table,
      "share_keeping_all_constraints": 0.97,   # as are the numbers of an object one level
      "share_keeping": {"ceiling": 1.0},       # down ("share_keeping.ceiling") and of a
      "summary": {"...": 0.0},                 # "summary" object
      "distribution": {                        # a table: metric x statistic over the runs
        "max_formation_error_m": {"mean": 0.02, "p95": 0.05, "max": 0.08}
      }
    }

Ignored: ``per_run``, ``settings``, ``failures``. ``null`` entries of a series are gaps.

Envelope names ending in ``_m`` or starting with ``formation``/``tracking``/``position``
are drawn in metres, with the formation tolerance as a dashed line for the formation error.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gpmform._files import atomic_path

from .plandir import PlanDir, load_plan_dir

__all__ = ["write_report", "read_montecarlo", "report_html"]

_MAX_PATH_POINTS = 1500  # per 3D path
_N_FRAMES = 120  # animation frames of the 3D view
_COLORS = ("#000000", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
           "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
_CONFIG = {"displaylogo": False, "responsive": True}
_TS_IDS = ("ts-wind", "ts-controls", "ts-attitude", "ts-formation", "ts-positions", "ts-mc")


# ---------------------------------------------------------------------- public
def write_report(plan_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write ``report.html`` for a plan directory; return its path.

    Parameters
    ----------
    plan_dir : str or Path
        A folder written by ``gpmform plan`` (or :meth:`gpmform.Plan.write`).
    out : str or Path, optional
        The HTML file; default ``plan_dir/report.html``.

    Raises
    ------
    PlanDirError
        A required file of the plan folder is missing or malformed.
    """
    pd = load_plan_dir(plan_dir)
    target = Path(out) if out is not None else pd.path / "report.html"
    text = report_html(pd)
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target


def report_html(pd: PlanDir) -> str:
    """The report page of a loaded plan directory, as one HTML string."""
    from plotly.offline import get_plotlyjs

    mc, mc_notes = read_montecarlo(pd.path / "montecarlo.json")
    notes = [*pd.notes, *mc_notes]
    figs: list[tuple[str, str, str, Any]] = [
        ("view3d", "3D flight view", _VIEW3D_HELP, _fig_view3d(pd)),
        ("ts-wind", "Wind at the leader", "", _fig_wind(pd)),
        ("ts-controls", "Leader's controls (seed Fig. 3)", "", _fig_controls(pd)),
        ("ts-attitude", "Leader's attitude (seed Fig. 4)", "", _fig_attitude(pd)),
        ("ts-formation", "Formation errors (seed Fig. 5)", _FORMATION_HELP, _fig_formation(pd)),
        ("ts-positions", "Positions (seed Fig. 6)", "", _fig_positions(pd)),
    ]
    if mc is not None:
        figs.append(("ts-mc", "Monte Carlo envelopes", _mc_help(mc), _fig_montecarlo(pd, mc)))
    parts = []
    for div_id, title, helptext, fig in figs:
        if fig is None:
            continue
        parts.append(
            f"<section><h2>{html.escape(title)}</h2>"
            + (f'<p class="help">{helptext}</p>' if helptext else "")
            + fig.to_html(
                full_html=False,
                include_plotlyjs=False,
                div_id=div_id,
                config=_CONFIG,
                auto_play=False,
            )
            + "</section>"
        )
    s = pd.summary
    title = f"gpmform report: {s.get('scenario', pd.path.name)}"
    body = (
        _header_html(pd)
        + _notes_html(notes)
        + parts[0]
        + _checks_html(s)
        + (_mc_table_html(mc) if mc is not None else "")
        + "".join(parts[1:])
        + _footer_html(pd)
    )
    return _PAGE.format(
        title=html.escape(str(title)),
        css=_CSS,
        plotlyjs=get_plotlyjs(),
        body=body,
        link_js=_LINK_JS.replace("__TS_IDS__", json.dumps(list(_TS_IDS))),
    )


def read_montecarlo(path: str | Path) -> tuple[dict[str, Any] | None, list[str]]:
    """Read ``montecarlo.json`` tolerantly (schema in the module docstring).

    Returns
    -------
    mc : dict or None
        ``{"t": ndarray (K,) or None, "envelopes": {name: {stat: ndarray (K,)}},
        "scalars": {name: float}}``; None when the file is absent or unusable.
    notes : list of str
        What was skipped and why.
    """
    f = Path(path)
    if not f.is_file():
        return None, []
    try:
        raw = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, [f"{f.name} could not be read ({exc}); Monte Carlo results left out"]
    if not isinstance(raw, dict):
        return None, [f"{f.name} is not a JSON object; Monte Carlo results left out"]
    notes: list[str] = []
    t = _series(raw.get("t"))
    if raw.get("t") is not None and t is None:
        notes.append(f"{f.name}: 't' is not a list of numbers; plotted against the plan's time")
    envelopes: dict[str, dict[str, np.ndarray]] = {}
    for key, val in raw.items():
        if not key.endswith("_envelope"):
            continue
        if not isinstance(val, dict):
            notes.append(f"{f.name}: {key} is not an object of series; skipped")
            continue
        env = {}
        for stat, series in val.items():
            arr = _series(series)
            if arr is None:
                if not isinstance(series, int | float):
                    notes.append(f"{f.name}: {key}.{stat} is not a list of numbers; skipped")
                continue
            env[str(stat)] = arr
        if env:
            envelopes[key[: -len("_envelope")]] = env
    scalars: dict[str, float] = {}
    skip = {"t", "per_run", "settings", "failures", "distribution", "summary"}
    for prefix, src in (("", raw), ("", raw.get("summary"))):
        if not isinstance(src, dict):
            continue
        for key, val in src.items():
            if key in skip or key.endswith("_envelope"):
                continue
            if isinstance(val, dict):  # one level of nesting: share_keeping.<constraint>
                for k2, v2 in val.items():
                    if _is_number(v2):
                        scalars[f"{prefix}{key}.{k2}"] = float(v2)
            elif _is_number(val):
                scalars[f"{prefix}{key}"] = float(val)
    dist: dict[str, dict[str, float]] = {}
    if isinstance(raw.get("distribution"), dict):
        for metric, stats in raw["distribution"].items():
            if isinstance(stats, dict):
                row = {str(k): float(v) for k, v in stats.items() if _is_number(v)}
                if row:
                    dist[str(metric)] = row
    if not envelopes and not scalars and not dist:
        notes.append(f"{f.name} holds no *_envelope series and no numbers; nothing to show")
        return None, notes
    return {"t": t, "envelopes": envelopes, "scalars": scalars, "distribution": dist}, notes


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and (isinstance(v, bool) or math.isfinite(v))


def _series(v: Any) -> np.ndarray | None:
    """A list of numbers (or a list of equal-length lists: max over rows) as (K,) floats."""
    if not isinstance(v, list) or not v:
        return None
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.ndim == 2:
        a = np.nanmax(a, axis=0)
    return a if a.ndim == 1 else None


# ---------------------------------------------------------------------- figures
def _go():
    import plotly.graph_objects as go

    return go


def _f32(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _colors(pd: PlanDir) -> list[str]:
    lead = pd.leader_index
    out, k = [], 1
    for i in range(len(pd.vehicle_names)):
        if i == lead:
            out.append(_COLORS[0])
        else:
            out.append(_COLORS[1 + (k - 1) % (len(_COLORS) - 1)])
            k += 1
    return out


def _extent(pd: PlanDir) -> tuple[float, float, float, float]:
    p = pd.states[:, :, 0:2].reshape(-1, 2)
    x0, y0 = np.min(p, axis=0)
    x1, y1 = np.max(p, axis=0)
    for k in pd.keepouts:
        r = k.radius_m + pd.safety_distance_m
        x0, x1 = min(x0, k.x_m - r), max(x1, k.x_m + r)
        y0, y1 = min(y0, k.y_m - r), max(y1, k.y_m + r)
    span = max(x1 - x0, y1 - y0, 10.0)
    pad = 0.08 * span
    # keep the plot from becoming a sliver: each side at least 30 % of the larger one
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hx = max((x1 - x0) / 2 + pad, 0.15 * span + pad)
    hy = max((y1 - y0) / 2 + pad, 0.15 * span + pad)
    return cx - hx, cx + hx, cy - hy, cy + hy


def _frame_indices(m: int) -> np.ndarray:
    return np.unique(np.linspace(0, m - 1, min(m, _N_FRAMES)).round().astype(int))


def _fig_view3d(pd: PlanDir):
    go = _go()
    x0, x1, y0, y1 = _extent(pd)
    traces: list[Any] = []
    z_top = float(np.nanmax(pd.states[:, :, 2]))
    if pd.terrain is not None:
        n = 120
        gx, gy, gz = pd.terrain.height_grid((x0, x1), (y0, y1), n)
        traces.append(
            go.Surface(
                x=_f32(gx[0]),
                y=_f32(gy[:, 0]),
                z=_f32(gz),
                colorscale="Earth",
                opacity=0.85,
                showscale=True,
                colorbar={"title": {"text": "terrain [m]"}, "len": 0.5, "x": 1.0},
                name="terrain",
                hovertemplate="x %{x:.0f} m<br>y %{y:.0f} m<br>terrain %{z:.1f} m<extra></extra>",
            )
        )
        z_top = max(z_top, float(np.max(gz)))
    ceiling = pd.ceiling_m
    theta = np.linspace(0, 2 * np.pi, 48)
    for j, k in enumerate(pd.keepouts):
        h = max(ceiling if math.isfinite(ceiling) else z_top, 1.0) * 1.15
        cx = k.x_m + k.radius_m * np.cos(theta)
        cy = k.y_m + k.radius_m * np.sin(theta)
        traces.append(
            go.Surface(
                x=_f32(np.vstack([cx, cx])),
                y=_f32(np.vstack([cy, cy])),
                z=_f32(np.vstack([np.zeros_like(cx), np.full_like(cx, h)])),
                colorscale=[[0, "#d62728"], [1, "#d62728"]],
                showscale=False,
                opacity=0.35,
                name="keep-out cylinder",
                legendgroup="keepout",
                showlegend=j == 0,
                hovertemplate=f"keep-out {j}: radius {k.radius_m:.1f} m<extra></extra>",
            )
        )
        r = k.radius_m + pd.safety_distance_m
        traces.append(
            go.Scatter3d(
                x=_f32(k.x_m + r * np.cos(theta)),
                y=_f32(k.y_m + r * np.sin(theta)),
                z=_f32(np.full_like(theta, ceiling if math.isfinite(ceiling) else 0.0)),
                mode="lines",
                line={"color": "#d62728", "dash": "dash", "width": 3},
                name="keep-out + R_s",
                legendgroup="keepout",
                showlegend=j == 0,
                hoverinfo="skip",
            )
        )
    if math.isfinite(ceiling):
        traces.append(
            go.Surface(
                x=_f32([x0, x1]),
                y=_f32([y0, y1]),
                z=_f32(np.full((2, 2), ceiling)),
                colorscale=[[0, "#9ecae1"], [1, "#9ecae1"]],
                showscale=False,
                opacity=0.25,
                name=f"ceiling {ceiling:g} m",
                showlegend=True,
                visible="legendonly",
                hoverinfo="skip",
            )
        )
    colors = _colors(pd)
    m = pd.t.size
    stride = max(1, int(math.ceil(m / _MAX_PATH_POINTS)))
    sel = np.r_[np.arange(0, m, stride), m - 1]
    for i, name in enumerate(pd.vehicle_names):
        p = pd.states[i, sel, 0:3]
        traces.append(
            go.Scatter3d(
                x=_f32(p[:, 0]),
                y=_f32(p[:, 1]),
                z=_f32(p[:, 2]),
                mode="lines",
                line={"color": colors[i], "width": 5 if i == pd.leader_index else 3},
                name=name,
                customdata=_f32(pd.t[sel]),
                hovertemplate=f"{name}<br>t %{{customdata:.1f}} s<br>x %{{x:.1f}} m<br>"
                "y %{y:.1f} m<br>z %{z:.2f} m<extra></extra>",
            )
        )
    lead = pd.states[pd.leader_index, :, 0:3]
    traces.append(
        go.Scatter3d(
            x=_f32([lead[0, 0], pd.goal_m[0]]),
            y=_f32([lead[0, 1], pd.goal_m[1]]),
            z=_f32([lead[0, 2], pd.goal_m[2]]),
            mode="markers+text",
            marker={"size": 5, "color": ["#2ca02c", "#d62728"], "symbol": "diamond"},
            text=["start", "goal"],
            textposition="top center",
            name="start / goal",
            hoverinfo="text",
        )
    )
    # the moving parts: the formation and the wind arrow (updated by the frames)
    idx = _frame_indices(m)
    wind = pd.wind_world
    span = max(x1 - x0, y1 - y0)
    wscale = 0.02 * span  # metres of arrow per m/s
    i_form = len(traces)
    traces.append(_formation_trace(go, pd, idx[0], colors))
    traces.append(_wind_trace(go, lead[idx[0]], wind[idx[0]], wscale))
    frames = [
        go.Frame(
            name=f"{pd.t[k]:.2f}",
            data=[_formation_trace(go, pd, k, colors), _wind_trace(go, lead[k], wind[k], wscale)],
            traces=[i_form, i_form + 1],
        )
        for k in idx
    ]
    steps = [
        {
            "label": f"{pd.t[k]:.1f}",
            "method": "animate",
            "args": [
                [f"{pd.t[k]:.2f}"],
                {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                 "transition": {"duration": 0}},
            ],
        }
        for k in idx
    ]  # fmt: skip
    dz = z_top - min(0.0, float(np.nanmin(pd.states[:, :, 2])))
    fig = go.Figure(data=traces, frames=frames)
    fig.update_layout(
        height=720,
        margin={"l": 0, "r": 0, "t": 10, "b": 0},
        legend={"x": 0.01, "y": 0.98, "bgcolor": "rgba(255,255,255,0.7)"},
        scene={
            "xaxis": {"title": {"text": "x [m]"}, "range": [x0, x1]},
            "yaxis": {"title": {"text": "y [m]"}, "range": [y0, y1]},
            "zaxis": {"title": {"text": "z [m]"}, "range": [0, max(dz, 1.0) * 1.05]},
            "aspectmode": "manual",
            "aspectratio": {"x": 1.0, "y": (y1 - y0) / (x1 - x0), "z": 0.35},
            "camera": {"eye": {"x": -0.95, "y": -1.1, "z": 0.6}},
            "domain": {"x": [0.0, 1.0], "y": [0.08, 1.0]},
        },
        updatemenus=[
            {
                "type": "buttons",
                "showactive": False,
                "x": 0.02,
                "y": 0.02,
                "xanchor": "left",
                "yanchor": "bottom",
                "direction": "left",
                "pad": {"r": 10, "t": 10},
                "buttons": [
                    {
                        "label": "▶ play",
                        "method": "animate",
                        "args": [
                            None,
                            {
                                "frame": {"duration": 80, "redraw": True},
                                "fromcurrent": True,
                                "transition": {"duration": 0},
                                "mode": "immediate",
                            },
                        ],
                    },
                    {
                        "label": "❚❚ pause",
                        "method": "animate",
                        "args": [
                            [None],
                            {
                                "frame": {"duration": 0, "redraw": False},
                                "mode": "immediate",
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                ],
            }
        ],  # fmt: skip
        sliders=[
            {
                "active": 0,
                "x": 0.18,
                "len": 0.8,
                "y": 0.02,
                "yanchor": "bottom",
                "pad": {"t": 10, "b": 10},
                "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True},
                "steps": steps,
            }
        ],
    )
    return fig


def _formation_trace(go, pd: PlanDir, k: int, colors: list[str]):
    p = pd.states[:, k, 0:3]
    return go.Scatter3d(
        x=_f32(p[:, 0]),
        y=_f32(p[:, 1]),
        z=_f32(p[:, 2]),
        mode="markers",
        marker={"size": 6, "color": colors, "line": {"color": "white", "width": 1}},
        name="formation",
        text=pd.vehicle_names,
        hovertemplate=f"%{{text}} at t = {pd.t[k]:.1f} s<extra></extra>",
    )


def _wind_trace(go, p: np.ndarray, w: np.ndarray, scale: float):
    w = np.nan_to_num(np.asarray(w, dtype=float))
    q = p + scale * w
    return go.Scatter3d(
        x=_f32([p[0], q[0]]),
        y=_f32([p[1], q[1]]),
        z=_f32([p[2], q[2]]),
        mode="lines+markers",
        line={"color": "#17becf", "width": 6},
        marker={"size": [0, 4], "color": "#17becf", "symbol": "diamond"},
        name=f"wind at leader ({scale:.2g} m per m/s)",
        hovertemplate=f"wind {np.linalg.norm(w):.2f} m/s<extra></extra>",
    )


def _ts_layout(fig, rows: int, height_per_row: int = 170) -> None:
    fig.update_layout(
        height=80 + rows * height_per_row,
        margin={"l": 70, "r": 20, "t": 30, "b": 40},
        hovermode="x unified",
        legend={"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 0},
        shapes=[
            {
                "type": "line",
                "xref": "x",
                "yref": "paper",
                "x0": 0,
                "x1": 0,
                "y0": 0,
                "y1": 1,
                "line": {"color": "rgba(214,39,40,0.7)", "width": 1.5, "dash": "dot"},
                "name": "cursor",
            }
        ],
    )
    fig.update_xaxes(title_text="t [s]", row=rows, col=1)


def _subplots(rows: int, titles: tuple[str, ...]):
    from plotly.subplots import make_subplots

    return make_subplots(
        rows=rows, cols=1, shared_xaxes=True, vertical_spacing=0.06, subplot_titles=titles
    )


def _fig_wind(pd: PlanDir):
    go = _go()
    w = pd.wind_world
    if not np.any(np.isfinite(w)):
        return None
    fig = _subplots(1, ())
    t = _f32(pd.t)
    for j, (lab, col) in enumerate(zip("xyz", ("#1f77b4", "#ff7f0e", "#2ca02c"), strict=True)):
        fig.add_trace(go.Scatter(x=t, y=_f32(w[:, j]), name=f"V_w,{lab}", line={"color": col}))
    fig.add_trace(
        go.Scatter(x=t, y=_f32(np.linalg.norm(w, axis=1)), name="|V_w|", line={"color": "black"})
    )
    fig.update_yaxes(title_text="wind [m/s]")
    _ts_layout(fig, 1, 260)
    return fig


def _bound_lines(fig, go, t, lo: float, hi: float, row: int, show: bool) -> None:
    for b in (lo, hi):
        if math.isfinite(b):
            fig.add_trace(
                go.Scatter(
                    x=[float(t[0]), float(t[-1])],
                    y=[b, b],
                    mode="lines",
                    line={"color": "#d62728", "dash": "dash", "width": 1},
                    name="bound",
                    legendgroup="bound",
                    showlegend=show and b == lo,
                    hoverinfo="skip",
                    visible="legendonly" if not show else True,
                ),
                row=row,
                col=1,
            )


def _fig_controls(pd: PlanDir):
    go = _go()
    labels = ("U1 thrust [N]", "U2 pitch [N·m]", "U3 roll [N·m]", "U4 yaw [N·m]")
    fig = _subplots(4, labels)
    t = _f32(pd.t)
    u = pd.controls[pd.leader_index]
    cb = pd.control_bounds
    for j in range(4):
        fig.add_trace(
            go.Scatter(x=t, y=_f32(u[:, j]), name=labels[j].split(" [")[0],
                       line={"color": _COLORS[0]}, showlegend=False),
            row=j + 1, col=1,
        )  # fmt: skip
        _bound_lines(fig, go, t, float(cb[j, 0]), float(cb[j, 1]), j + 1, j == 0)
        fig.update_yaxes(title_text=labels[j].split(" ", 1)[0] + " " + labels[j].split(" ")[-1],
                         row=j + 1, col=1)  # fmt: skip
    # a ±0.67 N·m bound next to a 1e-3 N·m moment would flatten it: autoscale to the data
    fig.update_yaxes(autorange=True)
    _ts_layout(fig, 4)
    return fig


def _fig_attitude(pd: PlanDir):
    go = _go()
    labels = ("roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]")
    fig = _subplots(3, labels)
    t = _f32(pd.t)
    x = pd.states[pd.leader_index]
    sb = pd.state_bounds
    for j in range(3):
        fig.add_trace(
            go.Scatter(x=t, y=_f32(np.degrees(x[:, 6 + j])), name=labels[j],
                       line={"color": _COLORS[0]}, showlegend=False),
            row=j + 1, col=1,
        )  # fmt: skip
        lo, hi = np.degrees(sb[6 + j])
        _bound_lines(fig, go, t, float(lo), float(hi), j + 1, False)
        fig.update_yaxes(title_text=labels[j].split(" ")[0] + " [deg]", row=j + 1, col=1)
    _ts_layout(fig, 3)
    return fig


def _fig_formation(pd: PlanDir):
    go = _go()
    labels = ("x error [m]", "y error [m]", "z error [m]")
    fig = _subplots(3, labels)
    t = _f32(pd.t)
    e = pd.formation_error
    # trajectory.csv keeps 10 significant digits: below that the error is rounding noise
    floor = 1e-8 * max(1.0, float(np.nanmax(np.abs(pd.states[:, :, 0:3]))))
    e = np.where(np.abs(e) < floor, 0.0, e)
    colors = _colors(pd)
    tol = pd.formation_tolerance_m
    for j in range(3):
        for i, name in enumerate(pd.vehicle_names):
            if i == pd.leader_index:
                continue
            fig.add_trace(
                go.Scatter(x=t, y=_f32(e[i, :, j]), name=name, legendgroup=name,
                           showlegend=j == 0, line={"color": colors[i]}),
                row=j + 1, col=1,
            )  # fmt: skip
        _bound_lines(fig, go, t, -tol, tol, j + 1, False)
        fig.update_yaxes(title_text=labels[j], row=j + 1, col=1, exponentformat="e")
    _ts_layout(fig, 3)
    return fig


def _fig_positions(pd: PlanDir):
    go = _go()
    labels = ("x [m]", "y [m]", "z [m]")
    fig = _subplots(3, labels)
    t = _f32(pd.t)
    colors = _colors(pd)
    for j in range(3):
        for i, name in enumerate(pd.vehicle_names):
            fig.add_trace(
                go.Scatter(x=t, y=_f32(pd.states[i, :, j]), name=name, legendgroup=name,
                           showlegend=j == 0, line={"color": colors[i]}),
                row=j + 1, col=1,
            )  # fmt: skip
        fig.update_yaxes(title_text=labels[j], row=j + 1, col=1)
    if math.isfinite(pd.ceiling_m):
        fig.add_trace(
            go.Scatter(x=[float(t[0]), float(t[-1])], y=[pd.ceiling_m] * 2, mode="lines",
                       line={"color": "#d62728", "dash": "dash", "width": 1},
                       name="ceiling", hoverinfo="skip"),
            row=3, col=1,
        )  # fmt: skip
    _ts_layout(fig, 3)
    return fig


def _fig_montecarlo(pd: PlanDir, mc: dict[str, Any]):
    go = _go()
    envs = mc["envelopes"]
    if not envs:
        return None
    names = list(envs)
    fig = _subplots(len(names), tuple(n.replace("_", " ") for n in names))
    styles = {"mean": ("#1f77b4", "solid"), "p95": ("#ff7f0e", "dash"), "max": ("#d62728", "dot")}
    for r, name in enumerate(names, start=1):
        for stat, y in envs[name].items():
            t = mc["t"] if mc["t"] is not None else pd.t
            k = min(t.size, y.size)
            color, dash = styles.get(stat, ("#7f7f7f", "solid"))
            fig.add_trace(
                go.Scatter(x=_f32(t[:k]), y=_f32(y[:k]), name=stat, legendgroup=stat,
                           showlegend=r == 1, line={"color": color, "dash": dash}),
                row=r, col=1,
            )  # fmt: skip
        unit = " [m]" if _in_metres(name) else ""
        fig.update_yaxes(title_text=name.split("_")[0] + unit, row=r, col=1)
        if name.startswith("formation"):
            t = mc["t"] if mc["t"] is not None else pd.t
            tol = pd.formation_tolerance_m
            fig.add_trace(
                go.Scatter(x=[float(t[0]), float(t[-1])], y=[tol, tol], mode="lines",
                           line={"color": "black", "dash": "dash", "width": 1},
                           name=f"tolerance {tol:g} m", showlegend=r == 1, hoverinfo="skip"),
                row=r, col=1,
            )  # fmt: skip
    _ts_layout(fig, len(names), 220)
    return fig


def _in_metres(name: str) -> bool:
    return name.endswith("_m") or name.startswith(("formation", "tracking", "position"))


def _mc_help(mc: dict[str, Any]) -> str:
    n = mc["scalars"].get("runs") or mc["scalars"].get("n_runs")
    runs = f" over {int(n)} runs" if n else ""
    return (
        f"Mean, 95th percentile and maximum{runs} of closed-loop flights through perturbed "
        "wind (from <code>montecarlo.json</code>, written by <code>gpmform simulate</code>)."
    )


# ---------------------------------------------------------------------- HTML parts
_VIEW3D_HELP = (
    "Drag to turn, scroll to zoom, double-click to reset. The slider and ▶ move the "
    "formation (dots) and the wind arrow at the leader along the plan; a click on any plot "
    "below jumps here to that time. Click legend entries to hide them (the ceiling is off "
    "by default)."
)
_FORMATION_HELP = (
    "p<sub>leader</sub> − p<sub>i</sub> − offset<sub>i</sub> per axis. In the transformed "
    "formulation the followers are the shifted leader, so these are zero (values below the "
    "precision of trajectory.csv, 10 significant digits, are shown as 0); the joint "
    "formulation keeps them within ±formation.tolerance_m (dashed, in the legend)."
)


def _fmt(v: Any, unit: str = "") -> str:
    if isinstance(v, bool) or v is None:
        return html.escape(str(v))
    if isinstance(v, int | float):
        if not math.isfinite(v):
            return html.escape(str(v))
        s = f"{v:.4g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
        return html.escape(f"{s} {unit}".strip())
    return html.escape(str(v))


def _header_html(pd: PlanDir) -> str:
    s = pd.summary
    status = str(s.get("status", "unknown"))
    badge = {"verified": "ok", "unverified": "warn", "failed": "bad"}.get(status, "warn")
    items = [
        ("formulation / solver", f"{s.get('formulation', '?')} / {s.get('solver', '?')}"),
        ("energy index J", _fmt(s.get("objective"), "N²·s")),
        ("shaft energy", _fmt(s.get("shaft_energy_J"), "J")),
        ("solve time", _fmt(s.get("solve_time_s"), "s")),
        ("nodes / iterations", f"{s.get('nodes', '?')} / {s.get('iterations', '?')}"),
        ("vehicles", str(len(pd.vehicle_names))),
        ("flight time", _fmt(float(pd.t[-1] - pd.t[0]), "s")),
        ("min obstacle clearance", _fmt(s.get("min_obstacle_clearance_m"), "m")),
        ("min terrain clearance", _fmt(s.get("min_terrain_clearance_m"), "m")),
        ("max formation error", _fmt(s.get("max_formation_error_m"), "m")),
    ]
    cards = "".join(
        f'<div class="card"><div class="k">{html.escape(k)}</div><div class="v">{v}</div></div>'
        for k, v in items
    )
    scn = pd.scenario
    desc = html.escape(scn.description) if scn is not None and scn.description else ""
    return (
        f"<header><h1>{html.escape(str(s.get('scenario', pd.path.name)))} "
        f'<span class="badge {badge}">{html.escape(status)}</span></h1>'
        + (f'<p class="desc">{desc}</p>' if desc else "")
        + f'<div class="cards">{cards}</div></header>'
    )


def _notes_html(notes: list[str]) -> str:
    if not notes:
        return ""
    lis = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    return f'<section class="notes"><h2>Notes</h2><ul>{lis}</ul></section>'


def _checks_html(s: dict[str, Any]) -> str:
    ver = s.get("verification")
    checks = ver.get("checks") if isinstance(ver, dict) else None
    if not isinstance(checks, list) or not checks:
        return "<section><h2>Verification</h2><p>No verification table in summary.json.</p>"
    rows = []
    for c in checks:
        if not isinstance(c, dict):
            continue
        ok = bool(c.get("passed"))
        mark = '<span class="pass">✔ pass</span>' if ok else '<span class="fail">✘ FAIL</span>'
        rows.append(
            f'<tr class="{"ok" if ok else "bad"}"><td>{mark}</td>'
            f"<td>{html.escape(str(c.get('name', '?')))}</td>"
            f'<td class="num">{_fmt(c.get("value"))}</td>'
            f"<td>{html.escape(str(c.get('sense', '')))}</td>"
            f'<td class="num">{_fmt(c.get("limit"))}</td>'
            f"<td>{html.escape(str(c.get('unit', '')))}</td></tr>"
        )
    n = ver.get("samples")
    sps = ver.get("samples_per_second")
    grid = f" on {n} samples per vehicle ({_fmt(sps)} per second)" if n else ""
    return (
        f'<section><h2>Verification</h2><p class="help">Checked on a dense grid{grid}; the '
        "plan is <em>verified</em> only if every row passes.</p>"
        '<table class="checks"><thead><tr><th></th><th>check</th><th>value</th><th></th>'
        "<th>limit</th><th>unit</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
        "</section>"
    )


def _mc_table_html(mc: dict[str, Any]) -> str:
    sc, dist = mc["scalars"], mc.get("distribution") or {}
    if not sc and not dist:
        return ""
    out = '<section><h2>Monte Carlo summary</h2><div class="cards">'
    if sc:
        rows = "".join(
            f'<tr><td>{html.escape(k)}</td><td class="num">{_fmt(v)}</td></tr>'
            for k, v in sc.items()
        )
        out += f'<table class="checks"><tbody>{rows}</tbody></table>'
    if dist:
        stats = list(dict.fromkeys(k for row in dist.values() for k in row))
        head = "".join(f"<th>{html.escape(k)}</th>" for k in stats)
        rows = "".join(
            f"<tr><td>{html.escape(m)}</td>"
            + "".join(f'<td class="num">{_fmt(row.get(k))}</td>' for k in stats)
            + "</tr>"
            for m, row in dist.items()
        )
        out += (
            f'<table class="checks"><thead><tr><th>over runs</th>{head}</tr></thead>'
            f"<tbody>{rows}</tbody></table>"
        )
    return out + "</div></section>"


def _footer_html(pd: PlanDir) -> str:
    from gpmform import __version__

    return (
        f"<footer>gpmform {html.escape(__version__)} · from {html.escape(str(pd.path))} · "
        "see docs/report.md for how to read this page</footer>"
    )


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;
max-width:1400px;padding:0 18px 40px;color:#222;background:#fafafa}
h1{font-size:1.6em;margin:18px 0 4px}h2{font-size:1.2em;margin:26px 0 6px}
.desc{margin:0 0 10px;color:#555}.help{color:#555;font-size:.92em;margin:2px 0 6px}
.badge{font-size:.6em;padding:3px 10px;border-radius:12px;vertical-align:middle;color:#fff}
.badge.ok{background:#2e7d32}.badge.warn{background:#ef6c00}.badge.bad{background:#c62828}
.cards{display:flex;flex-wrap:wrap;gap:8px}.card{background:#fff;border:1px solid #ddd;
border-radius:6px;padding:6px 10px;min-width:150px}.card .k{font-size:.78em;color:#666}
.card .v{font-size:1.05em;font-weight:600}
table.checks{border-collapse:collapse;background:#fff}
table.checks td,table.checks th{border:1px solid #ddd;padding:4px 10px;text-align:left}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#2e7d32;font-weight:600}.fail{color:#c62828;font-weight:700}
tr.bad{background:#fdecea}
section{background:#fff;border:1px solid #e4e4e4;border-radius:8px;padding:4px 14px 10px;
margin-top:14px}
.notes{background:#fff8e1}footer{margin-top:24px;color:#777;font-size:.85em}
"""

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title><style>{css}</style>
<script type="text/javascript">{plotlyjs}</script>
</head><body>
{body}
<script type="text/javascript">{link_js}</script>
</body></html>
"""

# Link the plots: a shared time axis (zoom one, zoom all), a time cursor that follows
# the 3D view's slider, and a click on a 2D plot that moves the 3D view to that time.
_LINK_JS = r"""
(function () {
  var ids = __TS_IDS__.filter(function (id) { return document.getElementById(id); });
  var view = document.getElementById("view3d");
  var syncing = false;
  function frameTimes() {
    if (!view || !view._transitionData) { return []; }
    return view._transitionData._frames.map(function (f) { return parseFloat(f.name); });
  }
  function setCursor(t) {
    ids.forEach(function (id) {
      var gd = document.getElementById(id);
      if (gd && gd.layout && gd.layout.shapes && gd.layout.shapes.length) {
        Plotly.relayout(gd, {"shapes[0].x0": t, "shapes[0].x1": t});
      }
    });
  }
  function goTo(t) {
    var ts = frameTimes();
    if (!ts.length) { return; }
    var best = 0;
    for (var i = 1; i < ts.length; i++) {
      if (Math.abs(ts[i] - t) < Math.abs(ts[best] - t)) { best = i; }
    }
    var name = view._transitionData._frames[best].name;
    Plotly.animate(view, [name], {mode: "immediate", frame: {duration: 0, redraw: true},
                                  transition: {duration: 0}});
  }
  if (view && view.on) {
    view.on("plotly_animatingframe", function (ev) { setCursor(parseFloat(ev.name)); });
    view.on("plotly_sliderchange", function (ev) {
      if (ev && ev.step) { setCursor(parseFloat(ev.step.label)); }
    });
  }
  ids.forEach(function (id) {
    var gd = document.getElementById(id);
    if (!gd || !gd.on) { return; }
    gd.on("plotly_click", function (ev) {
      if (ev && ev.points && ev.points.length) { goTo(ev.points[0].x); }
    });
    gd.on("plotly_relayout", function (ev) {
      if (syncing) { return; }
      var upd = null;
      Object.keys(ev).forEach(function (k) {
        var m = k.match(/^xaxis\d*\.range\[(0|1)\]$/);
        if (m) { upd = upd || {}; upd["xaxis.range[" + m[1] + "]"] = ev[k]; }
        if (/^xaxis\d*\.autorange$/.test(k)) { upd = {"xaxis.autorange": true}; }
      });
      if (!upd) { return; }
      syncing = true;
      var jobs = ids.filter(function (o) { return o !== id; }).map(function (o) {
        return Plotly.relayout(document.getElementById(o), upd);
      });
      Promise.all(jobs).then(function () { syncing = false; },
                             function () { syncing = false; });
    });
  });
  document.body.setAttribute("data-gpmform-ready", String(ids.length + (view ? 1 : 0)));
})();
"""
