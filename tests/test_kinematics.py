"""Drive kinematics: acceleration profiles, MOVE, HEAD, VEL2, ESTOP, enable gating, watchdog hold."""

from __future__ import annotations

import math

import pytest

from arcos.params import P3DX
from emulator.kinematics import Drive

DT = 0.01


def run(d: Drive, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        d.advance(DT)


def test_accel_profile_timing_and_distance() -> None:
    d = Drive([P3DX])
    d.set_vel(0, 0.6)
    run(d, 1.0)
    assert d.v[0] == pytest.approx(0.3)  # 0.3 m/s^2 for 1 s
    run(d, 1.0)
    assert d.v[0] == pytest.approx(0.6)
    # distance under a linear ramp 0 -> 0.6 m/s over 2 s: 0.6 m (Euler with the new speed: +v dt/2 ... )
    assert d.x[0] == pytest.approx(0.6, abs=0.004)
    d.set_trans_decel(0, 0.6)
    d.set_vel(0, 0.0)
    run(d, 0.5)
    assert d.v[0] == pytest.approx(0.3)
    run(d, 0.6)
    assert d.v[0] == 0.0


def test_hard_cap_and_setv() -> None:
    d = Drive([P3DX])
    d.set_vel(0, 5.0)
    run(d, 5.0)
    assert d.v[0] == pytest.approx(P3DX.max_vel)
    d.set_max_vel(0, 0.2)
    run(d, 4.0)
    assert d.v[0] == pytest.approx(0.2)
    d.set_rot_vel(0, 10.0)
    run(d, 3.0)
    assert d.w[0] == pytest.approx(P3DX.max_rot_vel)


def test_move_stops_at_distance() -> None:
    d = Drive([P3DX])
    d.move(0, 1.0)
    t = 0.0
    while d.trans_mode[0] == 1 and t < 10.0:
        d.advance(DT)
        t += DT
    assert d.x[0] == pytest.approx(1.0, abs=1e-9)
    assert d.v[0] == 0.0
    assert t == pytest.approx(2.0 * math.sqrt(1.0 / 0.3), abs=0.2)  # triangle profile, peak sqrt(a d)
    d.set_max_vel(0, 0.2)
    d.move(0, -0.5)
    run(d, 5.0)
    assert d.x[0] == pytest.approx(0.5, abs=1e-9)


def test_head_reaches_heading_and_dhead() -> None:
    d = Drive([P3DX])
    d.set_heading(0, math.radians(90))
    run(d, 3.0)
    assert d.th[0] == pytest.approx(math.radians(90), abs=1e-6)
    assert d.w[0] == pytest.approx(0.0, abs=1e-9)
    d.delta_heading(0, math.radians(-135))
    run(d, 4.0)
    assert d.th[0] == pytest.approx(math.radians(-45), abs=1e-6)
    d.set_max_rot_vel(0, math.radians(20))
    d.set_heading(0, math.radians(45))
    run(d, 1.0)
    assert abs(d.w[0]) <= math.radians(20) + 1e-12


def test_vel2_diff_conv() -> None:
    d = Drive([P3DX])
    d.set_vel2(0, 0.1, 0.3)
    run(d, 3.0)
    assert d.v[0] == pytest.approx(0.2)
    assert d.w[0] == pytest.approx(100.0 * 0.0056)  # (300 - 100)/2 mm/s x DiffConvFactor


def test_estop_is_fast_and_ignores_commands_until_stopped() -> None:
    d = Drive([P3DX])
    d.set_vel(0, 0.5)
    run(d, 2.0)
    d.estop(0)
    assert not d.set_vel(0, 0.5)
    run(d, 0.06)
    assert d.v[0] == 0.0
    assert d.set_vel(0, 0.1)


def test_disabled_motors_decelerate_and_ignore() -> None:
    d = Drive([P3DX])
    d.set_vel(0, 0.3)
    run(d, 1.0)
    d.enable(0, False)
    assert not d.set_vel(0, 0.3)
    run(d, 1.0)
    assert d.v[0] == 0.0
    d.enable(0, True)
    assert d.set_vel(0, 0.3)


def test_hold_and_release_restore_command() -> None:
    d = Drive([P3DX, P3DX])
    d.set_vel(0, 0.3)
    d.set_rot_vel(1, 0.5)
    run(d, 2.0)
    d.hold(0)
    run(d, 2.0)
    assert d.v[0] == 0.0
    assert d.w[1] == pytest.approx(0.5)  # the other robot is not affected
    d.release(0)
    run(d, 2.0)
    assert d.v[0] == pytest.approx(0.3)
    d.hold(0)
    d.set_vel(0, 0.1)  # a new command replaces the remembered one
    d.release(0)
    run(d, 2.0)
    assert d.v[0] == pytest.approx(0.1)
