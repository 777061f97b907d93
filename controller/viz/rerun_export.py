"""``controller export-rrd``: a recorded run as a Rerun recording (``.rrd``), for users who work in Rerun.

Needs the optional extra ``rerun`` (PyPI ``rerun-sdk``, several hundred MB), imported only here. The scene is
logged once as static data (obstacles and walls as line strips, goals as points), then each frame on the
``sim_time`` timeline: robots as discs of their radius with labels, headings as arrows, sonar rays, trails,
movers and contacts, under ``world/...``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from controller.viz.plots import COLOURS
from controller.viz.recording import Recording

__all__ = ["RerunMissing", "export_rrd"]


class RerunMissing(Exception):
    """rerun-sdk is not installed."""


def _rgb(hexcol: str) -> tuple[int, int, int]:
    return (int(hexcol[1:3], 16), int(hexcol[3:5], 16), int(hexcol[5:7], 16))


def _outline(shape: dict[str, Any], dx: float = 0.0, dy: float = 0.0) -> list[list[float]]:
    if shape["k"] == "circle":
        cx, cy, r = shape["c"][0] + dx, shape["c"][1] + dy, shape["r"]
        return [[cx + r * math.cos(a * math.pi / 16), cy + r * math.sin(a * math.pi / 16)] for a in range(33)]
    pts = [[x + dx, y + dy] for x, y in shape["p"]]
    return pts + pts[:1] if shape["k"] == "poly" else pts


def _set_time(rr: Any, rec: Any, t: float) -> None:
    if hasattr(rr, "set_time"):  # rerun-sdk >= 0.23
        rr.set_time("sim_time", duration=t, recording=rec)
    else:
        rr.set_time_seconds("sim_time", t, recording=rec)


def _log_scene(rr: Any, rec: Any, scene: dict[str, Any]) -> None:
    strips = [_outline(o["shape"]) for o in scene["obstacles"]]
    strips += [[[x1, y1], [x2, y2]] for x1, y1, x2, y2 in scene["walls"]]
    if strips:
        rr.log("world/static", rr.LineStrips2D(strips, colors=[(90, 90, 90)]), static=True, recording=rec)
    goals = [(r["goal"], _rgb(COLOURS[k % len(COLOURS)])) for k, r in enumerate(scene["robots"]) if r["goal"]]
    if goals:
        rr.log("world/goals", rr.Points2D([g for g, _ in goals], colors=[c for _, c in goals], radii=0.08),
               static=True, recording=rec)


def _log_frame(rr: Any, rec: Any, scene: dict[str, Any], f: dict[str, Any], trails: list[list[list[float]]]) -> None:
    robots = scene["robots"]
    cols = [_rgb(COLOURS[k % len(COLOURS)]) for k in range(len(robots))]
    pos = [[p[0], p[1]] for p in f["robots"]]
    rr.log("world/robots", rr.Points2D(pos, radii=[r["radius"] for r in robots], colors=cols,
                                       labels=[r["name"] for r in robots]), recording=rec)
    rr.log("world/headings", rr.Arrows2D(origins=pos, vectors=[[r["radius"] * math.cos(p[2]),
                                                                r["radius"] * math.sin(p[2])]
                                                               for r, p in zip(robots, f["robots"], strict=True)]),
           recording=rec)
    for i, p in enumerate(pos):
        trails[i].append(p)
    rr.log("world/trails", rr.LineStrips2D(trails, colors=cols), recording=rec)
    if scene["movers"]:
        rr.log("world/movers", rr.LineStrips2D([_outline(m["shape"], x, y) for m, (x, y)
                                                in zip(scene["movers"], f["movers"], strict=True)],
                                               colors=[(214, 39, 40)]), recording=rec)
    if f.get("sonar"):
        rays = []
        for rb, p, ranges in zip(robots, f["robots"], f["sonar"], strict=True):
            c, s = math.cos(p[2]), math.sin(p[2])
            for (sx, sy, sth), d in zip(rb["sonar"], ranges, strict=True):
                ox, oy = p[0] + c * sx - s * sy, p[1] + s * sx + c * sy
                rays.append([[ox, oy], [ox + d * math.cos(p[2] + sth), oy + d * math.sin(p[2] + sth)]])
        rr.log("world/sonar", rr.LineStrips2D(rays, colors=[(0, 150, 0)]), recording=rec)
    if f["contacts"]:
        rr.log("world/contacts", rr.Points2D([[c[3], c[4]] for c in f["contacts"]], colors=[(255, 0, 0)], radii=0.06,
                                             labels=[f"{c[1]}–{c[2]} {c[0]:.1f} s" for c in f["contacts"]]),
               recording=rec)


def export_rrd(recording: Recording, out: Path) -> None:
    """Write ``out`` (.rrd); RerunMissing when rerun-sdk is not installed."""
    try:
        import rerun as rr
    except ImportError as e:
        raise RerunMissing("export-rrd needs rerun-sdk: pip install 'dcf2[rerun]' (the optional extra rerun)") from e
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application_id="dcf2")
    rec.save(str(out))
    _log_scene(rr, rec, recording.scene)
    trails: list[list[list[float]]] = [[] for _ in recording.scene["robots"]]
    for f in recording.frames:
        _set_time(rr, rec, float(f["t"]))
        _log_frame(rr, rec, recording.scene, f, trails)
    rec.flush()
