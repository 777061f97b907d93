"""MobileSim's odometry error modes (emulator.odometry), alone and through the emulator's sessions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arcos import connect_tcp
from emulator.odometry import DEFAULT_ODOM_ERROR, OdomError, OdomErrorMode, Odometry
from emulator.scenario import ScenarioError, parse_scenario
from emulator.world import RobotSpec, World
from tests.emulator_helpers import running
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)


def drive_arc(odo: Odometry, v: float, w: float, seconds: float, dt: float = 0.1
              ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The true pose along an arc from the origin, read by ``odo`` every ``dt``; (true, odometry) at the end."""
    x = y = th = 0.0
    odo.reset((0.0, 0.0, 0.0))
    od = (0.0, 0.0, 0.0)
    for _ in range(round(seconds / dt)):
        if abs(w) > 1e-12:
            x += v / w * (math.sin(th + w * dt) - math.sin(th))
            y -= v / w * (math.cos(th + w * dt) - math.cos(th))
        else:
            x += v * dt * math.cos(th)
            y += v * dt * math.sin(th)
        th += w * dt
        od = odo.read((x, y, th))
    return (x, y, th), od


def test_none_is_the_true_motion_exactly() -> None:
    odo = Odometry(OdomErrorMode.NONE)
    odo.reset((1.0, 2.0, 0.5))
    x, y, th = odo.read((1.0 + math.cos(0.5), 2.0 + math.sin(0.5), 0.5))
    assert (x, y, th) == pytest.approx((1.0, 0.0, 0.0))
    assert odo.simstat() == (0x04, 0, 0, 0)


def test_none_integrated_arc_matches_truth() -> None:
    truth, od = drive_arc(Odometry(OdomErrorMode.NONE), 0.2, math.radians(10), 3.0)
    assert od == pytest.approx(truth, abs=1e-12)


def test_constant_scales_distance_and_turn() -> None:
    odo = Odometry(OdomErrorMode.CONSTANT)
    (tx, _, _), (x, y, th) = drive_arc(odo, 0.5, 0.0, 2.0)
    assert tx == pytest.approx(1.0) and x == pytest.approx(1.0075) and y == pytest.approx(0.0, abs=1e-12)
    _, (_, _, th) = drive_arc(odo, 0.0, math.radians(10), 3.0)
    e_th = math.radians(0.0075)  # Stage reads odom_error's heading term in degrees
    assert math.degrees(th) == pytest.approx(30.0 * (1.0 + e_th))
    # the arc of ARIA's probe (200 mm/s, 10 deg/s, 3 s): the integrated pose of the scaled motion
    truth, od = drive_arc(odo, 0.2, math.radians(10), 3.0)
    assert math.hypot(od[0] - truth[0], od[1] - truth[1]) < 0.01 and od[2] - truth[2] == pytest.approx(
        math.radians(30) * e_th)


def test_constant_simstat_fields_as_mobilesim_writes_them() -> None:
    flags, ex, ey, eth = Odometry(OdomErrorMode.CONSTANT).simstat()
    assert flags == 0x04 and ex == ey == 75_000_000
    assert eth == 75_000  # AMRISim's SIMSTAT with --odom-error-mode constant (tests/golden/amrisim-models.json)


def test_random_modes_are_seeded_and_bounded() -> None:
    a = Odometry(OdomErrorMode.RANDOM_INIT, np.random.default_rng(7))
    b = Odometry(OdomErrorMode.RANDOM_INIT, np.random.default_rng(7))
    assert a.error == b.error
    lim = DEFAULT_ODOM_ERROR[0]
    assert all(-lim <= e <= lim for e in (a.error.x, a.error.y, a.error.th))
    each = Odometry(OdomErrorMode.RANDOM_EACH_UPDATE, np.random.default_rng(7))
    seen = set()
    each.reset((0.0, 0.0, 0.0))
    for k in range(1, 6):
        each.read((0.1 * k, 0.0, 0.0))
        seen.add(each.error)
    assert len(seen) == 5
    with pytest.raises(ValueError):
        Odometry(OdomErrorMode.RANDOM_INIT)


def test_jump_keeps_the_odometry() -> None:
    for mode in OdomErrorMode:
        odo = Odometry(mode, np.random.default_rng(0))
        odo.reset((0.0, 0.0, 0.0))
        before = odo.read((0.5, 0.0, 0.0))
        odo.keep_through_jump(before, (3.0, -1.0, 1.0))
        assert odo.read((3.0, -1.0, 1.0)) == pytest.approx(before)


def test_error_record_simstat_truncates() -> None:
    assert OdomError(-0.00123456789, 0.0, 0.0).simstat_fields()[0] == -12345678


def test_scenario_key_and_its_errors(tmp_path: object) -> None:
    from pathlib import Path

    base = {"name": "s", "time_limit_s": 10, "robots": [{"name": "r1", "start": [0, 0, 0], "goal": [1, 0]}]}
    assert parse_scenario(base, Path("s.toml")).odom_error_mode is OdomErrorMode.NONE
    sc = parse_scenario({**base, "odom_error_mode": "random_init"}, Path("s.toml"))
    assert sc.odom_error_mode is OdomErrorMode.RANDOM_INIT
    with pytest.raises(ScenarioError, match="odom_error_mode"):
        parse_scenario({**base, "odom_error_mode": "sometimes"}, Path("s.toml"))


async def test_session_odometry_drifts_and_truth_stays() -> None:
    world = World([RobotSpec("r1")], np.random.default_rng(0))
    async with running(world, speed=4.0, odom_error_mode=OdomErrorMode.CONSTANT) as srv, \
            connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=srv.clock) as c:
        await c.enable_motors()
        await c.set_vel(0.3)
        for _ in range(25):
            await c.wait_sip(5.0)
        await c.stop()
        for _ in range(20):
            st = await c.wait_sip(5.0)
        truth = await c.request_sim_truth(5.0)
        true_x = world.pose(0)[0]
        assert true_x > 0.5
        assert st.x == pytest.approx(true_x * 1.0075, abs=0.0015)  # 0.75 % long, to a position unit (0.485 mm)
        assert truth.x == pytest.approx(true_x, abs=0.001)  # SIMSTAT: the true pose
        assert truth.raw.odom_error_x == 75_000_000
