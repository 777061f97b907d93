"""Dead and stuck transducers (controller.planner.sonar_health) flagged by the control loop against the real emulator
with its sonar faults on, over real loopback TCP on virtual time; and the blind sector's cap."""

from __future__ import annotations

import asyncio
import math

import numpy as np

from arcos.client import connect_tcp
from arcos.params import P3DX
from arcos.virtual import VirtualTimeLoop, run_virtual
from controller.control.drive import drive
from controller.control.loop import ControlLoop, LoopResult
from controller.planner import PlannerOutput, SafetySettings, safe_speed
from controller.planner.sonar_health import SonarFault, SonarHealth, SonarHealthSettings, blind_points, ring_neighbours
from emulator.faults import Faults
from emulator.geometry import Segment
from emulator.server import EmulatorServer, ServerConfig
from emulator.world import RobotSpec, World
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

ANGLES = np.array([q.th for q in P3DX.sonar_poses])
MOUNTS = np.array([(q.x, q.y, q.th) for q in P3DX.sonar_poses])


async def _drive(faults: Faults, wall: Segment, goal: tuple[float, float],
                 run_s: float) -> tuple[ControlLoop, LoopResult, float, list[float]]:
    """One p3dx driving to ``goal`` beside ``wall``: its loop, result, first cycle's time and every v commanded."""
    world = World([RobotSpec("r1", P3DX)], np.random.default_rng(0), obstacles=[("wall", wall)], faults=faults)
    loop = asyncio.get_running_loop()
    assert isinstance(loop, VirtualTimeLoop)
    held: list[ControlLoop] = []
    times: list[float] = []
    vs: list[float] = []

    def on_cycle(now: float, out: PlannerOutput) -> None:
        times.append(now)
        vs.append(out.v)

    def on_loop(lp: ControlLoop) -> None:
        held.append(lp)
        lp.on_cycle = on_cycle

    async with EmulatorServer(world, ServerConfig(port=0, seed=1), clock=loop.clock) as srv, \
            connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=loop.clock, lost_after=3.0) as client:
        result = await drive(client, goal, planner="dvsf2", timeout=run_s, on_loop=on_loop)
    return held[0], result, times[0], vs


def test_a_dead_and_a_stuck_transducer_are_flagged_within_2_s_and_ignored() -> None:
    faults = Faults(sonar_dead=(3,), sonar_stuck=((5, 1.0),))
    loop, result, t0, _ = run_virtual(_drive(faults, Segment(1.2, -3.0, 1.2, 3.0), (0.6, 0.0), 4.0))
    flags = {i: (f, t - t0) for i, f, t in loop.health.events}
    print("flagged after the first cycle: " + ", ".join(f"{i} {f.name.lower()} {t:.2f} s"
                                                        for i, (f, t) in flags.items()))
    assert set(flags) == {3, 5}
    assert flags[3][0] is SonarFault.DEAD and flags[5][0] is SonarFault.STUCK
    assert all(t <= 2.0 for _, t in flags.values())
    assert [(k, f) for k, f, _ in result.sonar_flags] == [(3, "dead"), (5, "stuck")]
    s = loop.client.last_state
    assert s is not None and s.sonar[5] is not None
    pts, _, _ = loop.perception.scene(s.sip_time, s.x, s.y)
    end = np.array([s.sonar[5].odom_x, s.sonar[5].odom_y])  # where the stuck reading would put an echo
    assert pts.shape[0] and np.hypot(*(pts - end).T).min() > 0.1


def test_healthy_sonar_driving_along_a_wall_flags_nothing() -> None:
    loop, result, _, _ = run_virtual(_drive(Faults(), Segment(-1.0, 0.7, 4.0, 0.7), (3.0, 0.0), 6.0))
    assert not loop.health.events and result.sonar_flags == ()
    assert (loop.health.flagged == SonarFault.NONE).all()


def test_the_blind_sector_ahead_slows_the_robot_and_one_beside_it_does_not() -> None:
    nb = ring_neighbours(ANGLES)
    assert set(nb[3]) == {2, 4} and set(nb[0]) == {1, 14}  # 15 points the same way as 0 (90°)
    settings, pose = SafetySettings(), (1.0, 2.0, 0.5)

    def cap(k: int) -> float:
        flagged = np.zeros(len(ANGLES), dtype=bool)
        flagged[k] = True
        pts = blind_points(pose, MOUNTS, flagged, nb, SonarHealthSettings().blind_range)
        return safe_speed(0.4, *pose, pts, settings, 0.25, 0.3)

    assert 0.2 < cap(3) < 0.3  # front: the speed that stops within 0.3 m of the transducer
    assert cap(0) == 0.4  # the left side: nothing ahead
    back = np.zeros(len(ANGLES), dtype=bool)
    back[12] = True  # a rear transducer: backing up fast is slowed, at v_reverse (0.25 m/s) it can stop in time
    pts = blind_points(pose, MOUNTS, back, nb, 0.3)
    assert -0.4 < safe_speed(-0.4, *pose, pts, settings, 0.25, 0.3) < -0.25
    assert safe_speed(-0.25, *pose, pts, settings, 0.25, 0.3) == -0.25


def test_a_flag_is_lifted_by_the_reading_that_breaks_it() -> None:
    h = SonarHealth(SonarHealthSettings(), ANGLES)
    ranges = np.full(16, 5.0)
    at_max = np.ones(16, dtype=bool)  # nothing seen but by 2 and 4, which close in on a wall
    at_max[[2, 4]] = False
    for k in range(20):
        ranges[[2, 4]] = 1.0 - 0.03 * k
        h.update(0.1 * k, ranges, at_max, 0.03, 0.0)
    assert h.flagged[3] == SonarFault.DEAD and h.events[0][:2] == (3, SonarFault.DEAD)
    assert math.isclose(h.events[0][2], 1.8)  # the first SIP 1.8 s into the streak, having moved 0.54 m
    at_max[3], ranges[3] = False, 0.9
    h.update(2.0, ranges, at_max, 0.03, 0.0)
    assert h.flagged[3] == SonarFault.NONE
    still = SonarHealth(SonarHealthSettings(), ANGLES)  # a robot that does not move flags nothing
    for k in range(30):
        ranges[[2, 4]] = 1.0 - 0.02 * k
        still.update(0.1 * k, ranges, np.arange(16) != 2, 0.0, 0.0)
    assert not still.events
