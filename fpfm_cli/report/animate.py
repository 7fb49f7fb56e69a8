"""Replays of runs as GIF or MP4: frames are drawn one at a time and streamed to the writer.

Each frame shows the obstacles, the reference path, every robot's body, heading, target and a
fading trail, the time, and contacts (a red body edge while touching, a red × where it
happened); optionally each robot's LiDAR beams (its held scan, from where it was taken) and
the three weighted force terms of Eq. (4) (k_tar f^T green, k_obs Σ f^O red, k_form Σ f^F
blue). Several panels (``fpfm animate --vs``) advance in lockstep.

Memory stays bounded whatever the run's length: one frame, a trail of fixed length and the
last contacts are all that is kept; MP4 goes to ffmpeg (``imageio-ffmpeg``) frame by frame and
GIF frames are encoded by Pillow as they come (fixed web palette, only the changed pixels of
each frame).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, cast

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.files import replacing
from fpfm_cli.runtime.optional import require

if TYPE_CHECKING:
    from fpfm_cli.studies.replay import Step

COLORS = ("#0066cc", "#cc3300", "#009933", "#9933cc", "#cc9900", "#006666")  # web-safe
FORCE_COLORS = ("#00cc00", "#ff0000", "#0000ff")  # k_tar f^T, k_obs f^O, k_form f^F
FORCE_SCALE = 0.25  # [m] of arrow per unit of weighted force (a unit target pull)
FORCE_SHOWN = 2.0  # longer forces are drawn at this magnitude (obstacle forces reach 50)
BEAM_EVERY = 4  # draw every k-th beam
TRAIL_SECONDS = 15.0
MAX_CONTACTS = 200  # contact marks kept (the most recent)
DPI = 100
PLOT_WIDTH = 0.76  # of the frame's width for the panels; the legend to their right
FORMATS = (".gif", ".mp4")


@dataclass(frozen=True)
class Panel:
    """One replayed run: a title and its steps."""

    title: str
    steps: Iterable[Step]


@dataclass(frozen=True)
class Options:
    """What to draw and how often."""

    fps: float = 10.0
    every: int = 4  # draw every k-th step
    width: int = 720  # [px] of the whole frame
    beams: bool = False
    forces: bool = False


def auto_every(duration: float, dt: float, fps: float, speed: float | None) -> int:
    """Steps per frame for a playback ``speed`` (× real time; default: 4, or faster so that the
    video lasts at most 30 s), at most the ``duration``'s steps (one frame)."""
    speed = speed or max(4.0, duration / 30.0)
    return max(1, round(min(speed / (fps * dt), duration / dt)))


def _extent(
    geometry: dict[str, Any],
    margin: tuple[float, float] = (0.8, 0.5),
) -> tuple[float, float, float, float]:
    """x0, x1, y0, y1 [m] around the reference path and the obstacles."""
    points = [np.asarray(geometry["reference_polyline"], dtype=float)]
    ob = geometry["obstacles"]
    points += [np.asarray(p, dtype=float) for p in ob["polygons"]]
    for x, y, r in ob["circles"]:
        points.append(np.array([[x - r, y - r], [x + r, y + r]]))
    for x0, y0, x1, y1 in ob["segments"]:
        points.append(np.array([[x0, y0], [x1, y1]]))
    allp = np.concatenate(points)
    (x0, y0), (x1, y1) = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    return x0, x1, y0, y1


class _View:
    """The artists of one panel, updated in place every frame."""

    def __init__(
        self, ax: Any, geometry: dict[str, Any], n: int, title: str, opts: Options, trail_len: int
    ) -> None:
        self.ax, self.title, self.opts = ax, title, opts
        x0, x1, y0, y1 = _extent(geometry)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ob = geometry["obstacles"]
        for poly in ob["polygons"]:
            ax.add_patch(Polygon(poly, closed=True, fc="#999999", ec="#666666", lw=0.8))
        for x, y, r in ob["circles"]:
            ax.add_patch(Circle((x, y), r, fc="#999999", ec="#666666", lw=0.8))
        if ob["segments"]:
            segs = [[(a, b), (c, d)] for a, b, c, d in ob["segments"]]
            ax.add_collection(LineCollection(segs, colors="#666666", linewidths=1.5))
        path = np.asarray(geometry["reference_polyline"], dtype=float)
        ax.plot(path[:, 0], path[:, 1], ls="--", lw=0.8, color="#666666")
        colors = [COLORS[i % len(COLORS)] for i in range(n)]
        self.colors = colors
        radius = float(geometry["robot_radius"])
        self.bodies = [
            ax.add_patch(Circle((0, 0), radius, fc=c, ec=c, alpha=0.6, lw=1.5)) for c in colors
        ]
        self.headings = [ax.plot([], [], color="#000000", lw=1.2)[0] for _ in colors]
        self.targets = ax.scatter(np.zeros(n), np.zeros(n), marker="+", s=40, c=colors, lw=1.2)
        self.radius = radius
        self.trails: deque[np.ndarray] = deque(maxlen=trail_len)
        self.trail_art = ax.add_collection(LineCollection([], linewidths=1.2))
        self.contacts: deque[tuple[float, float]] = deque(maxlen=MAX_CONTACTS)
        self.contact_art = ax.scatter([], [], marker="x", s=30, c="#ff0000", lw=1.5, zorder=5)
        self.beam_art = ax.add_collection(
            LineCollection([], linewidths=0.4, colors="#ff9900", alpha=0.25)
        )
        self.force_art = None
        if opts.forces:
            self.force_art = ax.quiver(
                np.zeros(3 * n),
                np.zeros(3 * n),
                np.zeros(3 * n),
                np.zeros(3 * n),
                color=list(FORCE_COLORS) * n,
                angles="xy",
                scale_units="xy",
                scale=1 / FORCE_SCALE,
                width=0.004,
                zorder=6,
            )
        self.label = ax.set_title(title, fontsize=9, loc="left")
        self.dynamic = [
            *self.bodies,
            *self.headings,
            self.targets,
            self.trail_art,
            self.contact_art,
            self.beam_art,
            self.label,
        ]
        if self.force_art is not None:
            self.dynamic.append(self.force_art)
        for artist in self.dynamic:  # drawn over a saved background every frame (blitting)
            artist.set_animated(True)

    def draw(self) -> None:
        for artist in self.dynamic:
            self.ax.draw_artist(artist)

    def update(self, step: Step) -> None:
        pose = step.pose
        for i, (body, heading) in enumerate(zip(self.bodies, self.headings, strict=True)):
            x, y, th = pose[i]
            body.center = (x, y)
            body.set_edgecolor("#ff0000" if step.collided[i] else self.colors[i])
            heading.set_data(
                [x, x + self.radius * 1.6 * math.cos(th)], [y, y + self.radius * 1.6 * math.sin(th)]
            )
            if step.collided[i]:
                self.contacts.append((x, y))
        self.targets.set_offsets(step.target)
        self.trails.append(pose[:, :2].copy())
        self._draw_trails()
        if self.contacts:
            self.contact_art.set_offsets(np.array(self.contacts))
        if self.opts.beams and step.scan is not None:
            self.beam_art.set_segments(_beam_segments(step))
        if self.force_art is not None and step.forces is not None:
            n = len(pose)
            self.force_art.set_offsets(np.repeat(pose[:, :2], 3, axis=0))
            f = step.forces.reshape(3 * n, 2)
            norm = np.hypot(f[:, 0], f[:, 1])
            f = f * (np.minimum(norm, FORCE_SHOWN) / np.where(norm > 0, norm, 1.0))[:, None]
            self.force_art.set_UVC(f[:, 0], f[:, 1])
        self.label.set_text(f"{self.title}   t = {step.t:6.1f} s")

    def _draw_trails(self) -> None:
        trail = np.array(self.trails)  # (k, N, 2)
        if len(trail) < 2:
            return
        segs = np.stack([trail[:-1], trail[1:]], axis=2)  # (k-1, N, 2, 2)
        fade = np.linspace(0.05, 0.9, len(trail) - 1)
        rgba = np.array([_rgb(c) for c in self.colors])  # (N, 3)
        colors = np.concatenate(
            [
                np.broadcast_to(rgba, (*segs.shape[:2], 3)),
                np.broadcast_to(fade[:, None, None], (*segs.shape[:2], 1)),
            ],
            axis=2,
        )
        self.trail_art.set_segments(segs.reshape(-1, 2, 2))
        self.trail_art.set_color(colors.reshape(-1, 4))


def _rgb(color: str) -> tuple[float, float, float]:
    return tuple(int(color[k : k + 2], 16) / 255 for k in (1, 3, 5))  # type: ignore[return-value]


def _beam_segments(step: Step) -> np.ndarray:
    """(M, 2, 2) segments of every ``BEAM_EVERY``-th beam from each scan pose to its return
    (REP 117: +inf beams have no return and are left out; -inf ones are drawn at length 0)."""
    assert step.scan is not None and step.scan_pose is not None and step.scan_angles is not None
    ranges = np.where(np.isneginf(step.scan), 0.0, step.scan)[:, ::BEAM_EVERY]
    hit = np.isfinite(ranges)
    angle = step.scan_pose[:, 2:3] + step.scan_angles[::BEAM_EVERY]
    start = np.broadcast_to(step.scan_pose[:, None, :2], (*ranges.shape, 2))
    end = (
        start
        + np.stack([np.cos(angle), np.sin(angle)], axis=-1) * np.where(hit, ranges, 0.0)[..., None]
    )
    return np.stack([start[hit], end[hit]], axis=1)


class _GifWriter:
    """GIF frames encoded as they come (Pillow): one global web palette; each frame stores only
    the box of pixels that changed, the unchanged ones in it transparent."""

    TRANSPARENT = 255  # the web palette uses indices 0..215

    def __init__(self, fh: BinaryIO, fps: float) -> None:
        self.image = require("PIL.Image", "video")
        self.gif = require("PIL.GifImagePlugin", "video")
        self.fh, self.duration = fh, round(1000 / fps)
        self.previous: np.ndarray | None = None

    def write(self, rgb: np.ndarray) -> None:
        Image = self.image
        frame = Image.fromarray(rgb).convert(
            "P", palette=Image.Palette.WEB, dither=Image.Dither.NONE
        )
        index = np.asarray(frame)
        params: dict[str, Any] = {"duration": self.duration, "disposal": 1}
        if self.previous is None:
            header, _ = self.gif.getheader(frame, info={"loop": 0})
            self.fh.write(b"".join(header))
            box, offset = frame, (0, 0)
        else:
            changed = index != self.previous
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if len(rows) == 0:
                rows, cols = np.array([0]), np.array([0])
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            crop = np.where(changed[r0:r1, c0:c1], index[r0:r1, c0:c1], self.TRANSPARENT)
            box = Image.fromarray(crop.astype(np.uint8), mode="P")
            box.putpalette(frame.getpalette())
            offset = (int(c0), int(r0))
            params["transparency"] = self.TRANSPARENT
        self.fh.write(b"".join(self.gif.getdata(box, offset, **params)))
        self.previous = index

    def close(self) -> None:
        self.fh.write(b";")


class _Mp4Writer:
    """H.264 MP4 through the ffmpeg that the ``imageio-ffmpeg`` wheel ships."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        ffmpeg = require("imageio_ffmpeg", "video")
        self.gen = ffmpeg.write_frames(
            str(path),
            size,
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            output_params=["-f", "mp4"],
        )
        self.gen.send(None)

    def write(self, rgb: np.ndarray) -> None:
        self.gen.send(np.ascontiguousarray(rgb))

    def close(self) -> None:
        self.gen.close()


def frame_layout(geometry: dict[str, Any], panels: int, width: int) -> tuple[int, int, int]:
    """Frame (width, height) in even pixels and the panel grid's columns."""
    x0, x1, y0, y1 = _extent(geometry)
    aspect = (y1 - y0) / (x1 - x0)
    columns = panels if aspect > 0.8 else 1  # wide worlds stack, tall ones sit side by side
    rows = math.ceil(panels / columns)
    height = width * PLOT_WIDTH / columns * aspect * rows + 50 * rows  # + title and x label
    return width - width % 2, int(height) - int(height) % 2, columns


def _robots(first: int, n: int) -> str:
    """The robots drawn in colour ``first``: "R1", or "R1, R7, …" beyond the palette."""
    names = [f"R{i + 1}" for i in range(first, n, len(COLORS))]
    return ", ".join(names[:2]) + (", …" if len(names) > 2 else "")


def legend_handles(n: int, opts: Options) -> list[Any]:
    """What a frame draws, once each: every robot by its colour, its heading, target, trail and
    contacts, the beams and the force terms of Eq. (4) when drawn."""
    handles: list[Any] = [  # robots that share a colour share an entry
        Line2D([], [], ls="", marker="o", ms=6, color=COLORS[i], label=_robots(i, n))
        for i in range(min(n, len(COLORS)))
    ]
    handles += [
        Line2D([], [], color="#000000", lw=1.2, label="heading"),
        Line2D([], [], ls="", marker="+", ms=7, color="#444444", label="target"),
        Line2D([], [], lw=1.2, color="#888888", label="trail (colour of its robot)"),
        Line2D([], [], ls="--", lw=0.8, color="#666666", label="reference path"),
        Line2D([], [], ls="", marker="x", ms=6, color="#ff0000", label="contact"),
    ]
    if opts.beams:
        handles.append(Line2D([], [], lw=0.8, color="#ff9900", label="LiDAR beams"))
    if opts.forces:
        names = ("$k_{tar} f^T$", "$k_{obs} \\sum f^O$", "$k_{form} \\sum f^F$")
        handles += [
            Line2D([], [], lw=1.5, color=c, label=name)
            for c, name in zip(FORCE_COLORS, names, strict=True)
        ]
    return handles


def frame_figure(
    titles: list[str],
    geometry: dict[str, Any],
    n: int,
    opts: Options,
    size: tuple[int, int],
    columns: int,
) -> tuple[Figure, list[_View]]:
    """The figure of one panel per title with its static parts: axes in metres and one
    legend for all the panels, beside the last panel of the first row."""
    width, height = size
    fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    rows = math.ceil(len(titles) / columns)
    axes = [fig.add_subplot(rows, columns, k + 1) for k in range(len(titles))]
    fig.subplots_adjust(  # room for the x label below and the title above, in pixels
        left=0.08,
        right=0.08 + PLOT_WIDTH,
        bottom=36 / height,
        top=1 - 20 / height,
        hspace=0.5,
        wspace=0.2,
    )
    trail = max(2, round(TRAIL_SECONDS / float(geometry["dt"])))
    views = [
        _View(ax, geometry, n, title, opts, trail) for ax, title in zip(axes, titles, strict=True)
    ]
    for ax in axes:
        ax.set_xlabel("x [m]", fontsize=7, labelpad=1)
        ax.set_ylabel("y [m]", fontsize=7, labelpad=1)
    axes[min(columns, len(axes)) - 1].legend(
        handles=legend_handles(n, opts),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=6,
        frameon=False,
        borderaxespad=0.0,
    )
    return fig, views


def frames(
    panels: list[Panel],
    geometry: dict[str, Any],
    opts: Options,
    size: tuple[int, int],
    columns: int,
) -> Iterator[np.ndarray]:
    """RGB frames (H, W, 3) of the panels, every ``opts.every``-th step, drawn one at a time."""
    views: list[_View] = []
    for k, group in enumerate(zip(*(p.steps for p in panels), strict=False)):
        if not views:
            titles = [p.title for p in panels]
            fig, views = frame_figure(titles, geometry, len(group[0].pose), opts, size, columns)
            canvas = cast(FigureCanvasAgg, fig.canvas)  # frame_figure's
            canvas.draw()  # everything static, once
            background = canvas.copy_from_bbox(fig.bbox)
        for view, step in zip(views, group, strict=True):
            if k % opts.every == 0:
                view.update(step)
            else:
                view.trails.append(step.pose[:, :2].copy())
        if k % opts.every == 0:
            canvas.restore_region(background)
            for view in views:
                view.draw()
            yield np.asarray(canvas.buffer_rgba())[..., :3]


def check_output(path: Path) -> Path:
    """``path`` if it names a .gif or .mp4 file, else an :class:`FpfmError`."""
    if Path(path).suffix.lower() not in FORMATS:
        raise FpfmError(f"--out: expected a .gif or .mp4 file, found {str(path)!r}")
    return Path(path)


def write_animation(
    panels: list[Panel],
    geometry: dict[str, Any],
    path: Path,
    opts: Options,
    on_frame: Callable[[], None] | None = None,
) -> Path:
    """Draw the panels into ``path`` (.gif or .mp4), atomically; return ``path``."""
    path = check_output(path)
    size = frame_layout(geometry, len(panels), opts.width)
    done = on_frame or (lambda: None)
    with replacing(path) as tmp:
        if path.suffix.lower() == ".mp4":
            writer: Any = _Mp4Writer(tmp, size[:2], opts.fps)
            for frame in frames(panels, geometry, opts, size[:2], size[2]):
                writer.write(frame)
                done()
            writer.close()
        else:
            with open(tmp, "wb") as fh:
                writer = _GifWriter(fh, opts.fps)
                for frame in frames(panels, geometry, opts, size[:2], size[2]):
                    writer.write(frame)
                    done()
                writer.close()
    return path
