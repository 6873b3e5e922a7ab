"""Figures of a plan: files, structure (axes, lines, patches, labels), the decimated data
they draw, atomic and parallel writing, and the same bytes for the same plan.

The plan is synthetic: the leader flies a smooth arc around one peak, five followers keep
a triangle (rows of 1, 2, 3) behind it with small analytic formation errors; 2401 samples,
so every time series is decimated to at most ``prep.MAX_POINTS``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from mpl_toolkits.mplot3d import Axes3D

from gpmform.report import (
    FIGURE_FILES,
    fig_attitude,
    fig_controls,
    fig_formation_error,
    fig_height_above_ground,
    fig_positions,
    fig_topview,
    fig_view3d,
    fig_wind,
    prep,
    write_figures,
)
from gpmform.world import Terrain, terrain_from_dict

EXPECTED_FILES = [
    "fig3_controls.png",
    "fig4_attitude.png",
    "fig5_formation_error.png",
    "fig6_positions.png",
    "fig7_height_above_ground.png",
    "view3d.png",
    "topview.png",
    "wind.png",
]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NAMES = ["leader"] + [f"follower{i}" for i in range(1, 6)]


@dataclass
class FakePlan:
    t: np.ndarray
    vehicle_names: list[str]
    states: np.ndarray
    controls: np.ndarray
    rotor_speeds: np.ndarray
    formation_error: np.ndarray
    control_bounds: np.ndarray
    state_bounds: np.ndarray
    formation_tolerance_m: float
    terrain: Terrain
    keepouts: tuple
    ceiling_m: float
    safety_distance_m: float
    start_m: np.ndarray
    goal_m: np.ndarray
    wind_world: np.ndarray
    summary: dict = field(default_factory=dict)


def _triangle_offsets(spacing_m: float) -> np.ndarray:
    """Offsets (leader minus follower) of rows of 2 and 3 behind the leader [m]."""
    out = []
    for row, n in ((1, 2), (2, 3)):
        for k in range(n):
            out.append([row * spacing_m, (k - (n - 1) / 2) * spacing_m, 0.0])
    return np.asarray(out)


def make_plan(duration_s: float = 120.0, hz: float = 20.0) -> FakePlan:
    terrain = terrain_from_dict(
        {
            "base": {"length_scale_m": 100.0, "amplitude_m": 0.25},
            "peaks": [
                {"x_m": 250.0, "y_m": 250.0, "height_m": 40.0, "sigma_x_m": 50.0,
                 "sigma_y_m": 50.0},
                {"x_m": 420.0, "y_m": 120.0, "height_m": 25.0, "sigma_x_m": 40.0,
                 "sigma_y_m": 40.0},
            ],
        }
    )  # fmt: skip
    ceiling = 10.0
    keepouts = terrain.keepouts(ceiling)
    t = np.linspace(0.0, duration_s, int(duration_s * hz) + 1)
    s = t / duration_s
    start, goal = np.array([20.0, 20.0, 2.0]), np.array([500.0, 500.0, 2.0])
    # straight line bent to the upper left of the peak at (250, 250)
    normal = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)
    bend = 140.0 * np.sin(np.pi * s)
    p = start + s[:, None] * (goal - start) + bend[:, None] * normal
    p[:, 2] = 2.0 + 5.0 * np.sin(np.pi * s) ** 2
    v = np.gradient(p, t, axis=0)
    yaw = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    roll = 0.05 * np.sin(2 * np.pi * s)
    pitch = 0.03 * np.cos(3 * np.pi * s)
    ang = np.stack([roll, pitch, yaw], axis=1)
    rates = np.gradient(ang, t, axis=0)
    leader = np.concatenate([p, v, ang, rates], axis=1)

    offsets = _triangle_offsets(5.0)
    n_v, n_t = len(NAMES), t.size
    states = np.empty((n_v, n_t, 12))
    err = np.zeros((n_v, n_t, 3))
    states[0] = leader
    for i in range(1, n_v):
        err[i] = 0.04 * np.sin(2 * np.pi * s[:, None] * (i + np.arange(3)) / 3 + i)
        states[i] = leader
        states[i, :, :3] = p - offsets[i - 1] - err[i]
    u = np.empty((n_v, n_t, 4))
    u[..., 0] = 4.5 + 3.0 * np.sin(2 * np.pi * s)
    u[..., 1] = 2e-3 * np.sin(4 * np.pi * s)  # tiny next to its ±0.67 bound
    u[..., 2] = 0.4 * np.sin(2 * np.pi * s)
    u[..., 3] = 1e-4 * np.cos(2 * np.pi * s)
    wind = np.stack([3.3 + 0.5 * np.sin(t / 7), 0.4 * np.cos(t / 5), 0.1 * np.sin(t / 3)], 1)
    sb = np.full((12, 2), [-np.inf, np.inf])
    sb[3:6] = [-5, 5]
    sb[6] = [-np.pi, np.pi]
    sb[7:9] = [-np.pi / 3, np.pi / 3]
    sb[9:12] = [-1.7, 1.7]
    return FakePlan(
        t=t,
        vehicle_names=list(NAMES),
        states=states,
        controls=u,
        rotor_speeds=np.full((n_v, n_t, 4), 500.0),
        formation_error=err,
        control_bounds=np.array([[0.0, 12.03], [-0.67, 0.67], [-0.67, 0.67], [-0.2, 0.2]]),
        state_bounds=sb,
        formation_tolerance_m=0.1,
        terrain=terrain,
        keepouts=keepouts,
        ceiling_m=ceiling,
        safety_distance_m=5.0,
        start_m=start,
        goal_m=goal,
        wind_world=wind,
        summary={"status": "verified", "formulation": "transformed", "solver": "ipopt",
                 "objective": 12345.6},
    )  # fmt: skip


@pytest.fixture(scope="module")
def plan() -> FakePlan:
    p = make_plan()
    assert len(p.keepouts) >= 1, "the test terrain must give at least one keep-out"
    return p


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    assert data[-8:-4] == b"IEND", f"{path.name} is truncated"
    return struct.unpack(">II", data[16:24])


def _labelled_lines(ax) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def assert_draws_samples_of(line: Line2D, t: np.ndarray, y: np.ndarray, atol: float = 0) -> None:
    """The line is a decimation of (t, y): at most MAX_POINTS of its samples (values within
    ``atol``), the first and last among them, its minimum and maximum kept, and within 0.5 %
    of its range of the full data everywhere between the points drawn (linear interpolation).
    """
    xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    assert xd.size <= prep.MAX_POINTS < t.size, "the test plan must be decimated"
    idx = np.searchsorted(t, xd)
    np.testing.assert_array_equal(t[idx], xd)  # drawn times are sample times
    np.testing.assert_allclose(yd, y[idx], rtol=0, atol=atol)  # ... with their sample values
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert yd.min() == pytest.approx(y.min(), abs=atol)
    assert yd.max() == pytest.approx(y.max(), abs=atol)
    gap = np.max(np.abs(np.interp(t, xd, yd) - y))
    assert gap <= 5e-3 * max(np.ptp(y), 1e-12), f"decimation deviates by {gap:.3g}"


def test_write_figures_writes_every_png(plan, tmp_path):
    out = tmp_path / "new" / "dir"
    paths = write_figures(plan, out, dpi=60)
    assert [p.name for p in paths] == EXPECTED_FILES
    assert list(FIGURE_FILES) == EXPECTED_FILES
    assert sorted(p.name for p in out.iterdir()) == sorted(EXPECTED_FILES), "stray files left"
    for p in paths:
        assert p.parent == out
        assert p.stat().st_size > 10_000, f"{p.name} is suspiciously small"
        w, h = _png_size(p)
        assert w >= 300 and h >= 300, f"{p.name} is {w}x{h}"


def test_dpi_scales_the_image(plan, tmp_path):
    (small,) = [p for p in write_figures(plan, tmp_path / "a", dpi=50) if "wind" in p.name]
    (large,) = [p for p in write_figures(plan, tmp_path / "b", dpi=100) if "wind" in p.name]
    ws, hs = _png_size(small)
    wl, hl = _png_size(large)
    assert wl == pytest.approx(2 * ws, abs=2) and hl == pytest.approx(2 * hs, abs=2)


def test_every_function_returns_a_figure_with_a_title(plan):
    for make in FIGURE_FILES.values():
        fig = make(plan)
        assert isinstance(fig, Figure)
        title = fig.get_suptitle()
        assert title and "verified" in title and "transformed" in title


def test_controls_four_panels_units_and_dashed_bounds(plan):
    fig = fig_controls(plan)
    axs = fig.axes
    assert len(axs) == 4
    units = ["[N]", "[N·m]", "[N·m]", "[N·m]"]
    for j, (ax, unit) in enumerate(zip(axs, units, strict=True)):
        assert ax.get_ylabel().startswith(f"U{j + 1}") and ax.get_ylabel().endswith(unit)
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        ys = sorted(float(ln.get_ydata()[0]) for ln in dashed)
        assert ys == pytest.approx(sorted(plan.control_bounds[j])), f"U{j + 1} bounds"
        # the leader's control is the solid line
        (solid,) = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
        assert_draws_samples_of(solid, plan.t, plan.controls[0, :, j])
    assert axs[-1].get_xlabel() == "time t [s]"


def test_controls_bounds_do_not_flatten_tiny_signals(plan):
    fig = fig_controls(plan)
    u1, u2, u3, u4 = fig.axes
    # U1 (1.5..7.5 N) next to [0, 12.03] and U3 (±0.4) next to ±0.67: bounds in view
    lo, hi = u1.get_ylim()
    assert lo <= 0.0 and hi >= 12.03
    lo, hi = u3.get_ylim()
    assert lo <= -0.67 and hi >= 0.67
    # U2 (±2e-3 N·m) next to ±0.67: the view follows the data, a note names the bounds
    for ax, amp in ((u2, 2e-3), (u4, 1e-4)):
        lo, hi = ax.get_ylim()
        assert hi - lo < 10 * 2 * amp, f"{ax.get_ylabel()}: view {lo, hi} flattens the data"
        note = ax.get_title(loc="right")
        assert "off scale" in note and "0." in note, note
    for ax in (u1, u3):
        assert ax.get_title(loc="right") == "", "no note when the bounds are in view"


def test_attitude_degrees_and_bounds(plan):
    fig = fig_attitude(plan)
    assert len(fig.axes) == 3
    for ax, word in zip(fig.axes, ("roll", "pitch", "yaw"), strict=True):
        assert word in ax.get_ylabel() and "[deg]" in ax.get_ylabel()
    roll_ax, _, yaw_ax = fig.axes
    (roll,) = [ln for ln in roll_ax.get_lines() if ln.get_linestyle() == "-"]
    assert_draws_samples_of(roll, plan.t, np.degrees(plan.states[0, :, 6]))
    yaw_bounds = sorted(
        float(ln.get_ydata()[0]) for ln in yaw_ax.get_lines() if ln.get_linestyle() == "--"
    )
    assert yaw_bounds == pytest.approx([-60.0, 60.0])


def test_formation_error_one_line_per_follower_and_band(plan):
    fig = fig_formation_error(plan)
    assert len(fig.axes) == 3
    followers = NAMES[1:]
    for j, ax in enumerate(fig.axes):
        assert ax.get_ylabel() == f"e_{'xyz'[j]} [m]"
        lines = _labelled_lines(ax)
        assert [ln.get_label() for ln in lines] == followers
        for i, ln in enumerate(lines, start=1):
            # errors below 1e-8 of the largest coordinate are drawn as 0 (prep, CSV precision)
            floor = 1e-8 * np.abs(plan.states[:, :, :3]).max()
            assert_draws_samples_of(ln, plan.t, plan.formation_error[i, :, j], atol=floor)
        lo, hi = ax.get_ylim()
        assert lo <= -0.1 and hi >= 0.1, "tolerance band out of view"
        assert len(ax.patches) == 1, "one ±tolerance band"
        assert ax.get_title(loc="right").startswith(f"max |e_{'xyz'[j]}| = 0.04 m")
    assert len(fig.legends) == 1
    texts = [tx.get_text() for tx in fig.legends[0].get_texts()]
    assert texts[:5] == followers and "0.1 m" in texts[5]


def test_positions_every_vehicle_and_ceiling(plan):
    fig = fig_positions(plan)
    assert len(fig.axes) == 3
    for j, ax in enumerate(fig.axes):
        lines = _labelled_lines(ax)
        assert [ln.get_label() for ln in lines] == NAMES
        assert ax.get_ylabel() == f"{'xyz'[j]} [m]"
        lead = lines[0]
        assert lead.get_linewidth() > max(ln.get_linewidth() for ln in lines[1:])
    z_ax = fig.axes[2]
    ceiling = [ln for ln in z_ax.get_lines() if ln.get_linestyle() == "--"]
    assert [float(ln.get_ydata()[0]) for ln in ceiling] == [plan.ceiling_m]
    assert z_ax.get_ylim()[1] >= plan.ceiling_m


def test_view3d_has_axes3d_paths_and_cylinders(plan):
    fig = fig_view3d(plan)
    ax3 = [ax for ax in fig.axes if isinstance(ax, Axes3D)]
    assert len(ax3) == 1
    ax = ax3[0]
    # one 3D line per vehicle, the bottom and top ring of each cylinder, and the
    # formation's outline at each snapshot (0, 50, 100, 120 s)
    assert len(ax.get_lines()) == len(NAMES) + 2 * len(plan.keepouts) + 4
    # terrain surface + one surface per cylinder + start and goal scatter
    assert len(ax.collections) == 1 + len(plan.keepouts) + 2
    assert ax.get_zlim()[1] >= plan.ceiling_m
    assert len(fig.legends) == 1
    labels = [tx.get_text() for tx in fig.legends[0].get_texts()]
    assert labels[: len(NAMES)] == NAMES and "start" in labels and "goal" in labels


def test_topview_two_circles_per_keepout_equal_aspect(plan):
    fig = fig_topview(plan)
    ax = fig.axes[0]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(circles) == 2 * len(plan.keepouts)
    radii = sorted(c.get_radius() for c in circles)
    expect = sorted(
        [k.radius_m for k in plan.keepouts]
        + [k.radius_m + plan.safety_distance_m for k in plan.keepouts]
    )
    assert radii == pytest.approx(expect)
    dashed = [c for c in circles if c.get_linestyle() == "--"]
    assert len(dashed) == len(plan.keepouts)
    assert ax.get_aspect() == 1.0
    # synthetic terrain, no site, no zones: filled contours only, no relief, no lat/lon axes
    assert not ax.images and not ax.child_axes
    assert not [p for p in ax.patches if isinstance(p, Polygon) and p.get_linestyle() == "--"]
    # the colorbar axes is there and labelled with units
    assert any("[m]" in a.get_ylabel() for a in fig.axes[1:])
    # a snapshot label every 50 s over 120 s: 0, 50, 100 and the end
    snaps = [tx.get_text() for tx in ax.texts]
    assert snaps == ["0 s", "50 s", "100 s", "120 s"]
    # every path is in the flight area shown
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < plan.states[:, :, 0].min() and x1 > plan.states[:, :, 0].max()
    assert y0 < plan.states[:, :, 1].min() and y1 > plan.states[:, :, 1].max()


def test_height_above_ground_is_z_minus_the_exact_terrain(plan):
    (ax,) = fig_height_above_ground(plan).axes
    lines = {ln.get_label(): ln for ln in _labelled_lines(ax)}
    assert sorted(lines) == sorted(NAMES)
    for i, name in enumerate(NAMES):
        x, y, z = plan.states[i, :, 0], plan.states[i, :, 1], plan.states[i, :, 2]
        assert_draws_samples_of(lines[name], plan.t, z - plan.terrain.height_exact(x, y))
    # this plan names neither a ground clearance nor a ceiling above ground: no limit lines
    assert not [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert ax.get_ylim()[0] <= 0.0 and "[m]" in ax.get_ylabel()


def test_wind_components_and_magnitude(plan):
    fig = fig_wind(plan)
    comp, mag = fig.axes
    assert [ln.get_label() for ln in comp.get_lines()] == ["w_x", "w_y", "w_z"]
    (speed,) = mag.get_lines()
    assert_draws_samples_of(speed, plan.t, np.linalg.norm(plan.wind_world, axis=1))
    assert "[m/s]" in comp.get_ylabel() and "[m/s]" in mag.get_ylabel()


def test_no_keepouts_and_a_vehicle_without_leader_name(plan, tmp_path):
    p = replace(plan, keepouts=(), vehicle_names=["a", "b", "c", "d", "e", "f"])
    assert len([c for c in fig_topview(p).axes[0].patches if isinstance(c, Circle)]) == 0
    assert len(write_figures(p, tmp_path, dpi=40)) == len(EXPECTED_FILES)


def test_bad_shapes_are_rejected_naming_the_field(plan, tmp_path):
    bad = replace(plan, controls=plan.controls[:, :-1])
    with pytest.raises(ValueError, match=r"plan\.controls must have shape"):
        write_figures(bad, tmp_path)
    with pytest.raises(ValueError, match=r"plan\.wind_world"):
        fig_wind(replace(plan, wind_world=plan.wind_world.T))
    with pytest.raises(ValueError, match="dpi"):
        write_figures(plan, tmp_path, dpi=0)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("workers", [1, 2])
def test_a_crash_while_saving_leaves_no_partial_file(plan, tmp_path, monkeypatch, workers):
    real_savefig = Figure.savefig
    victim = EXPECTED_FILES[2]

    def flaky_savefig(self, fname, *args, **kwargs):
        if Path(fname).parent != tmp_path:  # the temporary name must be in out_dir itself
            raise AssertionError(f"{fname} is not in {tmp_path} (os.replace needs one fs)")
        if Path(fname).name.startswith(f".{victim}."):  # this figure dies half-way through
            Path(fname).write_bytes(PNG_MAGIC + b"half")
            raise OSError("disk full")
        return real_savefig(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", flaky_savefig)  # forked workers inherit it
    # an old, good copy of the failing file must survive the crash untouched
    old = tmp_path / victim
    old.write_bytes(b"old good file")
    with pytest.raises(OSError, match="disk full"):
        write_figures(plan, tmp_path, dpi=40, workers=workers)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(EXPECTED_FILES), names  # the others written, no temporary left
    assert old.read_bytes() == b"old good file"
    for name in EXPECTED_FILES:
        if name != victim:
            _png_size(tmp_path / name)


def test_same_plan_same_bytes_in_one_or_two_processes(plan, tmp_path):
    one = write_figures(plan, tmp_path / "one", dpi=50, workers=1)
    two = write_figures(plan, tmp_path / "two", dpi=50, workers=2)
    again = write_figures(prep.prepare(plan), tmp_path / "again", dpi=50, workers=2)
    for a, b, c in zip(one, two, again, strict=True):
        assert a.read_bytes() == b.read_bytes() == c.read_bytes(), a.name
    assert b"Matplotlib" not in one[0].read_bytes(), "no version or date in the PNG"


def test_bad_worker_count_is_rejected(plan, tmp_path):
    with pytest.raises(ValueError, match="workers must be >= 1"):
        write_figures(plan, tmp_path, workers=0)


def test_figures_do_not_touch_pyplot(plan):
    import sys

    had_pyplot = "matplotlib.pyplot" in sys.modules
    fig_controls(plan)
    fig_view3d(plan)
    if not had_pyplot:
        assert "matplotlib.pyplot" not in sys.modules
    else:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []
