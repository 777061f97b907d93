"""Real-time factor of the emulated world (stepping plus sonar at the 100 ms SIP period, no network).

For 1, 8, 32 and 128 robots in a seeded random 20 m x 20 m field of 50 static obstacles (circles, boxes,
polygons) and 5 movers, robots placed free. Two driving patterns, commands renewed every SIP:

* ``rtf_<n>``: a reactive driver (what a planner does): drive at 0.5 m/s, turn on the spot while the
  front sonars see something closer than 0.6 m;
* ``rtf_<n>_crash``: random velocity commands every second, so robots run into things and stay pressed
  against them (stalled) - the expensive case, every substep then runs the contact resolution.

On this 2-core VM (AMD EPYC, Python 3.11, numpy 2.4, numba 0.68) with other jobs loading it (load average
4.4-4.8), four runs of ``python bench/emulator.py --no-sip`` gave rtf_8 82-87, rtf_32 33-35, rtf_128 17.3-17.8
and rtf_128_crash 14.8-15.5. Most of a step is the compiled clearance, contact and sonar loops of
``emulator/kernels.py``.

The last output line is a JSON object of the figures (simulated seconds per wall-clock second), followed by
the SIP period jitter with 16 connected clients at speed 1 (``bench/emulator_sip.py``: ``sip_jitter_ms_p50``,
``sip_jitter_ms_p99``, ``sip_jitter_ms_max`` and the machine's scheduling baseline), measured side by side
without and with two viewers on the live view (the same keys with ``_views``; one viewer reads every frame,
the other is stalled: ``view_frames_per_s`` is what the reading one got), 2 x 10 s of each, alternated.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

# run as ``python bench/emulator.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the project root, for ``bench.*``

import numpy as np

from bench.emulator_sip import sip_jitter_with_views
from emulator.geometry import Box, Circle, Polygon, Shape, build_geometry, signed_distance
from emulator.movers import Mover
from emulator.world import RobotSpec, World

FIELD = 20.0  # m
SIP_S = 0.1
SIM_SECONDS = 10.0


def field(rng: np.random.Generator) -> tuple[list[tuple[str, Shape]], list[Mover]]:
    obstacles: list[tuple[str, Shape]] = []
    for k in range(50):
        cx, cy = rng.uniform(-FIELD / 2 + 1, FIELD / 2 - 1, 2)
        kind = k % 3
        shape: Shape
        if kind == 0:
            shape = Circle(float(cx), float(cy), float(rng.uniform(0.1, 0.4)))
        elif kind == 1:
            w, h = rng.uniform(0.2, 0.8, 2)
            shape = Box(float(cx), float(cy), float(w), float(h), float(rng.uniform(0, math.pi)))
        else:
            angs = np.sort(rng.uniform(0, 2 * math.pi, 5))
            r = rng.uniform(0.2, 0.5, 5)
            shape = Polygon(tuple((float(cx + a * math.cos(t)), float(cy + a * math.sin(t)))
                                  for a, t in zip(r, angs, strict=True)))
        obstacles.append((f"o{k}", shape))
    movers = []
    for k in range(5):
        a, b = rng.uniform(-FIELD / 2 + 1, FIELD / 2 - 1, (2, 2))
        movers.append(Mover(f"m{k}", Circle(0.0, 0.0, 0.25), ((float(a[0]), float(a[1])),
                                                              (float(b[0]), float(b[1]))), 0.4))
    return obstacles, movers


def world(n: int, seed: int) -> World:
    rng = np.random.default_rng(seed)
    obstacles, movers = field(rng)
    geom = build_geometry([s for _, s in obstacles])
    placed: list[tuple[float, float]] = []
    while len(placed) < n:
        x, y = rng.uniform(-FIELD / 2 + 0.5, FIELD / 2 - 0.5, 2)
        if signed_distance(np.array([x]), np.array([y]), geom)[0] < 0.35:
            continue
        if any(math.hypot(x - px, y - py) < 0.6 for px, py in placed):
            continue
        placed.append((float(x), float(y)))
    robots = [RobotSpec(f"r{k + 1}", start=(x, y, float(rng.uniform(-math.pi, math.pi))))
              for k, (x, y) in enumerate(placed)]
    return World(robots, rng, obstacles=obstacles, movers=movers, sonar_noise=0.0005)


def rtf(n: int, *, crash: bool, seed: int = 0) -> float:
    w = world(n, seed)
    rng = np.random.default_rng(seed + 1)
    steps = int(SIM_SECONDS / SIP_S)
    ranges = w.all_sonar_ranges()
    start = time.perf_counter()
    for k in range(steps):
        if crash:
            if k % 10 == 0:
                for i in range(n):
                    w.drive.set_vel(i, float(rng.uniform(-0.2, 0.6)))
                    w.drive.set_rot_vel(i, float(rng.uniform(-0.5, 0.5)))
        else:
            blocked = ranges[:, 2:6].min(axis=1) < 0.6
            for i in range(n):
                w.drive.set_vel(i, 0.0 if blocked[i] else 0.5)
                w.drive.set_rot_vel(i, 0.8 if blocked[i] else 0.0)
        w.step(SIP_S)
        ranges = w.all_sonar_ranges()
    wall = time.perf_counter() - start
    return SIM_SECONDS / wall


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--no-sip", action="store_true", help="skip the SIP-jitter part (world figures only)")
    ap.add_argument("--robots", type=int, nargs="*", default=[1, 8, 32, 128], help="robot counts to run")
    args = ap.parse_args(argv)
    figures: dict[str, float] = {}
    for n in args.robots:
        figures[f"rtf_{n}"] = round(rtf(n, crash=False), 2)
        figures[f"rtf_{n}_crash"] = round(rtf(n, crash=True), 2)
        print(f"{n:4d} robots: {figures[f'rtf_{n}']:.1f}x real time "
              f"({figures[f'rtf_{n}_crash']:.1f}x with random crashing)", flush=True)
    figures["sim_seconds"] = SIM_SECONDS
    if args.no_sip:
        print(json.dumps(figures))
        return 0
    jitter = sip_jitter_with_views(16, 40.0, views=2, rounds=2)
    for tail, what in (("", "no viewer"), ("_views", "2 viewers")):
        print(f"  16 clients, {what}: |SIP period - 100 ms| p50 {jitter['sip_jitter_ms_p50' + tail]:.2f} ms, "
              f"p99 {jitter['sip_jitter_ms_p99' + tail]:.2f} ms, max {jitter['sip_jitter_ms_max' + tail]:.2f} ms, "
              f"SIPs received {jitter['sip_received_ratio' + tail]:.3f}", flush=True)
    print(f"  the reading viewer got {jitter['view_frames_per_s']:.1f} frames/s", flush=True)
    figures.update(jitter)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
