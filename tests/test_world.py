"""World: stepping, contacts and stall, mover push, ground truth queries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.geometry import Box, Circle
from emulator.movers import Mover
from emulator.world import RobotSpec, World


def test_empty_world_layout_and_step_remainder() -> None:
    w = World.empty(3)
    assert [r.name for r in w.robots] == ["r1", "r2", "r3"]
    assert w.pose(2) == (0.0, 2.0, 0.0)
    assert w.index_of("r2") == 1
    assert w.robot_separation(0) == pytest.approx(0.5)
    assert w.clearance(0) == math.inf
    for _ in range(10):
        w.step(0.015)
    assert w.t == pytest.approx(0.15)
    assert World.empty(1).robot_separation(0) is None


def test_odometry_of_commanded_motion() -> None:
    w = World.empty(1)
    w.drive.set_vel(0, 0.3)
    w.step(3.0)  # 1 s ramp (0.15 m) + 2 s at 0.3 m/s (0.6 m)
    x, y, th = w.pose(0)
    assert x == pytest.approx(0.75, abs=0.003)
    assert y == 0.0 and th == 0.0
    assert w.velocity(0) == (pytest.approx(0.3), 0.0)


def test_stall_on_box_counted_once_and_back_away() -> None:
    w = World([RobotSpec("r1")], np.random.default_rng(0), obstacles=[("box", Box(2.0, 0.0, 0.5, 2.0))])
    w.drive.set_vel(0, 0.5)
    w.step(6.0)
    x, _, _ = w.pose(0)
    assert x == pytest.approx(2.0 - 0.25 - 0.25, abs=1e-3)  # footprint touches the box's face
    assert w.stalled(0)
    assert w.clearance(0) == pytest.approx(0.0, abs=1e-3)
    assert w.contact_count(0) == 1
    assert w.in_contact_with(0) == ["box"]
    w.drive.set_rot_vel(0, 0.5)  # rotating in contact is allowed
    w.step(1.0)
    assert w.pose(0)[2] > 0.3 and w.pose(0)[0] <= 1.5 + 1e-9
    w.drive.set_rot_vel(0, 0.0)
    w.drive.set_heading(0, 0.0)
    w.drive.set_vel(0, -0.3)
    w.step(4.0)
    assert w.pose(0)[0] < 1.0 and not w.stalled(0)
    w.drive.set_vel(0, 0.5)
    w.step(6.0)
    assert w.contact_count(0) == 2  # a new contact after the first ended
    assert [e.other_name for e in w.contact_events] == ["box", "box"]


def test_robots_never_pass_through_each_other() -> None:
    w = World([RobotSpec("a"), RobotSpec("b", start=(2.0, 0.0, math.pi))], np.random.default_rng(0))
    w.drive.set_vel(0, 0.5)
    w.drive.set_vel(1, 0.5)
    w.step(5.0)
    sep = w.robot_separation(0)
    assert sep is not None and -1e-3 <= sep <= 1e-3
    assert w.stalled(0) and w.stalled(1)
    assert w.contact_counts() == [1, 1]
    assert {(e.robot_name, e.other_name) for e in w.contact_events} == {("a", "b"), ("b", "a")}


def test_mover_pushes_robot_and_counts_contact() -> None:
    mover = Mover("m1", Circle(0.0, 0.0, 0.2), ((2.0, 0.0), (-2.0, 0.0)), 0.5, "once")
    w = World([RobotSpec("r1")], np.random.default_rng(0), movers=[mover])
    w.step(4.0)  # the mover reaches the robot after (2 - 0.45) / 0.5 = 3.1 s and keeps pushing
    mx = w.mover_poses()[0].x
    assert mx == pytest.approx(0.0)
    assert w.pose(0)[0] == pytest.approx(mx - 0.45, abs=1e-3)
    assert w.contact_count(0) == 1
    assert w.contact_events[0].other_name == "m1"
    assert w.contact_events[0].t == pytest.approx(3.1, abs=0.02)


def test_mover_cannot_push_robot_through_wall() -> None:
    mover = Mover("m1", Circle(0.0, 0.0, 0.2), ((1.0, 0.0), (-1.0, 0.0)), 0.5, "once")
    w = World([RobotSpec("r1")], np.random.default_rng(0), movers=[mover],
              obstacles=[("wall", Box(-0.5, 0.0, 0.2, 3.0))])
    w.step(2.0)
    assert w.pose(0)[0] == pytest.approx(-0.15, abs=1e-3)  # pinned: the wall's face at -0.4 plus the radius
    assert w.contact_count(0) == 2  # wall and mover
    assert w.stalled(0)
    assert sorted(w.in_contact_with(0)) == ["m1", "wall"]


def test_set_pose_reset_and_clearance() -> None:
    w = World([RobotSpec("r1", start=(0.5, 0.5, 0.0))], np.random.default_rng(0),
              obstacles=[("c", Circle(3.0, 0.5, 0.5))])
    assert w.clearance(0) == pytest.approx(3.0 - 0.5 - 0.5 - 0.25)
    w.set_pose(0, 1.0, 0.5, math.radians(90))
    assert w.pose(0) == pytest.approx((1.0, 0.5, math.radians(90)))
    assert w.clearance(0) == pytest.approx(1.25)
    w.drive.set_vel(0, 0.3)
    w.step(1.0)
    w.reset_robot(0)
    assert w.pose(0) == (0.5, 0.5, 0.0)
    assert w.velocity(0) == (0.0, 0.0)
    w.step(1.0)
    assert w.pose(0) == (0.5, 0.5, 0.0)
