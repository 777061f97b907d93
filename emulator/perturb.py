"""A seeded perturbation of a scenario's world, so that a seed gives a fixed-parameter planner a real sample.

A planner with no random choice of its own (``dvsf2``, ``paper-dvsf2``) in a world with none gives the same run
for every seed. With a :class:`Perturbation`, the seed also moves each robot's start pose (uniform within
``±start_xy_m`` in x and y and ``±start_heading_rad`` in heading), adds uniform sonar noise of ``±sonar_noise_m``
to every echo (:mod:`emulator.sonar`) and chooses the odometry error mode (:mod:`emulator.odometry`; its random
draws come from the world's seeded generator).

The start poses come from their own generator, ``default_rng((seed, START_STREAM))``, not from the world's: any
simulation of the same scenario (a baseline outside the emulator too) gets the same starts for the same seed.
A jittered start that overlaps an obstacle, the map, a mover at t = 0 or another robot is drawn again (the
scenario's own placement check), up to :data:`MAX_DRAWS` times.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from emulator.odometry import OdomErrorMode
from emulator.scenario import Scenario, ScenarioError, check_placement

__all__ = ["MAX_DRAWS", "PERTURBED", "START_STREAM", "Perturbation", "perturbed_scenario"]

START_STREAM = 0x5EED  # the second word of the start poses' generator seed
MAX_DRAWS = 100


@dataclass(frozen=True, slots=True)
class Perturbation:
    """What a seed changes in the world: start jitter (m, rad, half-widths), sonar noise (m, half-width) and
    the odometry error mode (``None``: the scenario's)."""

    start_xy_m: float = 0.0
    start_heading_rad: float = 0.0
    sonar_noise_m: float = 0.0
    odom_error_mode: OdomErrorMode | None = None


# ``--perturb``: a few cm and degrees at the start, a Pioneer sonar's centimetre of range noise, and MobileSim's
# odometry error drawn once per robot (0.75 % of distance, emulator.odometry)
PERTURBED = Perturbation(start_xy_m=0.03, start_heading_rad=math.radians(3.0), sonar_noise_m=0.01,
                         odom_error_mode=OdomErrorMode.RANDOM_INIT)


def perturbed_scenario(scenario: Scenario, perturbation: Perturbation, seed: int) -> Scenario:
    """``scenario`` with every robot's start jittered for ``seed`` (the same for the same seed), and the
    perturbation's odometry mode; raises ``ScenarioError`` when no free jittered start is found."""
    p = perturbation
    if p.odom_error_mode is not None:
        scenario = dataclasses.replace(scenario, odom_error_mode=p.odom_error_mode)
    if p.start_xy_m == 0.0 and p.start_heading_rad == 0.0:
        return scenario
    rng = np.random.default_rng((seed, START_STREAM))
    for _ in range(MAX_DRAWS):
        robots = []
        for rc in scenario.robots:
            dx, dy = rng.uniform(-p.start_xy_m, p.start_xy_m, 2)
            dth = rng.uniform(-p.start_heading_rad, p.start_heading_rad)
            x, y, th = rc.start
            robots.append(dataclasses.replace(rc, start=(x + float(dx), y + float(dy), th + float(dth))))
        candidate = dataclasses.replace(scenario, robots=tuple(robots))
        try:
            check_placement(candidate)
        except ScenarioError:
            continue
        return candidate
    raise ScenarioError(str(scenario.source), "robots", f"no free start within the perturbation in {MAX_DRAWS} "
                        "draws")
