"""The Plotly figures of report.html, as plain JSON-ready dicts drawn from a ReportData.

Each ``fig_*`` returns ``{"data": [...], "layout": {...}}`` (the 3D view also
``"frames"``) for ``Plotly.newPlot``, or None when there is nothing to draw. Figures are
written as dicts rather than ``plotly.graph_objects`` (whose validation took about a
second for the 3D view's 120 frames); long arrays go as Plotly's typed-array form
(float32, base64) and short ones as lists rounded to centimetres or hundredths, so the
page is compact and the same plan gives the same bytes.
"""

from __future__ import annotations

import base64
import html
import math
from typing import Any

import numpy as np

from .prep import COLORS, ReportData, Series, decimate

__all__ = [
    "fig_attitude",
    "fig_controls",
    "fig_formation",
    "fig_height_above_ground",
    "fig_montecarlo",
    "fig_positions",
    "fig_view3d",
    "fig_wind",
    "in_metres",
    "rounded",
    "typed",
]

_RED = "#d62728"
_ZONE = "#9467bd"
_WIND = "#17becf"
_HEADING = "#ff7f0e"
_SNAPSHOT = "#000080"
_VSPACE = 0.06  # vertical gap between stacked panels (fraction of the plot height)
_ANIMATE_NOW = {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                "transition": {"duration": 0}}  # fmt: skip


# ---------------------------------------------------------------------- numbers
def typed(a: Any) -> dict[str, str]:
    """An array as Plotly's typed-array spec: float32, little-endian, base64 (with shape)."""
    arr = np.ascontiguousarray(a, dtype="<f4")
    spec = {"dtype": "f4", "bdata": base64.b64encode(arr.tobytes()).decode("ascii")}
    if arr.ndim > 1:
        spec["shape"] = ",".join(str(n) for n in arr.shape)
    return spec


def rounded(a: Any, digits: int = 2) -> list:
    """A short array as a (nested) list of floats rounded to ``digits`` decimals."""
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def _line(s: Series, **trace: Any) -> dict[str, Any]:
    return {"type": "scatter", "mode": "lines", "x": typed(s.t), "y": typed(s.y), **trace}


# ---------------------------------------------------------------------- 3D view
def _terrain_surface(d: ReportData) -> list[dict[str, Any]]:
    if d.terrain is None:
        return []
    from plotly.colors import get_colorscale

    gx, gy, gz = d.terrain
    return [{
        "type": "surface", "x": typed(gx), "y": typed(gy), "z": typed(gz),
        # plotly.py's "Earth" (CARTO), spelled out: plotly.js has another scale of that name
        "colorscale": get_colorscale("Earth"), "opacity": 0.85, "showscale": True,
        "colorbar": {"title": {"text": "terrain [m]"}, "len": 0.5, "x": 1.0},
        "name": "terrain",
        "hovertemplate": "x %{x:.0f} m<br>y %{y:.0f} m<br>terrain %{z:.1f} m<extra></extra>",
    }]  # fmt: skip


def _prism_heights(d: ReportData, z_top: float) -> tuple[float, float]:
    """(top of the keep-out cylinders and zone prisms, height of their R_s outlines) [m]."""
    ceiling = d.ceiling_m if math.isfinite(d.ceiling_m) else z_top
    return max(ceiling, 1.0) * 1.15, d.ceiling_m if math.isfinite(d.ceiling_m) else 0.0


def _wall(ring: np.ndarray, h: float, color: str, **trace: Any) -> dict[str, Any]:
    """A vertical wall from z = 0 to ``h`` along ``ring`` (2, n): a surface of two rows."""
    cx, cy = ring
    return {
        "type": "surface", "x": rounded([cx, cx]), "y": rounded([cy, cy]),
        "z": rounded([np.zeros_like(cx), np.full_like(cx, h)]),
        "colorscale": [[0, color], [1, color]], "showscale": False, "opacity": 0.35, **trace,
    }  # fmt: skip


def _ring_line(ring: np.ndarray, z: float, line: dict[str, Any], **trace: Any) -> dict[str, Any]:
    """``ring`` (2, n) as a 3D line at height ``z``."""
    ox, oy = ring
    return {"type": "scatter3d", "mode": "lines", "x": rounded(ox), "y": rounded(oy),
            "z": rounded(np.full_like(ox, z)), "line": line, **trace}  # fmt: skip


def _keepout_traces(d: ReportData, z_top: float) -> list[dict[str, Any]]:
    """Each keep-out: a red cylinder to above the ceiling, its R_s ring at the ceiling."""
    h, z_ring = _prism_heights(d, z_top)
    out: list[dict[str, Any]] = []
    for j, k in enumerate(d.keepouts):
        hover = f"keep-out {j}: radius {k.radius_m:.1f} m<extra></extra>"
        out.append(_wall(k.ring, h, _RED, name="keep-out cylinder", legendgroup="keepout",
                         showlegend=j == 0, hovertemplate=hover))  # fmt: skip
        out.append(_ring_line(k.outer_ring, z_ring, {"color": _RED, "dash": "dash", "width": 3},
                              name="keep-out + R_s", legendgroup="keepout", showlegend=j == 0,
                              hoverinfo="skip"))  # fmt: skip
    return out


def _zone_traces(d: ReportData, z_top: float) -> list[dict[str, Any]]:
    """Each no-fly zone: a purple prism to the keep-outs' height, its outline at the top,
    its R_s outline at the ceiling; the zone's name on hover."""
    h, z_ring = _prism_heights(d, z_top)
    out: list[dict[str, Any]] = []
    for j, z in enumerate(d.zones):
        hover = f"no-fly zone {html.escape(z.name)}"
        out.append(_wall(z.ring, h, _ZONE, name="no-fly zone", legendgroup="nofly",
                         showlegend=j == 0, hovertemplate=f"{hover}<extra></extra>"))  # fmt: skip
        out.append(_ring_line(z.ring, h, {"color": _ZONE, "width": 4}, name=hover,
                              legendgroup="nofly", showlegend=False,
                              hovertemplate=f"{hover}<extra></extra>"))  # fmt: skip
        out.append(_ring_line(z.outer_ring, z_ring, {"color": _ZONE, "dash": "dash", "width": 3},
                              name="no-fly + R_s", legendgroup="nofly", showlegend=j == 0,
                              hovertemplate=f"{hover} + R_s {d.safety_distance_m:g} m"
                              "<extra></extra>"))  # fmt: skip
    return out


def _ceiling_plane(d: ReportData) -> list[dict[str, Any]]:
    if not math.isfinite(d.ceiling_m):
        return []
    x0, x1, y0, y1 = d.area
    return [{
        "type": "surface", "x": rounded([x0, x1]), "y": rounded([y0, y1]),
        "z": rounded(np.full((2, 2), d.ceiling_m)),
        "colorscale": [[0, "#9ecae1"], [1, "#9ecae1"]], "showscale": False, "opacity": 0.25,
        "name": f"ceiling {d.ceiling_m:g} m", "showlegend": True, "visible": "legendonly",
        "hoverinfo": "skip",
    }]  # fmt: skip


def _path_traces(d: ReportData) -> list[dict[str, Any]]:
    out = []
    for i, (name, path) in enumerate(zip(d.names, d.paths, strict=True)):
        p = path.p
        if d.paths_geo:  # t, latitude, longitude per sample
            custom = typed(np.column_stack([path.t, d.paths_geo[i]]))
            hover = (f"{name}<br>t %{{customdata[0]:.1f}} s<br>lat %{{customdata[1]:.5f}}°<br>"
                     "lon %{customdata[2]:.5f}°<br>x %{x:.1f} m<br>y %{y:.1f} m<br>"
                     "z %{z:.2f} m<extra></extra>")  # fmt: skip
        else:
            custom = typed(path.t)
            hover = (f"{name}<br>t %{{customdata:.1f}} s<br>x %{{x:.1f}} m<br>"
                     "y %{y:.1f} m<br>z %{z:.2f} m<extra></extra>")  # fmt: skip
        out.append({
            "type": "scatter3d", "mode": "lines",
            "x": typed(p[:, 0]), "y": typed(p[:, 1]), "z": typed(p[:, 2]),
            "line": {"color": d.colors[i], "width": 5 if i == d.lead else 3},
            "name": name, "customdata": custom, "hovertemplate": hover,
        })  # fmt: skip
    s, g = d.paths[d.lead].p[0], d.goal_m
    out.append({
        "type": "scatter3d", "mode": "markers+text",
        "x": rounded([s[0], g[0]]), "y": rounded([s[1], g[1]]), "z": rounded([s[2], g[2]]),
        "marker": {"size": 5, "color": ["#2ca02c", _RED], "symbol": "diamond"},
        "text": ["start", "goal"], "textposition": "top center", "name": "start / goal",
        "hoverinfo": "text",
    })  # fmt: skip
    return out


def _snapshot_trace(d: ReportData) -> list[dict[str, Any]]:
    """The formation's outline (rotated, scaled) about every 50 s, as one broken line."""
    if not d.snapshot_outline:
        return []
    xyz: list[list] = [[], [], []]
    for ring in d.snapshot_outline:
        for j in range(3):
            xyz[j] += [*rounded(ring[:, j]), None]
    return [{
        "type": "scatter3d", "mode": "lines", "x": xyz[0], "y": xyz[1], "z": xyz[2],
        "line": {"color": _SNAPSHOT, "width": 3}, "name": "formation snapshots",
        "connectgaps": False, "hoverinfo": "skip",
    }]  # fmt: skip


def _wind_scale(d: ReportData) -> float:
    """Metres of wind arrow per m/s: 2 % of the larger side of the view."""
    x0, x1, y0, y1 = d.area
    return 0.02 * max(x1 - x0, y1 - y0)


def _moving_parts(d: ReportData, k: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """What frame ``k`` changes: the formation's positions and the wind arrow at the leader."""
    p = d.frame_p[k]
    w = d.frame_wind[k]
    q = np.stack([p[d.lead], p[d.lead] + _wind_scale(d) * w])
    tk = float(d.frame_t[k])
    formation = {"x": rounded(p[:, 0]), "y": rounded(p[:, 1]), "z": rounded(p[:, 2]),
                 "hovertemplate": f"%{{text}} at t = {tk:.1f} s<extra></extra>"}  # fmt: skip
    wind = {"x": rounded(q[:, 0]), "y": rounded(q[:, 1]), "z": rounded(q[:, 2]),
            "hovertemplate": f"wind {np.linalg.norm(w):.2f} m/s<extra></extra>"}  # fmt: skip
    return formation, wind


def _formation_traces(d: ReportData) -> list[dict[str, Any]]:
    """The formation (dots) and the wind arrow at the first frame; the frames move them."""
    formation, wind = _moving_parts(d, 0)
    return [
        {"type": "scatter3d", "mode": "markers", "name": "formation", "text": list(d.names),
         "marker": {"size": 6, "color": list(d.colors), "line": {"color": "white", "width": 1}},
         **formation},
        {"type": "scatter3d", "mode": "lines+markers",
         "name": f"wind at leader ({_wind_scale(d):.2g} m per m/s)",
         "line": {"color": _WIND, "width": 6},
         "marker": {"size": [0, 4], "color": _WIND, "symbol": "diamond"}, **wind},
    ]  # fmt: skip


def _frame_name(t: float) -> str:
    return f"{t:.2f}"


def _frames(d: ReportData, first_trace: int) -> list[dict[str, Any]]:
    out = []
    for k, tk in enumerate(d.frame_t):
        formation, wind = _moving_parts(d, k)
        out.append({"name": _frame_name(tk), "data": [formation, wind],
                    "traces": [first_trace, first_trace + 1]})  # fmt: skip
    return out


def _view3d_layout(d: ReportData, z_top: float) -> dict[str, Any]:
    """Scene (ranges, aspect, camera), play/pause buttons and the time slider."""
    x0, x1, y0, y1 = d.area
    dz = z_top - d.z_range[0]
    steps = [{"label": f"{tk:.1f}", "method": "animate",
              "args": [[_frame_name(tk)], _ANIMATE_NOW]} for tk in d.frame_t]  # fmt: skip
    play = {"frame": {"duration": 80, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}  # fmt: skip
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
             "transition": {"duration": 0}}  # fmt: skip
    return {
        "height": 720,
        "margin": {"l": 0, "r": 0, "t": 10, "b": 0},
        "legend": {"x": 0.01, "y": 0.98, "bgcolor": "rgba(255,255,255,0.7)"},
        "scene": {
            "xaxis": {"title": {"text": "x [m]"}, "range": rounded([x0, x1])},
            "yaxis": {"title": {"text": "y [m]"}, "range": rounded([y0, y1])},
            "zaxis": {"title": {"text": "z [m]"}, "range": rounded([0, max(dz, 1.0) * 1.05])},
            "aspectmode": "manual",
            "aspectratio": {"x": 1.0, "y": round((y1 - y0) / (x1 - x0), 4), "z": 0.35},
            "camera": {"eye": {"x": -0.95, "y": -1.1, "z": 0.6}},
            "domain": {"x": [0.0, 1.0], "y": [0.08, 1.0]},
        },
        "updatemenus": [{
            "type": "buttons", "showactive": False, "x": 0.02, "y": 0.02, "xanchor": "left",
            "yanchor": "bottom", "direction": "left", "pad": {"r": 10, "t": 10},
            "buttons": [
                {"label": "▶ play", "method": "animate", "args": [None, play]},
                {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]},
            ],
        }],
        "sliders": [{
            "active": 0, "x": 0.18, "len": 0.8, "y": 0.02, "yanchor": "bottom",
            "pad": {"t": 10, "b": 10},
            "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True},
            "steps": steps,
        }],
    }  # fmt: skip


def fig_view3d(d: ReportData) -> dict[str, Any]:
    """Terrain, keep-outs, ceiling, paths, start/goal; the formation moved by frames."""
    z_top = max(float(p.p[:, 2].max()) for p in d.paths)
    if d.terrain is not None:
        z_top = max(z_top, float(d.terrain[2].max()))
    data = [*_terrain_surface(d), *_keepout_traces(d, z_top), *_zone_traces(d, z_top),
            *_ceiling_plane(d), *_path_traces(d)]  # fmt: skip
    data += _snapshot_trace(d)
    first_moving = len(data)
    data += _formation_traces(d)
    return {"data": data, "layout": _view3d_layout(d, z_top), "frames": _frames(d, first_moving)}


# ---------------------------------------------------------------------- over time
def _axis(kind: str, row: int) -> str:
    """Plotly's axis name of panel ``row`` (1-based): "x", "x2", ... (``kind`` "x"/"y")."""
    return kind if row == 1 else f"{kind}{row}"


def _stacked_layout(
    rows: int, titles: tuple[str, ...], height_per_row: int = 170
) -> dict[str, Any]:
    """``rows`` panels over one shared time axis, titled, with the slider's time cursor."""
    h = (1.0 - _VSPACE * (rows - 1)) / rows
    layout: dict[str, Any] = {
        "height": 80 + rows * height_per_row,
        "margin": {"l": 70, "r": 20, "t": 30, "b": 40},
        "hovermode": "x unified",
        "legend": {"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 0},
        "shapes": [{
            "type": "line", "xref": "x", "yref": "paper", "x0": 0, "x1": 0, "y0": 0, "y1": 1,
            "line": {"color": "rgba(214,39,40,0.7)", "width": 1.5, "dash": "dot"},
            "name": "cursor",
        }],
        "annotations": [],
    }  # fmt: skip
    for r in range(1, rows + 1):
        top = 1.0 - (r - 1) * (h + _VSPACE)
        x_ax: dict[str, Any] = {"anchor": _axis("y", r), "domain": [0.0, 1.0]}
        if r < rows:
            x_ax.update(matches=_axis("x", rows), showticklabels=False)
        else:
            x_ax["title"] = {"text": "t [s]"}
        layout[_layout_key("x", r)] = x_ax
        layout[_layout_key("y", r)] = {"anchor": _axis("x", r),
                                        "domain": [round(top - h, 6), round(top, 6)]}  # fmt: skip
        if r <= len(titles):
            layout["annotations"].append({
                "text": titles[r - 1], "font": {"size": 16}, "showarrow": False,
                "x": 0.5, "xanchor": "center", "xref": "paper",
                "y": round(top, 6), "yanchor": "bottom", "yref": "paper",
            })  # fmt: skip
    return layout


def _layout_key(kind: str, row: int) -> str:
    return f"{kind}axis" if row == 1 else f"{kind}axis{row}"


def _on_row(trace: dict[str, Any], row: int) -> dict[str, Any]:
    trace.update(xaxis=_axis("x", row), yaxis=_axis("y", row))
    return trace


def _y_title(layout: dict[str, Any], row: int, text: str, **extra: Any) -> None:
    layout[_layout_key("y", row)].update(title={"text": text}, **extra)


def _bound_lines(d: ReportData, lo: float, hi: float, row: int, show: bool) -> list[dict]:
    out = []
    for b in (lo, hi):
        if math.isfinite(b):
            out.append(_on_row({
                "type": "scatter", "mode": "lines", "x": list(d.t_span), "y": [b, b],
                "line": {"color": _RED, "dash": "dash", "width": 1}, "name": "bound",
                "legendgroup": "bound", "showlegend": show and b == lo, "hoverinfo": "skip",
                "visible": True if show else "legendonly",
            }, row))  # fmt: skip
    return out


def fig_wind(d: ReportData) -> dict[str, Any] | None:
    """The wind at the leader: components and |V_w|; None when the wind is unknown."""
    if d.wind is None:
        return None
    layout = _stacked_layout(1, (), 260)
    names = ("V_w,x", "V_w,y", "V_w,z", "|V_w|")
    colors = ("#1f77b4", "#ff7f0e", "#2ca02c", "black")
    data = [_line(s, name=n, line={"color": c}) for s, n, c in zip(d.wind, names, colors,
                                                                   strict=True)]  # fmt: skip
    _y_title(layout, 1, "wind [m/s]")
    return {"data": data, "layout": layout}


def fig_controls(d: ReportData) -> dict[str, Any]:
    """The leader's U1..U4 with their bounds (autoscaled to the data)."""
    labels = ("U1 thrust [N]", "U2 pitch [N·m]", "U3 roll [N·m]", "U4 yaw [N·m]")
    layout = _stacked_layout(4, labels)
    data = []
    for j, s in enumerate(d.controls):
        row = j + 1
        data.append(_on_row(_line(s, name=labels[j].split(" [")[0],
                                  line={"color": COLORS[0]}, showlegend=False), row))  # fmt: skip
        lo, hi = d.control_bounds[j]
        data += _bound_lines(d, float(lo), float(hi), row, j == 0)
        # a ±0.67 N·m bound next to a 1e-3 N·m moment would flatten it: autoscale to the data
        _y_title(layout, row, labels[j].split(" ", 1)[0] + " " + labels[j].split(" ")[-1],
                 autorange=True)  # fmt: skip
    return {"data": data, "layout": layout}


def fig_attitude(d: ReportData) -> dict[str, Any]:
    """The leader's roll, pitch and yaw [deg], and its ground-track heading atan2(v_y, v_x)
    on the yaw panel; the bounds in the legend, off by default."""
    labels = ("roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]")
    layout = _stacked_layout(3, labels)
    data = []
    for j, s in enumerate(d.attitude_deg):
        row = j + 1
        data.append(_on_row(_line(s, name=labels[j], line={"color": COLORS[0]},
                                  showlegend=False), row))  # fmt: skip
        if j == 2 and d.heading_deg is not None:
            data.append(_on_row(_line(d.heading_deg, name="ground-track heading",
                                      line={"color": _HEADING}), row))  # fmt: skip
        lo, hi = d.attitude_bounds_deg[j]
        data += _bound_lines(d, float(lo), float(hi), row, False)
        _y_title(layout, row, labels[j].split(" ")[0] + " [deg]")
    return {"data": data, "layout": layout}


def fig_formation(d: ReportData) -> dict[str, Any]:
    """Each follower's formation error per axis (world axes, or the leader's frame for a
    ``heading`` formation, where a fourth panel gives each follower's horizontal speed
    minus the leader's, and a reconfiguring one a last panel with its scale s(t));
    ±tolerance in the legend."""
    turning = d.formation_frame == "heading"
    axes = ("forward", "left", "up") if turning else ("x", "y", "z")
    labels = tuple(f"{a} error [m]" for a in axes)
    if turning:
        labels += ("horizontal speed − leader's [m/s]",)
    if d.scale is not None:
        labels += ("formation scale s",)
    layout = _stacked_layout(len(labels), labels)
    tol = d.formation_tolerance_m
    data = []
    for j in range(3):
        row = j + 1
        for i in d.followers:
            name = d.names[i]
            style = {"name": name, "legendgroup": name, "showlegend": j == 0,
                     "line": {"color": d.colors[i]}}  # fmt: skip
            data.append(_on_row(_line(d.formation_error[j][i], **style), row))
        data += _bound_lines(d, -tol, tol, row, False)
        _y_title(layout, row, labels[j], exponentformat="e")
    if turning:
        for i in d.followers:
            style = {"name": d.names[i], "legendgroup": d.names[i], "showlegend": False,
                     "line": {"color": d.colors[i]}}  # fmt: skip
            data.append(_on_row(_line(d.speed_diff[i], **style), 4))
        _y_title(layout, 4, "ΔV [m/s]")
    if d.scale is not None:
        row = len(labels)
        data.append(_on_row(_line(d.scale, name="scale s", line={"color": d.colors[d.lead]}), row))
        _y_title(layout, row, "s")
    return {"data": data, "layout": layout}


def fig_positions(d: ReportData) -> dict[str, Any]:
    """x, y, z of every vehicle; the ceiling on z."""
    labels = ("x [m]", "y [m]", "z [m]")
    layout = _stacked_layout(3, labels)
    data = []
    for j in range(3):
        row = j + 1
        for i, name in enumerate(d.names):
            style = {"name": name, "legendgroup": name, "showlegend": j == 0,
                     "line": {"color": d.colors[i]}}  # fmt: skip
            data.append(_on_row(_line(d.positions[j][i], **style), row))
        _y_title(layout, row, labels[j])
    if math.isfinite(d.ceiling_m):
        data.append(_on_row({
            "type": "scatter", "mode": "lines", "x": list(d.t_span), "y": [d.ceiling_m] * 2,
            "line": {"color": _RED, "dash": "dash", "width": 1}, "name": "ceiling",
            "hoverinfo": "skip",
        }, 3))  # fmt: skip
    return {"data": data, "layout": layout}


def fig_height_above_ground(d: ReportData) -> dict[str, Any] | None:
    """Each vehicle's height above the exact terrain [m]; the ground clearance and the
    ceiling above ground (when set) dashed. None without terrain."""
    if not d.hag:
        return None
    layout = _stacked_layout(1, (), 300)
    data = []
    for i, name in enumerate(d.names):
        style = {"color": d.colors[i], "width": 3 if i == d.lead else 1.5}
        data.append(_line(d.hag[i], name=name, legendgroup=name, line=style))
    for value, label, color in ((d.ground_clearance_m, "ground clearance", "#8c564b"),
                                (d.max_agl_m, "max above ground", _RED)):  # fmt: skip
        if math.isfinite(value):
            data.append({
                "type": "scatter", "mode": "lines", "x": list(d.t_span), "y": [value] * 2,
                "line": {"color": color, "dash": "dash", "width": 1},
                "name": f"{label} {value:g} m", "hoverinfo": "skip",
            })  # fmt: skip
    _y_title(layout, 1, "height above ground [m]", rangemode="tozero")
    return {"data": data, "layout": layout}


_MC_STYLES = {"mean": ("#1f77b4", "solid"), "p95": ("#ff7f0e", "dash"), "max": (_RED, "dot")}


def in_metres(name: str) -> bool:
    """Whether a Monte Carlo envelope ``name`` is a length (drawn in metres)."""
    return name.endswith("_m") or name.startswith(("formation", "tracking", "position"))


def fig_montecarlo(d: ReportData, mc: dict[str, Any]) -> dict[str, Any] | None:
    """The Monte Carlo envelopes of ``mc`` (see :func:`gpmform.report.read_montecarlo`),
    against ``mc["t"]``, else the plan's time grid."""
    envs = mc["envelopes"]
    if not envs:
        return None
    names = list(envs)
    layout = _stacked_layout(len(names), tuple(n.replace("_", " ") for n in names), 220)
    t = mc["t"] if mc["t"] is not None else d.t
    data = []
    for r, name in enumerate(names, start=1):
        for stat, y in envs[name].items():
            k = min(t.size, y.size)
            color, dash = _MC_STYLES.get(stat, ("#7f7f7f", "solid"))
            data.append(_on_row(_line(decimate(t[:k], y[:k]), name=stat, legendgroup=stat,
                                      showlegend=r == 1,
                                      line={"color": color, "dash": dash}), r))  # fmt: skip
        _y_title(layout, r, name.split("_")[0] + (" [m]" if in_metres(name) else ""))
        if name.startswith("formation"):
            tol = d.formation_tolerance_m
            data.append(_on_row({
                "type": "scatter", "mode": "lines", "x": [float(t[0]), float(t[-1])],
                "y": [tol, tol], "line": {"color": "black", "dash": "dash", "width": 1},
                "name": f"tolerance {tol:g} m", "showlegend": r == 1, "hoverinfo": "skip",
            }, r))  # fmt: skip
    return {"data": data, "layout": layout}
