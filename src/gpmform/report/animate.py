"""A flight animation (GIF or MP4) of a plan directory, drawn with Matplotlib.

Left: the top view (terrain shading, keep-out circles with the R_s margin, every path
faint, the formation and a fading tail, the wind arrow at the leader). Right: the leader's
altitude and the wind speed over time, with a moving time cursor.

GIF is written by Pillow (no system tool needed); MP4 is piped to the ``ffmpeg`` program.
Frames are spaced evenly over the flight: ``fps * duration_s`` of them, so the wall-clock
cost does not grow with the flight time. The cost is bounded: ``dpi`` in :data:`DPI_RANGE`,
``fps`` in :data:`FPS_RANGE`, at most :data:`MAX_FRAMES` frames and :data:`MAX_PIXELS`
pixels in all (a GIF holds every frame in memory until it is written).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from gpmform._limits import DPI_RANGE, FPS_RANGE, MAX_FRAMES, MAX_PIXELS
from gpmform.planfolder import Plan, read_plan

__all__ = [
    "DPI_RANGE",
    "FPS_RANGE",
    "MAX_FRAMES",
    "MAX_PIXELS",
    "AnimationError",
    "write_animation",
]

FIGSIZE_IN = (11.0, 5.5)


class AnimationError(ValueError):
    """The animation cannot be written as asked (format, missing tool); says the fix."""


def write_animation(
    plan_dir: str | Path | Plan,
    out: str | Path,
    *,
    fps: float = 12.0,
    duration_s: float = 10.0,
    dpi: int = 80,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Render the plan in ``plan_dir`` to ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    plan_dir : str, Path or Plan
        A plan folder (read with :func:`gpmform.read_plan`) or a plan.
    out : str or Path
        Target file; the suffix picks the format.
    fps : float
        Frames per second of the video, in :data:`FPS_RANGE`; ``fps * duration_s`` at most
        :data:`MAX_FRAMES`.
    duration_s : float
        Length of the video [s], > 0; the flight is played at ``T / duration_s`` x speed.
    dpi : int
        Resolution (the figure is 11 x 5.5 inches), in :data:`DPI_RANGE`.
    progress : callable, optional
        ``progress(frame, n_frames)`` after each frame.

    Raises
    ------
    AnimationError
        Unknown suffix, fps, duration or dpi out of range, too many frames or pixels, or
        MP4 without ffmpeg.
    PlanFolderError
        The plan folder is incomplete.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise AnimationError(f"--out {str(out)!r}: the file must end in .gif or .mp4")
    n_frames = _frame_count(fps, duration_s, dpi)
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise AnimationError(
            "writing MP4 needs the ffmpeg program, which is not installed; install it "
            "(e.g. apt-get install ffmpeg) or write a GIF: --out flight.gif"
        )
    pd = plan_dir if isinstance(plan_dir, Plan) else read_plan(plan_dir)
    idx = np.unique(np.linspace(0, pd.t.size - 1, n_frames).round().astype(int))
    fig, update, moving = _scene(pd)
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    # blit: draw the still parts once, then only the moving artists on each frame (a full
    # redraw per frame costs about ten times as much, mostly in tick labels)
    for a in moving:
        a.set_animated(True)
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    width, height = canvas.get_width_height()

    def frames():
        for j, k in enumerate(idx):
            update(int(k))
            canvas.restore_region(background)
            for a in moving:
                fig.draw_artist(a)
            yield np.asarray(canvas.buffer_rgba())
            if progress is not None:
                progress(j + 1, idx.size)

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.partial{suffix}")
    try:
        if suffix == ".gif":
            _write_gif(tmp, frames(), fps)
        else:
            _write_mp4(tmp, frames(), fps, width, height, str(ffmpeg))
        tmp.replace(out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def _real(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan  # fails every range check


def _frame_count(fps, duration_s, dpi) -> int:
    """The number of frames, once fps, duration and dpi are within their limits."""
    f, d, r = _real(fps), _real(duration_s), _real(dpi)
    lo, hi = FPS_RANGE
    if not lo <= f <= hi:
        raise AnimationError(
            f"--fps must be > 0 and within [{lo:g}, {hi:g}] frames per second (got {fps!r})"
        )
    if not 0 < d < math.inf:
        raise AnimationError(f"--duration must be > 0 seconds and finite (got {duration_s!r})")
    lo, hi = DPI_RANGE
    if not lo <= r <= hi:
        raise AnimationError(f"--dpi must be in [{lo}, {hi}] dots per inch (got {dpi!r})")
    if f * d > MAX_FRAMES:
        raise AnimationError(
            f"--fps {f:g} x --duration {d:g} s = {f * d:.4g} frames, above the limit of "
            f"{MAX_FRAMES}; lower --fps or --duration"
        )
    n = max(2, int(round(f * d)))
    w, h = (round(x * r) for x in FIGSIZE_IN)
    if n * w * h > MAX_PIXELS:
        raise AnimationError(
            f"--dpi {r:g} gives {n} frames of {w}x{h} pixels, above the limit of "
            f"{MAX_PIXELS:.3g} pixels in all; lower --dpi, --fps or --duration"
        )
    return n


def _write_gif(path: Path, frames, fps: float) -> None:
    from PIL import Image

    images = [
        Image.fromarray(f[..., :3]).quantize(colors=192, dither=Image.Dither.NONE) for f in frames
    ]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=int(round(1000 / fps)),
        loop=0,
    )


def _write_mp4(path: Path, frames, fps: float, width: int, height: int, ffmpeg: str) -> None:
    import subprocess

    # libx264 with yuv420p needs even sizes: crop a pixel if needed
    w2, h2 = width - width % 2, height - height % 2
    cmd = [
        ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba",
        "-s", f"{width}x{height}", "-r", f"{fps:g}", "-i", "-",
        "-vf", f"crop={w2}:{h2}:0:0", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
        "-f", "mp4", str(path),
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        for f in frames:
            proc.stdin.write(np.ascontiguousarray(f).tobytes())
    except BrokenPipeError:
        pass
    _, err = proc.communicate()
    if proc.returncode != 0:
        raise AnimationError(f"ffmpeg failed: {err.decode(errors='replace').strip()[:300]}")


def _scene(pd: Plan) -> tuple[Figure, Callable[[int], None], list]:
    fig = Figure(figsize=FIGSIZE_IN, layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    ax = fig.add_subplot(gs[:, 0])
    ax_z = fig.add_subplot(gs[0, 1])
    ax_w = fig.add_subplot(gs[1, 1], sharex=ax_z)
    lead = pd.leader_index
    p = pd.states[:, :, 0:3]
    colors = ["black" if i == lead else f"C{(i - 1) % 10}" for i in range(len(pd.vehicle_names))]

    # top view: terrain, keep-outs, faint paths
    x0, x1 = float(np.min(p[..., 0])), float(np.max(p[..., 0]))
    y0, y1 = float(np.min(p[..., 1])), float(np.max(p[..., 1]))
    for k in pd.keepouts:
        r = k.radius_m + pd.safety_distance_m
        x0, x1 = min(x0, k.x_m - r), max(x1, k.x_m + r)
        y0, y1 = min(y0, k.y_m - r), max(y1, k.y_m + r)
    pad = 0.06 * max(x1 - x0, y1 - y0, 10.0)
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    if pd.terrain is not None:
        gx, gy, gz = pd.terrain.height_grid((x0, x1), (y0, y1), 160)
        from .figures import TERRAIN_CMAP

        im = ax.imshow(
            gz, origin="lower", extent=(x0, x1, y0, y1), cmap=TERRAIN_CMAP, alpha=0.8,
            aspect="equal",
        )  # fmt: skip
        fig.colorbar(im, ax=ax, shrink=0.6, label="terrain height [m]")
    for k in pd.keepouts:
        ax.add_patch(Circle((k.x_m, k.y_m), k.radius_m, color="tab:red", alpha=0.3, lw=0))
        ax.add_patch(
            Circle((k.x_m, k.y_m), k.radius_m + pd.safety_distance_m, fill=False,
                   color="tab:red", ls="--", lw=1)
        )  # fmt: skip
    for i in range(len(pd.vehicle_names)):
        ax.plot(p[i, :, 0], p[i, :, 1], color=colors[i], lw=0.8, alpha=0.35)
    ax.plot(*p[lead, 0, :2], marker="o", color="tab:green", ms=7, ls="")
    ax.plot(*pd.goal_m[:2], marker="*", color="tab:red", ms=11, ls="")
    ax.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x [m]", ylabel="y [m]", aspect="equal")
    tails = [ax.plot([], [], color=c, lw=2.0)[0] for c in colors]
    dots = ax.scatter(p[:, 0, 0], p[:, 0, 1], c=colors, s=36, zorder=5, edgecolors="white")
    span = max(x1 - x0, y1 - y0)
    wscale = 0.05 * span  # metres of arrow per m/s of wind
    wind = pd.wind_world
    has_wind = bool(np.any(np.isfinite(wind)))
    arrow = ax.annotate(
        "", xy=(0, 0), xytext=(0, 0),
        arrowprops={"arrowstyle": "->", "color": "tab:cyan", "lw": 2},
    )  # fmt: skip
    title = ax.set_title("")
    tail_s = 0.08 * float(pd.t[-1] - pd.t[0])

    # time series: altitude and wind speed
    for i, name in enumerate(pd.vehicle_names):
        ax_z.plot(pd.t, p[i, :, 2], color=colors[i], lw=1, label=name)
    if math.isfinite(pd.ceiling_m):
        ax_z.axhline(pd.ceiling_m, color="tab:red", ls="--", lw=1, label="ceiling")
    ax_z.set_ylabel("z [m]")
    ax_z.legend(fontsize=7, ncol=2, loc="lower center")
    if has_wind:
        ax_w.plot(pd.t, np.linalg.norm(wind, axis=1), color="tab:cyan", label="|wind| at leader")
        ax_w.legend(fontsize=7)
    else:
        ax_w.text(0.5, 0.5, "no scenario: wind unknown", ha="center", transform=ax_w.transAxes)
    ax_w.set(xlabel="t [s]", ylabel="wind [m/s]")
    cur_z = ax_z.axvline(pd.t[0], color="tab:red", lw=1)
    cur_w = ax_w.axvline(pd.t[0], color="tab:red", lw=1)
    status = pd.summary.get("status", "?")
    name = pd.summary.get("scenario", pd.scenario.name)

    def update(k: int) -> None:
        t = pd.t[k]
        j0 = int(np.searchsorted(pd.t, t - tail_s))
        for i, line in enumerate(tails):
            line.set_data(p[i, j0 : k + 1, 0], p[i, j0 : k + 1, 1])
        dots.set_offsets(p[:, k, :2])
        if has_wind:
            a = p[lead, k, :2]
            arrow.xy = tuple(a + wscale * np.nan_to_num(wind[k, :2]))
            arrow.set_position(tuple(a))
        title.set_text(f"{name} ({status}): t = {t:6.1f} s")
        cur_z.set_xdata([t, t])
        cur_w.set_xdata([t, t])

    moving = [*tails, dots, arrow, title, cur_z, cur_w]
    return fig, update, moving
