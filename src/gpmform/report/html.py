"""``report.html``: one self-contained, offline, interactive page of a plan.

:func:`write_report` takes a plan (:class:`gpmform.Plan`, or its folder, read with
:func:`gpmform.read_plan`) and writes ``report.html`` with Plotly's JavaScript
embedded once, zlib-compressed and base64-encoded, unpacked by the browser's
``DecompressionStream`` (no network needed to open it). The figures
(:mod:`gpmform.report.plots`, drawn from :func:`gpmform.report.prep.prepare`) are one JSON
block that a small loader hands to ``Plotly.newPlot``:

- a header with the status and the key numbers of ``summary.json``;
- the verification table with pass/fail marks;
- a 3D view: terrain surface, keep-out cylinders and no-fly prisms (named on hover; the R_s
  margin at the ceiling), the ceiling (toggle in the legend), every vehicle's path (with
  latitude and longitude on hover at a site), start and goal, and the formation with the
  wind arrow at the leader, moved by a time slider and a play button;
- linked 2D plots over time (zooming one zooms all; the slider's time is marked on each, a
  click on any of them moves the 3D view to that time): the wind at the leader, the
  leader's controls U1..U4 (the seed's Fig. 3), its attitude (Fig. 4), the formation
  errors (Fig. 5), the positions (Fig. 6) and every vehicle's height above the ground;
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
      },
      "worst_excess": {"state.vx": {...}}      # rows of that table, "worst excess: ..."
    }

Ignored: ``per_run``, ``settings``, ``failures``. ``null`` entries of a series are gaps.

Envelope names ending in ``_m`` or starting with ``formation``/``tracking``/``position``
are drawn in metres, with the formation tolerance as a dashed line for the formation error.
"""

from __future__ import annotations

import base64
import functools
import html
import json
import math
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from gpmform._files import atomic_path
from gpmform.planfolder import read_plan

from . import plots
from .prep import ReportData, prepare

__all__ = ["write_report", "read_montecarlo", "report_html"]

_CONFIG = {"displaylogo": False, "responsive": True}
_TS_IDS = ("ts-wind", "ts-controls", "ts-attitude", "ts-formation", "ts-positions", "ts-hag",
           "ts-mc")  # fmt: skip
# zlib level 6: plotly.js 4.8 MB -> 1.47 MB in 0.18 s (level 9: 1.47 MB in 0.28 s)
_PLOTLYJS_LEVEL = 6


# ---------------------------------------------------------------------- public
def write_report(plan: Any, out: str | Path | None = None) -> Path:
    """Write ``report.html`` of a plan; return its path.

    Parameters
    ----------
    plan : Plan, or str or Path
        A plan (:class:`gpmform.Plan`), or a folder written by ``gpmform plan`` (or
        :meth:`gpmform.Plan.write`), read with :func:`gpmform.read_plan`.
    out : str or Path, optional
        The HTML file; default ``report.html`` in the plan's folder.

    Raises
    ------
    PlanFolderError
        The plan folder is missing, incomplete or unreadable.
    ValueError
        ``out`` is not given and the plan has no folder.
    """
    if isinstance(plan, str | Path):
        plan = read_plan(plan)
    if out is None and plan.path is None:
        raise ValueError("write_report: give out= for a plan that has no folder")
    target = Path(out) if out is not None else Path(plan.path) / "report.html"
    text = report_html(plan)
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target


def report_html(plan: Any) -> str:
    """The report page of a plan, as one HTML string.

    ``plan`` has the attributes :func:`gpmform.report.prep.prepare` reads; where it also
    has ``path`` (its folder; ``montecarlo.json`` there is shown), ``notes`` (shown at
    the top) and ``scenario`` (its description is shown), they are used.
    """
    with ThreadPoolExecutor(1) as pool:  # zlib releases the GIL: pack while drawing
        packed = pool.submit(_plotlyjs_packed)
        folder = getattr(plan, "path", None)
        mc, mc_notes = read_montecarlo(Path(folder) / "montecarlo.json") if folder else (None, [])
        d = prepare(plan)
        figs = _figures(d, mc)
        body = _body(plan, d, figs, mc, [*getattr(plan, "notes", ()), *mc_notes])
        spec = {
            "config": _CONFIG,
            "template": _template(),
            "figures": [{"id": i, **f} for i, _, _, f in figs if f is not None],
        }
        return _PAGE.format(
            title=html.escape(f"gpmform report: {_scenario_name(plan)}"),
            css=_CSS,
            body=body,
            figures=_script_json(spec),
            plotlyjs=packed.result(),
            loader_js=_LOADER_JS.replace("__TS_IDS__", json.dumps(list(_TS_IDS))),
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
    except RecursionError:
        return None, [f"{f.name} is nested too deeply to be read; Monte Carlo results left out"]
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
    skip = {"t", "per_run", "settings", "failures", "distribution", "worst_excess", "summary"}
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
    for table, label in (("distribution", "{}"), ("worst_excess", "worst excess: {}")):
        if not isinstance(raw.get(table), dict):
            continue
        for metric, stats in raw[table].items():
            if isinstance(stats, dict):
                row = {str(k): float(v) for k, v in stats.items() if _is_number(v)}
                if row:
                    dist[label.format(metric)] = row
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
def _figures(d: ReportData, mc: dict[str, Any] | None) -> list[tuple[str, str, str, Any]]:
    """(div id, title, help, figure dict or None) of every plot, in page order."""
    figs = [
        ("view3d", "3D flight view", _VIEW3D_HELP, plots.fig_view3d(d)),
        ("ts-wind", "Wind at the leader", "", plots.fig_wind(d)),
        ("ts-controls", "Leader's controls (seed Fig. 3)", "", plots.fig_controls(d)),
        ("ts-attitude", "Leader's attitude (seed Fig. 4)", "", plots.fig_attitude(d)),
        ("ts-formation", "Formation errors (seed Fig. 5)", _formation_help(d),
         plots.fig_formation(d)),
        ("ts-positions", "Positions (seed Fig. 6)", "", plots.fig_positions(d)),
        ("ts-hag", "Height above ground", _HAG_HELP, plots.fig_height_above_ground(d)),
    ]  # fmt: skip
    if mc is not None:
        figs.append(("ts-mc", "Monte Carlo envelopes", _mc_help(mc), plots.fig_montecarlo(d, mc)))
    return figs


def _section(div_id: str, title: str, helptext: str, fig: dict[str, Any]) -> str:
    """A titled section with the (empty) div the loader draws ``fig`` into."""
    height = int(fig["layout"].get("height", 450))
    return (
        f"<section><h2>{html.escape(title)}</h2>"
        + (f'<p class="help">{helptext}</p>' if helptext else "")
        + f'<div id="{div_id}" class="plotly-graph-div" style="height:{height}px;width:100%">'
        "</div></section>"
    )


def _body(plan: Any, d: ReportData, figs, mc: dict[str, Any] | None, notes: list[str]) -> str:
    parts = [_section(*f) for f in figs if f[3] is not None]
    s = plan.summary
    return (
        _header_html(plan, d)
        + _notes_html(notes)
        + '<p id="gpmform-loading" class="help">Drawing the plots …</p>'
        + parts[0]
        + _checks_html(s)
        + _energy_html(s)
        + _robust_html(s)
        + (_mc_table_html(mc) if mc is not None else "")
        + "".join(parts[1:])
        + _footer_html(plan)
    )


def _robust_html(summary: dict[str, Any]) -> str:
    """A robust plan (``summary.robust``, gpmform.robust) beside its nominal one: energy,
    J, the back-offs and the share of closed-loop runs that kept every constraint per
    calibration round."""
    rb = summary.get("robust")
    if not isinstance(rb, dict):
        return ""
    rounds = [r for r in rb.get("rounds", []) if isinstance(r, dict)]

    def share(r: dict[str, Any]) -> str:
        lo, hi = (r.get("share_interval_95") or [None, None])[:2]
        return f"{_fmt(r.get('share_kept'))} ({_fmt(lo)}–{_fmt(hi)})"

    first, last = (rounds[0], rounds[-1]) if rounds else ({}, {})
    rows = [
        ("electrical energy [Wh]", rb.get("nominal_electrical_Wh"), rb.get("electrical_Wh")),
        ("J (seed's index)", rb.get("nominal_objective"), summary.get("objective")),
    ]
    body = "".join(
        f"<tr><td>{html.escape(n)}</td><td class='num'>{_fmt(a)}</td>"
        f"<td class='num'>{_fmt(b)}</td></tr>"
        for n, a, b in rows
    )
    body += (
        f"<tr><td>share of {html.escape(str(rb.get('runs', '?')))} runs keeping every "
        f"constraint (95 % interval)</td><td class='num'>{share(first)}</td>"
        f"<td class='num'>{share(last)}</td></tr>"
    )
    backoffs = ", ".join(
        f"{html.escape(str(k))} {_fmt(v)}" for k, v in (rb.get("backoff") or {}).items()
    )
    return (
        "<section><h2>Robust plan</h2>"
        f'<p class="help">{html.escape(str(rb.get("status", "")))} after '
        f"{html.escape(str(rb.get('iterations', '?')))} re-plan(s), target "
        f"{_fmt(rb.get('target'))}; back-offs: {backoffs or 'none'}; the margin costs "
        f"{_fmt(rb.get('energy_cost_Wh'))} Wh. The shares are the calibration's own winds; "
        "check others with <code>gpmform simulate --seed</code>.</p>"
        '<table class="checks"><thead><tr><th></th><th>nominal</th><th>robust</th></tr>'
        f"</thead><tbody>{body}</tbody></table></section>"
    )


def _energy_html(summary: dict[str, Any]) -> str:
    """The energy table (watt-hours per vehicle against the battery), when the plan has one."""
    if "energy" not in summary:
        return ""
    from .energy import energy_table_html

    return f"<section><h2>Energy</h2>{energy_table_html(summary)}</section>"


@functools.cache
def _template() -> dict[str, Any]:
    """Plotly's default look ("plotly" template), sent once for every figure."""
    import plotly.io as pio

    return pio.templates["plotly"].to_plotly_json()


@functools.cache
def _plotlyjs_packed() -> str:
    """plotly.js, zlib-compressed and base64-encoded; the page unpacks it in the browser."""
    from plotly.offline import get_plotlyjs

    raw = get_plotlyjs().encode("utf-8")
    return base64.b64encode(zlib.compress(raw, _PLOTLYJS_LEVEL)).decode("ascii")


def _script_json(obj: Any) -> str:
    """Compact JSON that is safe inside a ``<script>`` element."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return text.replace("</", "<\\/")


def _scenario_name(plan: Any) -> str:
    folder = getattr(plan, "path", None)
    return str(plan.summary.get("scenario", Path(folder).name if folder else "plan"))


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
_HAG_HELP = (
    "Each vehicle's z minus the terrain data under it (the elevation raster itself, not the "
    "smooth surface the planner flies over), against the ground clearance and, when "
    "<code>limits.max_agl_m</code> is set, the ceiling above ground (dashed)."
)
_FORMATION_TAIL = (
    " In the transformed formulation the followers are derived from the leader, so these "
    "are zero (values below the precision of trajectory.csv, 10 significant digits, are "
    "shown as 0); the joint formulation keeps them within ±formation.tolerance_m (dashed, "
    "in the legend)."
)


def _formation_help(d: ReportData) -> str:
    """What the formation-error plot shows, in the plan's formation frame."""
    if d.formation_frame == "heading":
        return (
            "R<sub>z</sub>(ψ<sub>L</sub>)<sup>T</sup>(p<sub>i</sub> − p<sub>leader</sub>) − "
            "r<sub>i</sub> per axis of the leader's frame (forward, left, up)."
            + _FORMATION_TAIL
            + " The bottom panel is each follower's horizontal speed minus the leader's: in a "
            "turn the outer followers fly faster."
        )
    return "p<sub>leader</sub> − p<sub>i</sub> − offset<sub>i</sub> per world axis." + (
        _FORMATION_TAIL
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


def _header_html(plan: Any, d: ReportData) -> str:
    s = plan.summary
    status = str(s.get("status", "unknown"))
    badge = {"verified": "ok", "unverified": "warn", "failed": "bad"}.get(status, "warn")
    items = [
        ("formulation / solver", f"{s.get('formulation', '?')} / {s.get('solver', '?')}"),
        ("energy index J", _fmt(s.get("objective"), "N²·s")),
        ("electrical energy", _fmt(s.get("energy", {}).get("electrical_Wh"), "Wh")),
        ("shaft energy", _fmt(s.get("energy", {}).get("shaft_Wh"), "Wh")),
        # no solve time: the page of a plan is the same bytes on every run and machine
        # (the timings are in summary.json)
        ("nodes / iterations", f"{s.get('nodes', '?')} / {s.get('iterations', '?')}"),
        ("vehicles", str(len(d.names))),
        ("flight time", _fmt(d.t_span[1] - d.t_span[0], "s")),
        ("min obstacle clearance", _fmt(s.get("min_obstacle_clearance_m"), "m")),
        ("min terrain clearance", _fmt(s.get("min_terrain_clearance_m"), "m")),
        ("max formation error", _fmt(s.get("max_formation_error_m"), "m")),
    ]
    if s.get("min_scale") is not None:  # a reconfiguring formation
        items.append(("min formation scale", _fmt(s.get("min_scale"), "")))
    site = getattr(plan, "site", None)
    if site is not None:
        items.append(("site origin", html.escape(
            f"{site.lat_deg:.5f}°, {site.lon_deg:.5f}°, {site.alt_m:g} m")))  # fmt: skip
    cards = "".join(
        f'<div class="card"><div class="k">{html.escape(k)}</div><div class="v">{v}</div></div>'
        for k, v in items
    )
    scn = getattr(plan, "scenario", None)
    desc = html.escape(scn.description) if scn is not None and scn.description else ""
    return (
        f"<header><h1>{html.escape(_scenario_name(plan))} "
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
    if not isinstance(ver, dict):
        ver = {}
    checks = ver.get("checks")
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


def _footer_html(plan: Any) -> str:
    from gpmform import __version__

    return (
        f"<footer>gpmform {html.escape(__version__)} · "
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
</head><body>
{body}
<script type="application/json" id="gpmform-figures">{figures}</script>
<script type="text/plain" id="gpmform-plotlyjs" data-encoding="zlib+base64">{plotlyjs}</script>
<script type="text/javascript">{loader_js}</script>
</body></html>
"""

# Unpack plotly.js (zlib + base64, DecompressionStream), draw every figure of the JSON
# above, then link the plots: a shared time axis (zoom one, zoom all), a time cursor
# that follows the 3D view's slider, and a click on a 2D plot that moves the 3D view.
_LOADER_JS = r"""
(function () {
  var note = document.getElementById("gpmform-loading");
  function fail(msg) {
    if (note) { note.textContent = msg; note.className = "notes"; }
    document.body.setAttribute("data-gpmform-error", msg);
  }
  function link() {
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
  }
  function draw(spec) {
    return spec.figures.reduce(function (done, f) {
      return done.then(function () {
        f.layout.template = spec.template;
        return Plotly.newPlot(f.id, f.data, f.layout, spec.config).then(function (gd) {
          return f.frames ? Plotly.addFrames(gd, f.frames) : gd;
        });
      });
    }, Promise.resolve());
  }
  if (typeof DecompressionStream === "undefined") {
    fail("This browser cannot unpack the plots (it lacks DecompressionStream); open the " +
         "report in a current Firefox, Chrome, Edge or Safari.");
    return;
  }
  var packed = atob(document.getElementById("gpmform-plotlyjs").textContent.trim());
  var bytes = new Uint8Array(packed.length);
  for (var i = 0; i < packed.length; i++) { bytes[i] = packed.charCodeAt(i); }
  // the bytes go straight into the stream (no Blob: its reads go through the browser
  // process, which headless Chromium's virtual time can stall)
  var inflate = new DecompressionStream("deflate");
  var writer = inflate.writable.getWriter();
  writer.write(bytes);
  writer.close();
  new Response(inflate.readable).text().then(function (code) {
    var s = document.createElement("script");
    s.textContent = code;
    document.head.appendChild(s);
    return draw(JSON.parse(document.getElementById("gpmform-figures").textContent));
  }).then(function () {
    if (note) { note.remove(); }
    link();
  }, function (err) { fail("The plots could not be drawn: " + err); });
})();
"""
