"""What the static figures and report.html draw, prepared once per plan.

:func:`prepare` reads a plan (a live :class:`gpmform.Plan` or a plan read back from its
folder; the attributes read are listed below) and returns a frozen :class:`ReportData`:
every time series decimated to what a screen resolves, the terrain grid of the view, the
keep-out outlines, the formation snapshots and animation frames, the bounds and the view
extent. :mod:`gpmform.report.figures` (Matplotlib) and :mod:`gpmform.report.html`
(Plotly) draw from it and compute nothing of their own; the full data stays in the plan
folder.

Decimation (:func:`decimate`) keeps, in each of ``max_points / 2`` equal buckets of
samples, the sample of the smallest and of the largest value (and the first and last
sample), so every trace keeps its extremes and its envelope at the resolution of a
1400-pixel-wide page; runs of equal values shrink to their two ends.

Plan attributes read (V vehicles, M dense samples):

===========================  ====================  ==========================================
``t``                        ndarray (M,)          time [s], strictly increasing
``vehicle_names``            list of str, (V,)     "leader" is the leader (else vehicle 0)
``states``                   ndarray (V, M, 12)    x, y, z [m], v [m/s], phi, theta, psi [rad],
                                                   their rates [rad/s]
``controls``                 ndarray (V, M, 4)     U1 [N], U2 pitch, U3 roll, U4 yaw [N·m]
``formation_error``          ndarray (V, M, 3)     p_leader - p_i - offset_i [m]
``control_bounds``           ndarray (4, 2)        lower, upper of U1..U4
``state_bounds``             ndarray (12, 2)       lower, upper (may be +-inf)
``formation_tolerance_m``    float                 per-axis formation tolerance [m]
``terrain``                  object or None        ``height(x, y)``, ``height_exact(x, y)``,
                                                   ``height_grid(xl, yl, n)``
``keepouts``                 sequence              items with ``x_m, y_m, radius_m``
``ceiling_m``                float                 flight ceiling [m] (NaN: unknown)
``safety_distance_m``        float                 R_s added to each keep-out radius [m]
``start_m``, ``goal_m``      ndarray (3,)          leader start and goal [m]
``wind_world``               ndarray (M, 3)        wind at the leader [m/s] (NaN: unknown)
``vehicle_wind`` (optional)  ndarray (V, M, 3)     the wind each vehicle met [m/s]
``summary``                  dict                  status, formulation, solver, objective
``scenario`` (optional)      Scenario              ``formation.frame`` when the summary
                                                   lacks ``formation_frame``; its ``wind``
                                                   for the top view's wind arrows
``zones`` (optional)         sequence              no-fly zones: ``name``, ``polygon``
                                                   (shapely), ``vertices`` (n, 2) [m]
``site`` (optional)          Site or None          ``to_geodetic(enu)``: latitude/longitude
``ground_clearance_m``       float (optional)      least height above the ground [m]
``max_agl_m`` (optional)     float                 ceiling above the ground [m] (NaN: none)
===========================  ====================  ==========================================

The height above ground of each vehicle is its z minus the terrain's ``height_exact``
(the data itself: the raster of an elevation model, the seed's exact |.| for the peaks),
as the verification measures it. Over an elevation model (a terrain with ``extent_m``)
the top view gets a hillshade of the terrain grid (Matplotlib's ``LightSource``, light
from the north-west); at a site, latitude/longitude along the axes through the origin
(at its height) and per path sample.

The formation snapshots connect the vehicles' actual positions at the snapshot times, so a
formation that turns with its leader (``formation.frame = "heading"``) or contracts is
drawn in its rotated and scaled shape. The formation error is drawn as the plan holds it:
``p_L - p_i - offset_i`` in world axes for the ``world`` frame, ``R_z(psi_L)^T (p_i - p_L)
- r_i`` in the leader's frame (forward, left, up) for the ``heading`` frame (the
verification's convention, :meth:`gpmform.formation.FormationModel.formation_error`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = [
    "COLORS",
    "KeepOut",
    "Path3",
    "Zone",
    "ReportData",
    "Series",
    "decimate",
    "decimate_indices",
    "formation_frame",
    "ground_track_heading",
    "outline",
    "prepare",
]

#: Points per time-series trace: 600 buckets of min and max over a plot about 1300 px wide
#: keep the drawn envelope within about 2 px of the full data (benchmarks/outputs.py).
MAX_POINTS = 1200
#: Points per 3D / top-view path (uniform, plus each coordinate's extremes).
PATH_POINTS = 1000
#: Terrain samples per side of the view (120 x 120 over the flight area).
TERRAIN_GRID = 120
SNAPSHOT_EVERY_S = 50.0
#: Below this horizontal speed [m/s] the ground-track heading atan2(v_y, v_x) is not drawn
#: (the seed arrives in hover, where the direction of a vanishing velocity is noise).
HEADING_MIN_SPEED_MPS = 0.2
N_FRAMES = 120
#: The leader black, then Matplotlib's / Plotly's ten-colour cycle (tab10) for followers.
COLORS = ("#000000", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
          "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
_RING_POINTS = 49


@dataclass(frozen=True)
class Series:
    """One decimated trace: samples ``y`` at times ``t`` (a subset of the plan's samples)."""

    t: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class Path3:
    """One vehicle's decimated path: times (k,) and positions (k, 3) [m]."""

    t: np.ndarray
    p: np.ndarray


@dataclass(frozen=True)
class KeepOut:
    """A keep-out cylinder: centre, radius and radius + R_s [m]; ring outlines (2, 49)."""

    x_m: float
    y_m: float
    radius_m: float
    outer_m: float
    ring: np.ndarray
    outer_ring: np.ndarray


@dataclass(frozen=True)
class Zone:
    """A no-fly zone: its name, its outline (2, n + 1) and the outline of the polygon
    buffered by R_s (2, k) [m], both closed (first point repeated); ``label_xy`` a point
    inside the polygon for its name [m]."""

    name: str
    ring: np.ndarray
    outer_ring: np.ndarray
    label_xy: tuple[float, float]


@dataclass(frozen=True)
class ReportData:
    """Everything a figure or the report draws of one plan (see the module docstring).

    ``t`` is the plan's full time grid (M,). Per-axis series are indexed
    ``[axis][vehicle]``; the leader's formation error is zero. ``wind`` is None when the
    wind is unknown; ``terrain`` is ``(gx (n,), gy (n,), gz (n, n))`` over ``area`` or None.
    ``formation_frame`` is ``"world"`` or ``"heading"`` (the frame of ``formation_error``).
    ``heading_deg`` is the leader's ground-track heading atan2(v_y, v_x) [deg], taken
    within 180 deg of its yaw and NaN below ``HEADING_MIN_SPEED_MPS``; ``speed_diff[i]``
    is vehicle i's horizontal speed minus the leader's [m/s]. ``snapshot_outline[k]``
    (n, 3) connects the vehicles at ``snapshot_t[k]`` around their convex hull in the
    horizontal plane (closed: first point repeated), or along the line they form (drawn
    from the vehicles' positions, so rotated and scaled as flown). ``scale`` is the
    formation scale s(t) of a reconfiguring formation (``plan.scale``), else None.
    ``vehicle_wind_speed[i]`` is |w| at vehicle i along its flight (empty when unknown);
    ``wind_arrows`` is ``(x (n, n), y, u, v, t_s, h_m)``: the horizontal wind on a grid
    over ``area`` at time ``t_s`` (mid-flight) and ``h_m`` above the ground (the leader's
    height above the ground then), or None without the scenario's wind.
    ``zones`` are the no-fly polygons; ``hag[i]`` is vehicle i's height above the exact
    terrain [m] (empty without terrain), against ``ground_clearance_m`` and ``max_agl_m``
    (NaN: not set). ``relief`` (n, n) is the hillshade in [0, 1] of ``terrain`` over an
    elevation model (else None). At a site, ``geo_x`` is (x (k,), longitude (k,)) along
    y = 0 and ``geo_y`` (y (k,), latitude (k,)) along x = 0, at the origin's height
    [m, deg], and ``paths_geo[i]`` the (latitude, longitude) of ``paths[i]`` (k, 2) [deg].
    """

    names: tuple[str, ...]
    lead: int
    colors: tuple[str, ...]
    followers: tuple[int, ...]
    t: np.ndarray
    t_span: tuple[float, float]
    summary: Mapping[str, Any]
    controls: tuple[Series, ...]
    control_bounds: np.ndarray
    attitude_deg: tuple[Series, ...]
    attitude_bounds_deg: np.ndarray
    formation_error: tuple[tuple[Series, ...], ...]
    formation_error_max: np.ndarray
    formation_tolerance_m: float
    positions: tuple[tuple[Series, ...], ...]
    z_range: tuple[float, float]
    ground_under_leader: Series | None
    wind: tuple[Series, ...] | None
    paths: tuple[Path3, ...]
    area: tuple[float, float, float, float]
    terrain: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    keepouts: tuple[KeepOut, ...]
    ceiling_m: float
    safety_distance_m: float
    start_m: np.ndarray
    goal_m: np.ndarray
    snapshot_t: np.ndarray
    snapshot_p: np.ndarray
    frame_t: np.ndarray
    frame_p: np.ndarray
    frame_wind: np.ndarray
    formation_frame: str = "world"
    heading_deg: Series | None = None
    speed_diff: tuple[Series, ...] = ()
    snapshot_outline: tuple[np.ndarray, ...] = ()
    scale: Series | None = None
    vehicle_wind_speed: tuple[Series, ...] = ()
    wind_arrows: tuple[np.ndarray, ...] | None = None
    zones: tuple[Zone, ...] = ()
    hag: tuple[Series, ...] = ()
    ground_clearance_m: float = math.nan
    max_agl_m: float = math.nan
    relief: np.ndarray | None = None
    geo_x: tuple[np.ndarray, np.ndarray] | None = None
    geo_y: tuple[np.ndarray, np.ndarray] | None = None
    paths_geo: tuple[np.ndarray, ...] = ()


# ---------------------------------------------------------------------- decimation
def decimate_indices(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Sorted sample indices of ``y`` (M,) to draw: at most ``max_points``.

    Up to ``max_points`` samples are all kept; beyond, ``max_points // 2 - 1`` buckets of
    equal length each give the index of their smallest and of their largest value, and the
    first and last sample are kept. Interior samples of a run of equal values are dropped
    either way. NaN never counts as an extreme.
    """
    y = np.asarray(y, dtype=float)
    m = y.size
    if m <= max_points:
        idx = np.arange(m)
    else:
        n_b = max(1, max_points // 2 - 1)
        bucket = (np.arange(m) * n_b) // m  # n_b buckets, lengths differ by at most 1
        nan = np.isnan(y)
        i_lo = _first_per_bucket(bucket, np.where(nan, np.inf, y))
        i_hi = _first_per_bucket(bucket, np.where(nan, np.inf, -y))
        idx = np.unique(np.concatenate(([0, m - 1], i_lo, i_hi)))
    if idx.size > 2:
        v = y[idx]
        flat = (v[1:-1] == v[:-2]) & (v[1:-1] == v[2:])
        idx = idx[np.r_[True, ~flat, True]]
    return idx


def _first_per_bucket(bucket: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Index of the smallest ``key`` in each run of equal ``bucket`` (sorted buckets)."""
    order = np.lexsort((key, bucket))
    return order[np.r_[0, np.flatnonzero(np.diff(bucket[order])) + 1]]


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> Series:
    """The samples of ``(t, y)`` at :func:`decimate_indices` of ``y``."""
    idx = decimate_indices(y, max_points)
    return Series(np.asarray(t, float)[idx], np.asarray(y, float)[idx])


def _path_indices(p: np.ndarray, max_points: int = PATH_POINTS) -> np.ndarray:
    m = p.shape[0]
    stride = max(1, math.ceil(m / max_points))
    ext = np.concatenate([np.argmin(p, axis=0), np.argmax(p, axis=0)])
    return np.unique(np.concatenate([np.arange(0, m, stride), [m - 1], ext]))


# ---------------------------------------------------------------------- checks
def validated(plan: Any) -> tuple[np.ndarray, list[str]]:
    """Check the shapes the figures rely on; return (t, names).

    Raises
    ------
    ValueError
        A field has the wrong shape (the message names ``plan.FIELD`` and the shape).
    """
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
    for name, shape in expect.items():
        got = np.shape(getattr(plan, name))
        if got != shape:
            raise ValueError(
                f"plan.{name} must have shape {shape} for {n_v} vehicles and {n_t} samples "
                f"(got {got}); check plan.vehicle_names and plan.t"
            )
    return t, names


# ---------------------------------------------------------------------- geometry
def leader_index(names: Sequence[str]) -> int:
    return list(names).index("leader") if "leader" in names else 0


def vehicle_colors(names: Sequence[str]) -> tuple[str, ...]:
    """The leader black, the followers through the ten-colour cycle in order."""
    lead = leader_index(names)
    out, k = [], 0
    for i in range(len(names)):
        if i == lead:
            out.append(COLORS[0])
        else:
            out.append(COLORS[1 + k % (len(COLORS) - 1)])
            k += 1
    return tuple(out)


def flight_area(
    xy: np.ndarray, points: np.ndarray, keepouts: Sequence[KeepOut]
) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) [m] around the paths ``xy`` (., 2), ``points`` and the R_s circles.

    A margin of 6 % of the larger side (at least 10 m); neither side shorter than 30 % of
    the larger, so a straight flight does not give a sliver.
    """
    pts = [np.asarray(xy, float).reshape(-1, 2), np.asarray(points, float).reshape(-1, 2)]
    for k in keepouts:
        pts.append(np.array([[k.x_m - k.outer_m, k.y_m - k.outer_m],
                             [k.x_m + k.outer_m, k.y_m + k.outer_m]]))  # fmt: skip
    allp = np.concatenate(pts)
    (x0, y0), (x1, y1) = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
    span = max(x1 - x0, y1 - y0, 10.0)
    pad = max(0.06 * span, 10.0)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hx = max((x1 - x0) / 2, 0.15 * span) + pad
    hy = max((y1 - y0) / 2, 0.15 * span) + pad
    return (float(cx - hx), float(cx + hx), float(cy - hy), float(cy + hy))


def _zones(plan: Any, r_s: float) -> tuple[Zone, ...]:
    """Each no-fly polygon's outline and, with shapely, that of the polygon grown by R_s."""
    out = []
    for z in getattr(plan, "zones", None) or ():
        ring = np.asarray(z.vertices, float)
        ring = np.vstack([ring, ring[:1]]).T
        outer = z.polygon.buffer(r_s) if r_s > 0 else z.polygon
        inside = z.polygon.point_on_surface()
        out.append(Zone(str(z.name), ring, np.asarray(outer.exterior.coords, float).T,
                        (float(inside.x), float(inside.y))))  # fmt: skip
    return tuple(out)


def _hag(t: np.ndarray, st: np.ndarray, terrain: Any) -> tuple[Series, ...]:
    """Each vehicle's z minus the exact terrain under it [m], decimated."""
    if terrain is None:
        return ()
    out = []
    for i in range(st.shape[0]):
        ground = np.asarray(terrain.height_exact(st[i, :, 0], st[i, :, 1]), float)
        out.append(decimate(t, st[i, :, 2] - ground))
    return tuple(out)


#: Light for the hillshade: from the north-west, 45 deg up (cartography's convention).
RELIEF_AZIMUTH_DEG, RELIEF_ALTITUDE_DEG = 315.0, 45.0


def _relief(plan: Any, grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None):
    """The hillshade (ny, nx) in [0, 1] of the terrain grid over an elevation model."""
    if grid is None or not hasattr(plan.terrain, "extent_m"):
        return None
    from matplotlib.colors import LightSource

    gx, gy, gz = grid
    if gx.size < 3 or gy.size < 3:
        return None
    ls = LightSource(azdeg=RELIEF_AZIMUTH_DEG, altdeg=RELIEF_ALTITUDE_DEG)
    # LightSource reads rows from north to south (an image); the grid's rows run north
    z = np.nan_to_num(gz[::-1], nan=float(np.nanmin(gz)) if np.isfinite(gz).any() else 0.0)
    shade = ls.hillshade(z, dx=float(gx[1] - gx[0]), dy=float(gy[1] - gy[0]))
    return np.asarray(shade[::-1], float)


#: Samples of the latitude/longitude tables along the axes (linear between them: across
#: kilometres the conversion is straight to well below a metre)
_GEO_SAMPLES = 65


def _geo(plan: Any, area: tuple[float, float, float, float], paths: Sequence[Path3]):
    """(geo_x, geo_y, paths_geo) at a site, else (None, None, ())."""
    site = getattr(plan, "site", None)
    if site is None:
        return None, None, ()
    x0, x1, y0, y1 = area
    span = max(x1 - x0, y1 - y0)  # wide enough for any tick the axes may ask for
    xs = np.linspace(x0 - span, x1 + span, _GEO_SAMPLES)
    ys = np.linspace(y0 - span, y1 + span, _GEO_SAMPLES)
    zero = np.zeros_like(xs)
    _, lon, _ = site.to_geodetic(np.stack([xs, zero, zero], axis=1))
    lat, _, _ = site.to_geodetic(np.stack([zero, ys, zero], axis=1))
    paths_geo = []
    for p in paths:
        la, lo, _ = site.to_geodetic(p.p)
        paths_geo.append(np.stack([la, lo], axis=1))
    return (xs, np.asarray(lon, float)), (ys, np.asarray(lat, float)), tuple(paths_geo)


def _keepouts(plan: Any) -> tuple[KeepOut, ...]:
    r_s = float(plan.safety_distance_m)
    th = np.linspace(0.0, 2.0 * np.pi, _RING_POINTS)
    ring = np.stack([np.cos(th), np.sin(th)])
    out = []
    for k in plan.keepouts:
        centre = np.array([[k.x_m], [k.y_m]], dtype=float)
        out.append(
            KeepOut(float(k.x_m), float(k.y_m), float(k.radius_m), float(k.radius_m + r_s),
                    centre + k.radius_m * ring, centre + (k.radius_m + r_s) * ring)
        )  # fmt: skip
    return tuple(out)


def snapshot_indices(t: np.ndarray, every_s: float = SNAPSHOT_EVERY_S) -> np.ndarray:
    """Samples about every ``every_s`` from the start, and the end unless just after one."""
    times = np.arange(t[0], t[-1] + 1e-9, every_s)
    if t[-1] - times[-1] > 0.25 * every_s:
        times = np.append(times, t[-1])
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    return np.unique(idx)


def frame_indices(m: int, n: int = N_FRAMES) -> np.ndarray:
    """``n`` samples (or all ``m``) spaced evenly over the flight, first and last included."""
    return np.unique(np.linspace(0, m - 1, min(m, n)).round().astype(int))


# ---------------------------------------------------------------------- prepare
def _per_axis(t: np.ndarray, a: np.ndarray, vehicles: Sequence[int]) -> tuple:
    """``a`` (V, M, 3) as [axis][vehicle] series."""
    return tuple(tuple(decimate(t, a[i, :, j]) for i in vehicles) for j in range(a.shape[2]))


def _formation_error(plan: Any, states: np.ndarray) -> np.ndarray:
    """The plan's formation error with values below the folder's precision set to 0.

    trajectory.csv keeps 10 significant digits: below 1e-8 of the largest coordinate an
    error is rounding noise (a transformed plan's followers are the shifted leader).
    """
    e = np.asarray(plan.formation_error, float)
    scale = max(1.0, float(np.nanmax(np.abs(states[:, :, 0:3]))))
    return np.where(np.abs(e) < 1e-8 * scale, 0.0, e)


def _terrain_grid(plan: Any, area: tuple[float, float, float, float]):
    if plan.terrain is None:
        return None
    x0, x1, y0, y1 = area
    gx, gy, gz = plan.terrain.height_grid((x0, x1), (y0, y1), TERRAIN_GRID)
    return np.asarray(gx, float)[0], np.asarray(gy, float)[:, 0], np.asarray(gz, float)


def _wind(t: np.ndarray, w: np.ndarray) -> tuple[Series, ...] | None:
    if not np.any(np.isfinite(w)):
        return None
    comps = [decimate(t, w[:, j]) for j in range(3)]
    return (*comps, decimate(t, np.linalg.norm(w, axis=1)))


def formation_frame(plan: Any) -> str:
    """``"heading"`` or ``"world"``: from the summary's ``formation_frame``, else the
    scenario's ``formation.frame``, else ``"world"``."""
    summary = getattr(plan, "summary", None) or {}
    frame = summary.get("formation_frame")
    if frame is None:
        formation = getattr(getattr(plan, "scenario", None), "formation", None)
        frame = getattr(formation, "frame", "world")
    return str(frame)


def ground_track_heading(v: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """atan2(v_y, v_x) [rad] of velocities ``v`` (M, >=2), shifted by whole turns to lie
    within pi of the yaw ``psi`` (M,); NaN below ``HEADING_MIN_SPEED_MPS``."""
    chi = np.arctan2(v[:, 1], v[:, 0])
    chi = psi + (chi - psi + np.pi) % (2.0 * np.pi) - np.pi
    return np.where(np.hypot(v[:, 0], v[:, 1]) >= HEADING_MIN_SPEED_MPS, chi, np.nan)


def outline(points: np.ndarray) -> np.ndarray:
    """The vehicles ``points`` (V, 3) joined in a ring around their horizontal convex hull
    (first point repeated), or, when they span no area, along their line (open)."""
    pts = np.asarray(points, float)
    xy = pts[:, :2]
    if len(pts) >= 3:
        try:
            ring = ConvexHull(xy).vertices
            return pts[np.r_[ring, ring[0]]]
        except QhullError:  # collinear or coincident vehicles
            pass
    centred = xy - xy.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0] if len(pts) > 1 else np.ones(2)
    return pts[np.argsort(centred @ axis, kind="stable")]


def _speed_diff(t: np.ndarray, st: np.ndarray, lead: int) -> tuple[Series, ...]:
    speed = np.hypot(st[:, :, 3], st[:, :, 4])
    return tuple(decimate(t, speed[i] - speed[lead]) for i in range(st.shape[0]))


def prepare(plan: Any) -> ReportData:
    """Decimate and lay out what the figures and the report draw of ``plan``.

    Raises
    ------
    ValueError
        A field of ``plan`` has the wrong shape (see :func:`validated`).
    """
    if isinstance(plan, ReportData):
        return plan
    t, names = validated(plan)
    lead = leader_index(names)
    n_v = len(names)
    st = np.asarray(plan.states, float)
    u = np.asarray(plan.controls, float)
    err = _formation_error(plan, st)
    followers = tuple(i for i in range(n_v) if i != lead)
    wind = np.asarray(plan.wind_world, float)
    keepouts = _keepouts(plan)
    zones = _zones(plan, float(plan.safety_distance_m))
    start, goal = np.asarray(plan.start_m, float), np.asarray(plan.goal_m, float)
    marks = [np.stack([start[:2], goal[:2]]), *(z.outer_ring.T for z in zones)]
    area = flight_area(st[:, :, 0:2], np.concatenate(marks), keepouts)
    terrain = _terrain_grid(plan, area)
    ground = None
    if plan.terrain is not None:
        h = np.asarray(plan.terrain.height(st[lead, :, 0], st[lead, :, 1]), float)
        ground = decimate(t, h)
    z_hi = float(np.nanmax(st[:, :, 2]))
    z_lo = float(np.nanmin(st[:, :, 2]))
    if terrain is not None:
        z_hi, z_lo = max(z_hi, float(terrain[2].max())), min(z_lo, float(terrain[2].min()))
    paths = []
    for i in range(n_v):
        k = _path_indices(st[i, :, 0:3])
        paths.append(Path3(t[k], st[i, k, 0:3]))
    snap = snapshot_indices(t)
    if getattr(plan, "scale", None) is not None:  # and the formation at its smallest
        snap = np.union1d(snap, [int(np.argmin(plan.scale))])
    frames = frame_indices(t.size)
    geo_x, geo_y, paths_geo = _geo(plan, area, paths)
    sb = np.asarray(plan.state_bounds, float)
    psi_lead = st[lead, :, 8]
    return ReportData(
        names=tuple(names),
        lead=lead,
        colors=vehicle_colors(names),
        followers=followers,
        t=t,
        t_span=(float(t[0]), float(t[-1])),
        summary=dict(getattr(plan, "summary", None) or {}),
        controls=tuple(decimate(t, u[lead, :, j]) for j in range(4)),
        control_bounds=np.asarray(plan.control_bounds, float),
        attitude_deg=tuple(decimate(t, np.degrees(st[lead, :, 6 + j])) for j in range(3)),
        attitude_bounds_deg=np.degrees(sb[6:9]),
        formation_error=_per_axis(t, err, range(n_v)),
        formation_error_max=(  # of the plan's values, as the verification reports them
            np.max(np.abs(np.asarray(plan.formation_error, float)[list(followers)]), axis=(0, 1))
            if followers
            else np.zeros(3)
        ),
        formation_tolerance_m=float(plan.formation_tolerance_m),
        positions=_per_axis(t, st[:, :, 0:3], range(n_v)),
        z_range=(min(z_lo, 0.0), z_hi),
        ground_under_leader=ground,
        wind=_wind(t, wind),
        paths=tuple(paths),
        area=area,
        terrain=terrain,
        keepouts=keepouts,
        ceiling_m=float(plan.ceiling_m),
        safety_distance_m=float(plan.safety_distance_m),
        start_m=start,
        goal_m=goal,
        snapshot_t=t[snap],
        snapshot_p=np.transpose(st[:, snap, 0:3], (1, 0, 2)),
        frame_t=t[frames],
        frame_p=np.transpose(st[:, frames, 0:3], (1, 0, 2)),
        frame_wind=np.nan_to_num(wind[frames]),
        formation_frame=formation_frame(plan),
        heading_deg=decimate(t, np.degrees(ground_track_heading(st[lead, :, 3:5], psi_lead))),
        speed_diff=_speed_diff(t, st, lead),
        snapshot_outline=tuple(outline(st[:, k, 0:3]) for k in snap),
        scale=_scale(plan, t),
        vehicle_wind_speed=_vehicle_wind(plan, t, n_v),
        wind_arrows=_wind_arrows(plan, t, st, lead, area),
        zones=zones,
        hag=_hag(t, st, plan.terrain),
        ground_clearance_m=float(getattr(plan, "ground_clearance_m", math.nan)),
        max_agl_m=float(getattr(plan, "max_agl_m", math.nan)),
        relief=_relief(plan, terrain),
        geo_x=geo_x,
        geo_y=geo_y,
        paths_geo=paths_geo,
    )


#: wind arrows per side of the top view's grid
WIND_ARROWS = 15


def _vehicle_wind(plan: Any, t: np.ndarray, n_v: int) -> tuple[Series, ...]:
    """|w| met by each vehicle, decimated (empty when the plan cannot say)."""
    try:
        w = np.asarray(plan.vehicle_wind, float)
    except (AttributeError, ValueError, TypeError):
        return ()
    if w.shape != (n_v, t.size, 3) or not np.all(np.isfinite(w)):
        return ()
    return tuple(decimate(t, np.linalg.norm(w[i], axis=1)) for i in range(n_v))


def _wind_arrows(plan: Any, t: np.ndarray, st: np.ndarray, lead: int, area) -> tuple | None:
    """The horizontal wind over the view at mid-flight, at the leader's height above the
    ground then (see :class:`ReportData`)."""
    wind = getattr(getattr(plan, "scenario", None), "wind", None)
    if wind is None:
        return None
    k = int(np.searchsorted(t, 0.5 * (t[0] + t[-1])))
    k = min(k, t.size - 1)
    x0, x1, y0, y1 = area
    gx, gy = np.meshgrid(np.linspace(x0, x1, WIND_ARROWS), np.linspace(y0, y1, WIND_ARROWS))
    p = st[lead, k, 0:3]
    terrain = getattr(plan, "terrain", None)
    if terrain is not None:
        h = float(p[2] - np.asarray(terrain.height(p[0], p[1]), float))
        gz = np.asarray(terrain.height(gx, gy), float) + h
    else:
        h, gz = float(p[2]), np.full_like(gx, p[2])
    try:
        v = np.asarray(wind.velocity_world(np.full(gx.shape, t[k]), np.stack([gx, gy, gz])))
    except (TypeError, ValueError):  # a wind that cannot be evaluated here
        return None
    if v.shape != (3, *gx.shape) or not np.all(np.isfinite(v)):
        return None
    return gx, gy, v[0], v[1], float(t[k]), h


def _scale(plan: Any, t: np.ndarray) -> Series | None:
    """The decimated formation scale s(t) of a plan that stores one (else None)."""
    s = getattr(plan, "scale", None)
    if s is None:
        return None
    s = np.asarray(s, dtype=float)
    if s.shape != t.shape:
        raise ValueError(f"plan.scale must have shape {t.shape} (got {s.shape})")
    return decimate(t, s)
