"""The control loop's sonar handling (controller.control.loop) against the real emulator over TCP on 127.0.0.1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arcos import connect_tcp
from arcos.params import P3DX, SonarPose
from controller.control.loop import ControlLoop, edge_point, make_planner
from controller.planner import PlannerConfig
from emulator.geometry import Circle
from emulator.world import RobotSpec, World
from tests.emulator_helpers import running
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)


def test_edge_point_on_the_p3dx_ring() -> None:
    # the rear transducer (-255, -27) mm at -170 deg (ARIA's params/p3dx.p) sits 0.256 m from the centre: a
    # reading at the 0.1 m minimum range is placed 0.26 m from it, not 0.356 m (where range 0.1 puts it)
    rear = P3DX.sonar_poses[11]
    assert (rear.x, rear.y) == (-0.255, -0.027)
    x, y = edge_point(rear, 0.26, 0.1)
    t = math.hypot(x - rear.x, y - rear.y)
    assert math.isclose(math.hypot(x, y), 0.26, abs_tol=1e-9)
    assert math.isclose(math.atan2(y - rear.y, x - rear.x), rear.th, abs_tol=1e-9)  # on the transducer's axis
    assert t < 0.01
    # the side transducer (69, 136) mm at 90 deg: 0.1 m along its axis is already inside the 0.26 m disc
    side = P3DX.sonar_poses[0]
    assert edge_point(side, 0.26, 0.1) == pytest.approx((0.069, 0.236))
    # a transducer outside the disc is its own edge point
    assert edge_point(SonarPose(0.3, 0.0, 0.0), 0.26, 0.1) == (0.3, 0.0)


async def _memory_behind() -> float:
    """The loop's nearest remembered hit behind a robot whose rear touches a disc: its distance from the centre."""
    # the disc's edge 2 cm behind the robot's 0.25 m disc, on its axis: every rear reading is clamped at 0.1 m
    world = World([RobotSpec("r1", start=(0.0, 0.0, 0.0))], np.random.default_rng(0),
                  obstacles=[("post", Circle(-0.47, 0.0, 0.2))])
    async with running(world) as srv, connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=srv.clock,
                                                  timeout=5.0) as client:
        loop = ControlLoop(client, make_planner("dvsf2", (1.0, 0.0), PlannerConfig()))
        for _ in range(6):  # the robot stands still: every SIP's readings go into the memory
            s = await client.wait_sip(2.0)
            loop.observe(s)
        clamped = [e for e in s.sonar if e is not None and e.is_min_range]  # the client flags them (arcos)
        assert clamped and all(e.range == pytest.approx(0.1) and e.pose.x < -0.15 for e in clamped)
        pts = loop.memory.points(s.sip_time)
    behind = pts[pts[:, 0] < -0.2]
    assert len(behind) > 0
    return float(np.hypot(behind[:, 0], behind[:, 1]).min())


async def test_min_range_reading_is_a_hit_at_the_robots_edge() -> None:
    # the hit lies 1 cm outside the robot's disc, where the safety cap forbids backing into it (at the minimum
    # range along the transducer's axis it would lie 0.1 m behind the disc although the disc touches it)
    assert await _memory_behind() == pytest.approx(0.26, abs=0.005)
