"""``controller animate``: a recorded run as a GIF (matplotlib's Pillow writer) or an MP4 (ffmpeg).

Each animation frame shows what the live page shows at one instant: obstacles and walls, the movers, each
robot's footprint, heading, sonar rays (those that hit) and trail, the goals and the contacts so far, and the simulated
time. ``pace`` simulated seconds pass per second of animation (frames are taken from the recording at
``pace / fps`` s of simulated time apart).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib import animation, patches
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection

from controller.viz.plots import MOVER, colour, draw_shape, draw_static
from controller.viz.recording import Recording

__all__ = ["AnimationError", "animate", "pick_frames"]

DPI = 80
GIF_COLOURS = 48


class AnimationError(Exception):
    """The animation cannot be written (the message says why)."""


def pick_frames(frames: list[dict[str, Any]], step_s: float) -> list[int]:
    """Indices of the frames nearest to 0, step_s, 2 step_s, ... up to the last frame, the last one included."""
    out: list[int] = []
    next_t = frames[0]["t"]
    for k, f in enumerate(frames):
        if f["t"] + 1e-9 >= next_t:
            out.append(k)
            next_t = f["t"] + step_s
    if out[-1] != len(frames) - 1:
        out.append(len(frames) - 1)
    return out


class _SmallGif(animation.PillowWriter):
    """Matplotlib's Pillow writer, with every frame mapped to one palette of ``GIF_COLOURS`` taken from eight
    frames spread over the run (a run's picture changes little) and Pillow's optimizer on: a fig5 GIF shrinks
    about tenfold."""

    def finish(self) -> None:
        from PIL import Image

        frames: list[Image.Image] = [f.convert("RGB") for f in self._frames]  # type: ignore[attr-defined]
        sample = frames[:: max(1, len(frames) // 8)]
        w, h = frames[0].size
        sheet = Image.new("RGB", (w, h * len(sample)))
        for k, f in enumerate(sample):
            sheet.paste(f, (0, k * h))
        ref = sheet.quantize(colors=GIF_COLOURS, method=Image.Quantize.MEDIANCUT)
        small = [f.quantize(palette=ref, dither=Image.Dither.NONE) for f in frames]
        small[0].save(self.outfile, save_all=True, append_images=small[1:], duration=int(1000 / self.fps), loop=0,
                      optimize=True)


def _writer(out: Path, fps: int) -> animation.AbstractMovieWriter:
    kind = out.suffix.lower()
    if kind == ".gif":
        return _SmallGif(fps=fps)
    if kind == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise AnimationError("MP4 needs ffmpeg on PATH (apt-get install ffmpeg); write a .gif instead")
        return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    raise AnimationError(f"{out}: the animation must be a .gif or an .mp4")


class _Painter:
    """The moving artists of one animation, updated in place from a frame."""

    def __init__(self, ax: Axes, scene: dict[str, Any], frames: list[dict[str, Any]], sonar: bool) -> None:
        self.scene, self.frames, self.sonar = scene, frames, sonar
        self.movers = [draw_shape(ax, m["shape"], facecolor=MOVER, alpha=0.55, edgecolor="darkred")
                       for m in scene["movers"]]
        self.bodies = [patches.Circle((0, 0), r["radius"], facecolor=colour(k), edgecolor="k", zorder=4)
                       for k, r in enumerate(scene["robots"])]
        for body in self.bodies:
            ax.add_patch(body)
        self.heads = [ax.plot([], [], color="w", linewidth=1.5, zorder=5)[0] for _ in scene["robots"]]
        self.trails = [ax.plot([], [], color=colour(k), linewidth=1.5)[0] for k in range(len(scene["robots"]))]
        self.rays = LineCollection([], colors="tab:green", linewidths=0.6, alpha=0.5)
        ax.add_collection(self.rays)
        self.hits = ax.plot([], [], "s", color="tab:green", markersize=2)[0]
        self.contacts = ax.plot([], [], "X", color="red", markersize=9, markeredgecolor="k", zorder=6)[0]
        self.clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=10,
                             bbox=dict(facecolor="white", alpha=0.8, edgecolor="none"))

    def paint(self, k: int) -> None:
        f = self.frames[k]
        for art, m, (x, y) in zip(self.movers, self.scene["movers"], f["movers"], strict=True):
            _move(art, m["shape"], x, y)
        segs: list[list[tuple[float, float]]] = []
        hits: list[tuple[float, float]] = []
        for i, rb in enumerate(self.scene["robots"]):
            x, y, th = f["robots"][i][:3]
            self.bodies[i].center = (x, y)
            self.bodies[i].set_edgecolor("red" if f["robots"][i][5] else "k")
            self.heads[i].set_data([x, x + rb["radius"] * math.cos(th)], [y, y + rb["radius"] * math.sin(th)])
            past = self.frames[: k + 1]
            self.trails[i].set_data([p["robots"][i][0] for p in past], [p["robots"][i][1] for p in past])
            if self.sonar and f.get("sonar"):
                _sonar(rb, (x, y, th), f["sonar"][i], segs, hits)
        self.rays.set_segments(segs)
        self.hits.set_data([h[0] for h in hits], [h[1] for h in hits])
        self.contacts.set_data([c[3] for c in f["contacts"]], [c[4] for c in f["contacts"]])
        self.clock.set_text(f"t = {f['t']:.1f} s")


def _move(art: Any, shape: dict[str, Any], x: float, y: float) -> None:
    if shape["k"] == "circle":
        art.center = (shape["c"][0] + x, shape["c"][1] + y)
    elif shape["k"] == "poly":
        art.set_xy([(px + x, py + y) for px, py in shape["p"]])
    else:
        art.set_data([p[0] + x for p in shape["p"]], [p[1] + y for p in shape["p"]])


def _sonar(rb: dict[str, Any], pose: tuple[float, float, float], ranges: list[float],
           segs: list[list[tuple[float, float]]], hits: list[tuple[float, float]]) -> None:
    """Robot ``rb``'s rays that hit something (an echo short of the maximum range), from the transducer
    (ARIA's params/<model>.p) to the echo."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    for (sx, sy, sth), d in zip(rb["sonar"], ranges, strict=True):
        ox, oy = x + c * sx - s * sy, y + s * sx + c * sy
        ex, ey = ox + d * math.cos(th + sth), oy + d * math.sin(th + sth)
        if d < rb["sonar_max"] - 1e-6:
            segs.append([(ox, oy), (ex, ey)])
            hits.append((ex, ey))


def animate(rec: Recording, out: Path, *, fps: int = 10, pace: float = 2.0, width_px: int = 560,
            sonar: bool = True) -> None:
    """Write ``out`` (.gif or .mp4) from ``rec``; AnimationError when it cannot."""
    if fps < 1 or not pace > 0 or width_px < 100:
        raise AnimationError("--fps must be >= 1, --pace > 0 and --width >= 100")
    writer = _writer(out, fps)
    scene = rec.scene
    x0, y0, x1, y1 = scene["bounds"]
    w_in = width_px / DPI
    fig, ax = plt.subplots(figsize=(w_in, w_in * (y1 - y0) / (x1 - x0) + 0.3), dpi=DPI)
    draw_static(ax, scene)
    for k, rb in enumerate(scene["robots"]):
        if rb["goal"] is not None:
            ax.plot(*rb["goal"], marker="*", color=colour(k), markersize=12, markeredgecolor="k")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(scene.get("name") or "", fontsize=10)
    fig.tight_layout(pad=0.3)
    painter = _Painter(ax, scene, rec.frames, sonar)
    picks = pick_frames(rec.frames, pace / fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        anim = animation.FuncAnimation(fig, lambda k: painter.paint(picks[k]), frames=len(picks), blit=False)
        anim.save(str(out), writer=writer, dpi=DPI)
    finally:
        plt.close(fig)
