"""``trajectory.png``: obstacles, movers' tracks, robot paths with start, goal and footprints (paper Figs. 2-6).

Part of the scenario runner (it draws the emulator's scenario shapes, so like the runner it may import
``emulator``; the planner and the control loop never do).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib import patches
from matplotlib.axes import Axes

from controller.metrics import ContactMark, RunMetrics, TrajectoryRow

if TYPE_CHECKING:
    from emulator.geometry import Shape
    from emulator.scenario import Scenario

__all__ = ["plot_run"]

_SNAPSHOTS = 5


def _draw_shape(ax: Axes, shape: Shape, **style: object) -> None:
    from emulator.geometry import Box, Circle, Polygon, Segment

    if isinstance(shape, Circle):
        ax.add_patch(patches.Circle((shape.cx, shape.cy), shape.radius, **style))
    elif isinstance(shape, Box):
        ax.add_patch(patches.Polygon(list(shape.corners()), closed=True, **style))
    elif isinstance(shape, Polygon):
        ax.add_patch(patches.Polygon(list(shape.points), closed=True, **style))
    elif isinstance(shape, Segment):
        ax.plot([shape.x1, shape.x2], [shape.y1, shape.y2], color="0.2", linewidth=2.5)


def plot_run(path: Path, scenario: Scenario, metrics: RunMetrics, rows: list[TrajectoryRow],
             contacts: list[ContactMark] | None = None) -> None:
    """Write the figure of one run; ``contacts`` are marked with a red cross where they began."""
    fig, ax = plt.subplots(figsize=(7.5, 6.5), dpi=110)
    obstacle_style = dict(facecolor="0.55", edgecolor="0.2", linewidth=1.0)
    if scenario.map is not None:
        for seg in scenario.map.lines:
            ax.plot([seg.x1, seg.x2], [seg.y1, seg.y2], color="0.2", linewidth=1.5)
    for k, o in enumerate(scenario.obstacles):
        _draw_shape(ax, o.shape, label="static obstacle" if k == 0 else None, **obstacle_style)

    tracks: dict[str, list[TrajectoryRow]] = defaultdict(list)
    for r in rows:
        tracks[r.robot].append(r)
    t_end = max((r.t_s for r in rows), default=0.0)
    instants = [t_end * k / (_SNAPSHOTS - 1) for k in range(_SNAPSHOTS)] if t_end > 0 else [0.0]

    def at(track: list[TrajectoryRow], t: float) -> TrajectoryRow:
        return min(track, key=lambda r: abs(r.t_s - t))

    for k, m in enumerate(scenario.movers):
        tr = tracks.get(m.name, [])
        if not tr:
            continue
        ax.plot([r.x_m for r in tr], [r.y_m for r in tr], linestyle=":", color="tab:red", linewidth=1.2,
                label="mover track" if k == 0 else None)
        from emulator.geometry import translate_shape

        labelled: list[tuple[float, float]] = []
        texts: list[list[str]] = []
        for j, t in enumerate(instants):
            r = at(tr, t)
            alpha = 0.15 + 0.6 * j / max(1, len(instants) - 1)
            _draw_shape(ax, translate_shape(m.shape, r.x_m, r.y_m), facecolor="tab:red", alpha=alpha,
                        edgecolor="darkred")
            # A shuttling mover passes the same spot several times: one label per spot, the times joined.
            near = next((k for k, (lx, ly) in enumerate(labelled) if math.hypot(lx - r.x_m, ly - r.y_m) < 0.15),
                        None)
            if near is None:
                labelled.append((r.x_m, r.y_m))
                texts.append([f"{r.t_s:.0f}"])
            else:
                texts[near].append(f"{r.t_s:.0f}")
        for (lx, ly), ts in zip(labelled, texts, strict=True):
            ax.annotate(f"t = {', '.join(ts)} s", (lx, ly), xytext=(8, 8), textcoords="offset points", fontsize=6,
                        color="darkred")

    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, rc in enumerate(scenario.robots):
        col = colours[k % len(colours)]
        tr = tracks.get(rc.name, [])
        if tr:
            ax.plot([r.x_m for r in tr], [r.y_m for r in tr], color=col, linewidth=2.0, label=f"{rc.name} path")
            for t in instants:
                r = at(tr, t)
                ax.add_patch(patches.Circle((r.x_m, r.y_m), rc.params.radius, fill=False, edgecolor=col,
                                            linewidth=0.8, alpha=0.7))
                ax.plot([r.x_m, r.x_m + 0.25 * math.cos(r.theta_rad)],
                        [r.y_m, r.y_m + 0.25 * math.sin(r.theta_rad)], color=col, linewidth=0.8)
        ax.plot(rc.start[0], rc.start[1], marker="o", color=col, markersize=7, markeredgecolor="k",
                label="start" if k == 0 else None)
        if rc.goal is not None:
            ax.plot(rc.goal[0], rc.goal[1], marker="*", color=col, markersize=14, markeredgecolor="k",
                    label="goal" if k == 0 else None)
            ax.add_patch(patches.Circle(rc.goal, scenario.goal_tolerance_m, fill=False, linestyle="--",
                                        edgecolor=col, linewidth=0.8))
    for k, c in enumerate(contacts or []):
        ax.plot(c.x_m, c.y_m, marker="X", color="red", markersize=11, markeredgecolor="k", linestyle="none",
                label="contact" if k == 0 else None)
        ax.annotate(f"{c.robot}–{c.other} {c.t_s:.1f} s", (c.x_m, c.y_m), xytext=(6, -10),
                    textcoords="offset points", fontsize=6, color="red")
    outcome = "success" if metrics.success else "FAILED"
    reached = sum(r.reached for r in metrics.robots)
    collisions = sum(r.collisions for r in metrics.robots)
    ax.set_title(f"{scenario.name} — {metrics.planner}: {outcome} ({reached}/{len(metrics.robots)} at goal, "
                 f"{collisions} collisions, {metrics.sim_time_s:.1f} s)", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, linewidth=0.3)
    ax.autoscale_view()
    ax.legend(loc="best", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
