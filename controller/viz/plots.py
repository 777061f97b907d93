"""``trajectory.<png|svg|pdf>``: the paper's kind of figure (Figs. 2-6) from plain data.

Drawn from the scene (``emulator.view.scene``'s dicts: walls, obstacles, robots, movers' shapes, handed over
by the runner or read from a recording) and the ground-truth rows, so this module needs nothing from the
emulator. At ``SNAPSHOTS`` instants spread over the run, every robot's footprint (with its heading) and every
mover are drawn where they were at that instant, labelled with the time and faded from light (early) to
full colour (late): a footprint and a mover of the same shade are the same moment. Labels are placed where
they overlap the fewest other labels and then the fewest footprints and movers (``_LabelPlacer``). A robot-robot
contact, which the emulator records once for each robot, is drawn and counted once.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib import patches
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import Bbox

from controller.viz.trajectory import ContactMark, TrajectoryRow

__all__ = ["COLOURS", "FORMATS", "SNAPSHOTS", "ContactSpot", "PlottedRun", "draw_shape", "draw_static", "plot_run",
           "robot_contacts_once", "snapshot_times"]

SNAPSHOTS = 5
FORMATS = ("png", "svg", "pdf")
DPI = 200
FONT = 10
LABEL_FONT = 8.5
# the page's palette too (emulator/view/static/view.js): one robot, one colour everywhere
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
MOVER = "#d62728"
OBSTACLE: dict[str, Any] = {"facecolor": "0.6", "edgecolor": "0.25", "linewidth": 1.0}



class PlottedRobot(Protocol):
    """What the figure's title reads of a robot's metrics (``controller.experiments.metrics.RobotMetrics``)."""

    @property
    def reached(self) -> bool: ...


class PlottedRun(Protocol):
    """What the figure's title reads of a run's metrics (``controller.experiments.metrics.RunMetrics``)."""

    @property
    def scenario(self) -> str: ...
    @property
    def planner(self) -> str: ...
    @property
    def success(self) -> bool: ...
    @property
    def sim_time_s(self) -> float: ...
    @property
    def robots(self) -> Sequence[PlottedRobot]: ...

def colour(i: int) -> str:
    return COLOURS[i % len(COLOURS)]


def draw_shape(ax: Axes, shape: dict[str, Any], dx: float = 0.0, dy: float = 0.0, **style: Any) -> Artist:
    """A scene shape (``{"k": "circle"|"poly"|"seg", ...}``) moved by (dx, dy)."""
    if shape["k"] == "circle":
        return ax.add_patch(patches.Circle((shape["c"][0] + dx, shape["c"][1] + dy), shape["r"], **style))
    pts = [(x + dx, y + dy) for x, y in shape["p"]]
    if shape["k"] == "poly":
        return ax.add_patch(patches.Polygon(pts, closed=True, **style))
    (line,) = ax.plot([p[0] for p in pts], [p[1] for p in pts], color="0.2", linewidth=3.0)
    return line


def snapshot_times(t_end: float, n: int = SNAPSHOTS) -> list[float]:
    """``n`` instants from 0 to ``t_end``, whole seconds when the run is longer than 10 s."""
    if t_end <= 0:
        return [0.0]
    ts = [t_end * k / (n - 1) for k in range(n)]
    return [float(round(t)) if t_end > 10 else round(t, 1) for t in ts]


def _fmt_t(t: float) -> str:
    return f"{t:.0f}" if abs(t - round(t)) < 1e-6 else f"{t:.1f}"


class ContactSpot:
    """One contact as drawn: where, when, and between whom (a robot pair once)."""

    def __init__(self, t: float, a: str, b: str, x: float, y: float) -> None:
        self.t, self.a, self.b, self.x, self.y = t, a, b, x, y

    @property
    def label(self) -> str:
        return f"{self.a}–{self.b} {self.t:.1f} s"


def robot_contacts_once(contacts: Sequence[ContactMark], robots: set[str]) -> list[ContactSpot]:
    """The emulator records a robot-robot contact once per robot (``r1``-``r2`` and ``r2``-``r1`` at one
    instant): keep one, drawn midway between the two robots (the touching point of equal discs)."""
    spots: list[ContactSpot] = []
    pending: dict[tuple[frozenset[str], float], ContactMark] = {}
    for c in contacts:
        if c.other not in robots:
            spots.append(ContactSpot(c.t_s, c.robot, c.other, c.x_m, c.y_m))
            continue
        key = (frozenset((c.robot, c.other)), round(c.t_s, 2))
        first = pending.pop(key, None)
        if first is None:
            pending[key] = c
        else:
            spots.append(ContactSpot(c.t_s, first.robot, first.other, (first.x_m + c.x_m) / 2,
                                     (first.y_m + c.y_m) / 2))
    spots += [ContactSpot(c.t_s, c.robot, c.other, c.x_m, c.y_m) for c in pending.values()]
    return sorted(spots, key=lambda s: s.t)


class _LabelPlacer:
    """Puts each label just outside the disc it names, at the position of a ring around it that overlaps the
    fewest labels placed before and then the fewest drawn shapes (the first such in ``GAPS`` x directions
    order). Works in display coordinates on the final layout, so it must run after the axes' limits and
    position are fixed."""

    GAPS = (3.0, 10.0, 18.0, 28.0)  # points between the disc's edge and the label
    DIRECTIONS = tuple((math.cos(math.pi / 4 + k * math.pi / 4), math.sin(math.pi / 4 + k * math.pi / 4))
                       for k in range(8))

    def __init__(self, fig: Figure, ax: Axes, avoid: list[Artist]) -> None:
        self.fig, self.ax = fig, ax
        self.renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        self.placed: list[Bbox] = []
        self.discs: list[tuple[float, float, float]] = []  # circles in display pixels: x, y, radius
        self.boxes: list[Bbox] = []  # any other shape, by its extent
        for a in avoid:
            if isinstance(a, patches.Circle):
                (cx, cy), (ex, _) = ax.transData.transform([a.center, (a.center[0] + a.radius, a.center[1])])
                self.discs.append((cx, cy, ex - cx))
            else:
                self.boxes.append(a.get_window_extent(self.renderer))

    def _hits_shapes(self, box: Bbox) -> int:
        n = sum(box.overlaps(b) for b in self.boxes)
        for cx, cy, r in self.discs:
            nx, ny = min(max(cx, box.x0), box.x1), min(max(cy, box.y0), box.y1)
            n += math.hypot(nx - cx, ny - cy) < r
        return n

    def place(self, text: str, xy: tuple[float, float], color: str, radius_m: float = 0.0) -> None:
        (x0, _), (x1, _) = self.ax.transData.transform([xy, (xy[0] + radius_m, xy[1])])
        r_pt = (x1 - x0) * 72.0 / self.fig.dpi
        best: tuple[tuple[int, int], Any, Bbox] | None = None
        for gap in self.GAPS:
            for ux, uy in self.DIRECTIONS:
                dx, dy = (r_pt + gap) * ux, (r_pt + gap) * uy
                ann = self.ax.annotate(text, xy, xytext=(dx, dy), textcoords="offset points", fontsize=LABEL_FONT,
                                       color=color, ha="left" if ux > 0.1 else "right" if ux < -0.1 else "center",
                                       va="bottom" if uy > 0.1 else "top" if uy < -0.1 else "center")
                box = ann.get_window_extent(self.renderer)
                score = (sum(box.overlaps(b) for b in self.placed), self._hits_shapes(box))
                if best is None or score < best[0]:
                    if best is not None:
                        best[1].remove()
                    best = (score, ann, box)
                else:
                    ann.remove()
                if best[0] == (0, 0):
                    self.placed.append(best[2])
                    return
        assert best is not None
        self.placed.append(best[2])


def _tracks(rows: list[TrajectoryRow]) -> dict[str, list[TrajectoryRow]]:
    tracks: dict[str, list[TrajectoryRow]] = defaultdict(list)
    for r in rows:
        tracks[r.robot].append(r)
    return tracks


def _at(track: list[TrajectoryRow], t: float) -> TrajectoryRow:
    return min(track, key=lambda r: abs(r.t_s - t))


def _alpha(j: int, n: int) -> float:
    return 0.3 + 0.7 * j / max(1, n - 1)


def _grouped(points: list[tuple[float, float, float]], near: float) -> list[tuple[float, float, list[float]]]:
    """(x, y, t) snapshots of one body; those within ``near`` m of an earlier one share its label."""
    groups: list[tuple[float, float, list[float]]] = []
    for x, y, t in points:
        g = next((g for g in groups if math.hypot(g[0] - x, g[1] - y) < near), None)
        if g is None:
            groups.append((x, y, [t]))
        else:
            g[2].append(t)
    return groups


Label = tuple[str, tuple[float, float], str, float]  # text, point, colour, radius (m) of the disc it names


def _extent(shape: dict[str, Any]) -> float:
    """Half the larger side of a shape's extent about its reference point (a circle's radius)."""
    if shape["k"] == "circle":
        return float(shape["r"]) + math.hypot(*shape["c"])
    return float(max(max(abs(x), abs(y)) for x, y in shape["p"]))


def draw_static(ax: Axes, scene: dict[str, Any]) -> None:
    for o in scene["obstacles"]:
        draw_shape(ax, o["shape"], **OBSTACLE)
    for x1, y1, x2, y2 in scene["walls"]:
        ax.plot([x1, x2], [y1, y2], color="0.15", linewidth=2.0)
    pts = scene.get("map_points") or []
    if pts:
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=2, color="0.15", marker="s", linewidths=0)


def _draw_snapshots(ax: Axes, scene: dict[str, Any], tracks: dict[str, list[TrajectoryRow]],
                    instants: list[float]) -> tuple[list[Artist], list[Label]]:
    """Movers and footprints at each instant, faded early to late; returns the discs drawn and the labels."""
    discs: list[Artist] = []
    labels: list[Label] = []
    n = len(instants)
    for m in scene["movers"]:
        tr = tracks.get(m["name"], [])
        if not tr:
            continue
        ax.plot([r.x_m for r in tr], [r.y_m for r in tr], linestyle=":", color=MOVER, linewidth=1.3)
        snaps = []
        for j, t in enumerate(instants):
            r = _at(tr, t)
            discs.append(draw_shape(ax, m["shape"], r.x_m, r.y_m, facecolor=MOVER, alpha=_alpha(j, n) * 0.6,
                                    edgecolor="darkred"))
            snaps.append((r.x_m, r.y_m, t))
        for x, y, ts in _grouped(snaps, 0.15):
            labels.append((f"t = {', '.join(_fmt_t(t) for t in ts)} s", (x, y), "darkred", _extent(m["shape"])))
    for k, rb in enumerate(scene["robots"]):
        tr = tracks.get(rb["name"], [])
        if not tr:
            continue
        col, rad = colour(k), rb["radius"]
        snaps = []
        for j, t in enumerate(instants):
            r = _at(tr, t)
            a = _alpha(j, n)
            discs.append(ax.add_patch(patches.Circle((r.x_m, r.y_m), rad, fill=False, edgecolor=col, linewidth=1.2,
                                                     alpha=a)))
            ax.plot([r.x_m, r.x_m + rad * math.cos(r.theta_rad)], [r.y_m, r.y_m + rad * math.sin(r.theta_rad)],
                    color=col, linewidth=1.2, alpha=a)
            snaps.append((r.x_m, r.y_m, t))
        for x, y, ts in _grouped(snaps, 0.05):
            labels.append((f"{', '.join(_fmt_t(t) for t in ts)} s", (x, y), col, rad))
    return discs, labels


def _draw_robots(ax: Axes, scene: dict[str, Any], tracks: dict[str, list[TrajectoryRow]]) -> None:
    tol = scene.get("goal_tolerance_m") or 0.1
    for k, rb in enumerate(scene["robots"]):
        col = colour(k)
        tr = tracks.get(rb["name"], [])
        if tr:
            ax.plot([r.x_m for r in tr], [r.y_m for r in tr], color=col, linewidth=2.0)
        ax.plot(rb["start"][0], rb["start"][1], marker="o", color=col, markersize=8, markeredgecolor="k")
        if rb["goal"] is not None:
            ax.plot(rb["goal"][0], rb["goal"][1], marker="*", color=col, markersize=15, markeredgecolor="k")
            ax.add_patch(patches.Circle(tuple(rb["goal"]), tol, fill=False, linestyle="--", edgecolor=col,
                                        linewidth=0.9))


def _legend_handles(scene: dict[str, Any], n_contacts: int) -> list[Artist]:
    """Every robot's path, start and goal in its colour, then footprints, movers, tracks, obstacles, walls."""
    h: list[Artist] = []
    for k, rb in enumerate(scene["robots"]):
        col, nm = colour(k), rb["name"]
        h.append(Line2D([], [], color=col, linewidth=2.0, label=f"{nm} path"))
        h.append(Line2D([], [], color=col, marker="o", markeredgecolor="k", linestyle="none", label=f"{nm} start"))
        if rb["goal"] is not None:
            h.append(Line2D([], [], color=col, marker="*", markersize=12, markeredgecolor="k", linestyle="none",
                            label=f"{nm} goal (dashed: tolerance)"))
    h.append(Line2D([], [], color="0.3", marker="o", markersize=11, markerfacecolor="none", linestyle="none",
                    label="footprint at t (lighter: earlier)"))
    if scene["movers"]:
        h.append(patches.Patch(facecolor=MOVER, alpha=0.6, edgecolor="darkred", label="mover at t"))
        h.append(Line2D([], [], color=MOVER, linestyle=":", label="mover track"))
    if scene["obstacles"]:
        h.append(patches.Patch(**OBSTACLE, label="static obstacle"))
    if scene["walls"] or scene.get("map_points"):
        h.append(Line2D([], [], color="0.15", linewidth=2.0, label="wall (map)"))
    if n_contacts:
        h.append(Line2D([], [], color="red", marker="X", markersize=10, markeredgecolor="k", linestyle="none",
                        label="contact"))
    return h


def plot_run(path: Path, scene: dict[str, Any], metrics: PlottedRun, rows: list[TrajectoryRow],
             contacts: Sequence[ContactMark] | None = None) -> None:
    """Write the figure of one run; its format follows ``path``'s suffix (png, svg or pdf)."""
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"{path}: figure format must be one of {', '.join(FORMATS)}")
    with plt.rc_context({"font.size": FONT, "axes.titlesize": FONT + 1, "legend.fontsize": FONT - 1}):
        fig, ax = plt.subplots(figsize=(10.0, 6.5), dpi=DPI)
        draw_static(ax, scene)
        tracks = _tracks(rows)
        t_end = max((r.t_s for r in rows), default=0.0)
        discs, labels = _draw_snapshots(ax, scene, tracks, snapshot_times(t_end))
        _draw_robots(ax, scene, tracks)
        spots = robot_contacts_once(list(contacts or []), {r["name"] for r in scene["robots"]})
        for c in spots:
            ax.plot(c.x, c.y, marker="X", color="red", markersize=12, markeredgecolor="k", linestyle="none",
                    zorder=5)
            labels.append((c.label, (c.x, c.y), "red", 0.03))
        outcome = "success" if metrics.success else "FAILED"
        reached = sum(r.reached for r in metrics.robots)
        ax.set_title(f"{scene.get('name') or metrics.scenario} — {metrics.planner}: {outcome} ({reached}/"
                     f"{len(metrics.robots)} at goal, {len(spots)} contact{'s' if len(spots) != 1 else ''}, "
                     f"{metrics.sim_time_s:.1f} s)")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.3)
        ax.autoscale_view()
        ax.legend(handles=_legend_handles(scene, len(spots)), loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, framealpha=0.9)
        fig.tight_layout()
        fig.canvas.draw()  # fix limits and layout: the labels are placed on the final geometry
        ax.set_xlim(ax.get_xlim())
        ax.set_ylim(ax.get_ylim())
        fig.set_layout_engine("none")
        placer = _LabelPlacer(fig, ax, discs)
        for text, xy, col, radius in labels:
            placer.place(text, xy, col, radius)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format=fmt, dpi=DPI)
        plt.close(fig)
