"""A seeded world gives the recorded trajectory: poses, sonar ranges, stall flags and contacts, SIP by SIP.

Six robots on a ring facing a 4 m x 4 m field of circles, boxes, a polygon and a wall, with two movers, and
two robots facing each other under the wall (some start in contact), sonar noise on, driven by random
velocity commands renewed every second, so that they run into the obstacles, each other and the movers
(cut-backs, pushes, contacts). Every 100 ms SIP the sums of the poses and ranges, the stall flags and the
contact counts are compared with ``tests/golden/world-trajectory.json`` (1e-9), and at the end every pose,
range, clearance and contact event. Regenerate with ``python -m tests.test_world_trajectory_golden`` (only
when the world's behaviour is meant to change).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from emulator.geometry import Box, Circle, Polygon, Segment, Shape
from emulator.movers import Mover
from emulator.world import RobotSpec, World

GOLDEN = Path(__file__).parent / "golden" / "world-trajectory.json"
SIPS = 20  # 2 simulated s
TOL = 1e-9


def _world() -> World:
    obstacles: list[tuple[str, Shape]] = [
        ("c1", Circle(-0.9, 0.5, 0.3)),
        ("c2", Circle(0.7, -0.8, 0.25)),
        ("b1", Box(0.4, 0.9, 0.8, 0.4, 0.4)),
        ("b2", Box(-0.7, -0.8, 0.5, 0.7, -0.2)),
        ("p1", Polygon(((1.0, 0.0), (1.5, 0.3), (1.3, 0.8), (0.9, 0.6)))),
        ("wall", Segment(-2.0, 2.0, 2.0, 2.0)),
    ]
    movers = [Mover("m1", Circle(0.0, 0.0, 0.25), ((-1.8, 0.0), (1.8, 0.0)), 0.9),
              Mover("m2", Box(0.0, 0.0, 0.3, 0.5), ((0.0, -1.8), (0.0, 1.6)), 0.7, mode="loop")]
    rng = np.random.default_rng(7)
    robots = []
    for k in range(6):  # a ring of radius 1.7 m, facing the centre
        a = 2.0 * math.pi * k / 6 - 0.3
        robots.append(RobotSpec(f"r{k + 1}", start=(1.7 * math.cos(a), 1.7 * math.sin(a),
                                                    a + math.pi + float(rng.uniform(-0.4, 0.4)))))
    # two facing each other under the wall
    robots += [RobotSpec("r7", start=(-0.7, 1.65, 0.0)), RobotSpec("r8", start=(0.7, 1.65, math.pi))]
    return World(robots, rng, obstacles=obstacles, movers=movers, sonar_noise=0.0005)


def record() -> dict[str, Any]:
    """Step the world SIP by SIP and keep what the golden file holds."""
    w = _world()
    rng = np.random.default_rng(8)
    sips: list[dict[str, Any]] = []
    ranges = w.all_sonar_ranges()
    for k in range(SIPS):
        if k % 10 == 0:
            for i in range(w.n):
                w.drive.set_vel(i, float(rng.uniform(0.5, 1.0)))
                w.drive.set_rot_vel(i, float(rng.uniform(-0.15, 0.15)))
        w.step(0.1)
        ranges = w.all_sonar_ranges()
        p = w.poses()
        sips.append({"pose_sum": [float(v) for v in p.sum(axis=0)], "range_sum": float(ranges.sum()),
                     "stalled": [bool(v) for v in w.stalled_flags()], "contacts": w.contact_counts()})
    return {"sips": sips, "poses": w.poses().tolist(), "ranges": ranges.tolist(),
            "clearances": w.clearances().tolist(),
            "events": [[e.t, e.robot_name, e.other_name] for e in w.contact_events]}


def _close(a: Any, b: Any) -> bool:
    return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=0.0, atol=TOL))


def test_seeded_world_follows_the_recorded_trajectory() -> None:
    want = json.loads(GOLDEN.read_text())
    got = record()
    assert len(got["sips"]) == len(want["sips"])
    for k, (g, e) in enumerate(zip(got["sips"], want["sips"], strict=True)):
        assert _close(g["pose_sum"], e["pose_sum"]), k
        assert _close(g["range_sum"], e["range_sum"]), k
        assert g["stalled"] == e["stalled"], k
        assert g["contacts"] == e["contacts"], k
    for key in ("poses", "ranges", "clearances"):
        assert _close(got[key], want[key]), key
    assert len(got["events"]) == len(want["events"])
    for g, e in zip(got["events"], want["events"], strict=True):
        assert g[1:] == e[1:] and abs(g[0] - e[0]) <= TOL


def test_recorded_trajectory_has_contacts_pushes_and_stalls() -> None:
    """The recording exercises what it guards: contacts with obstacles, robots and movers, and stalls."""
    want = json.loads(GOLDEN.read_text())
    others = {e[2] for e in want["events"]}
    assert others & {"m1", "m2"} and others & {f"r{k}" for k in range(1, 9)} and others & {"c1", "c2", "b1", "b2",
                                                                                          "p1", "wall"}
    assert any(any(s["stalled"]) for s in want["sips"])


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(record(), indent=1) + "\n")
    print(f"wrote {GOLDEN}")
