"""The mover check (controller/avoid.py): its rollouts, the compiled kernel against the numpy statement, and the
commands it picks in worked situations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.avoid import (
    AvoidSettings,
    _candidates,
    check_command,
    compiled_penalty,
    radial_at_least,
    rollout_penalty,
    with_reversals,
)

S = AvoidSettings()
NONE = np.zeros((0, 2))


def test_the_compiled_rollouts_equal_the_numpy_statement() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        movers = rng.uniform(-1.5, 1.5, (int(rng.integers(1, 30)), 2))
        vel = rng.uniform(-0.4, 0.4, movers.shape)
        statics = rng.uniform(-1.2, 1.2, (int(rng.integers(0, 200)), 2))
        v0, w0 = rng.uniform(-0.25, 0.4), rng.uniform(-1.7, 1.7)
        cv, cw = _candidates(S, rng.uniform(-0.25, 0.4), rng.uniform(-1.7, 1.7))
        ref = rollout_penalty(0.1, -0.2, 0.7, v0, w0, cv, cw, movers, vel, statics, S)
        got = compiled_penalty(0.1, -0.2, 0.7, v0, w0, cv, cw, movers, vel, statics, S)
        np.testing.assert_allclose(got[0], ref[0], rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(got[1], ref[1])


def test_a_rollout_follows_the_unicycle_with_ramped_speed() -> None:
    # one mover point parked 1 m ahead, margin 0.15: driving at it from rest (v ramps at 0.3 m/s² to 0.4 m/s,
    # 0.267 m in the first 1.33 s) reaches the margin's edge (centre 0.40 m from the point, 0.60 m travelled)
    # after 1.33 + 0.333 / 0.4 = 2.17 s: a 2.2 s rollout comes inside, a 1.8 s one does not
    mover, still = np.array([[1.0, 0.0]]), np.zeros((1, 2))
    cv, cw = np.array([0.4]), np.array([0.0])
    long = AvoidSettings(horizon=2.2)
    assert rollout_penalty(0.0, 0.0, 0.0, 0.0, 0.0, cv, cw, mover, still, NONE, long)[0][0] > 0.0
    short = AvoidSettings(horizon=1.8)
    assert rollout_penalty(0.0, 0.0, 0.0, 0.0, 0.0, cv, cw, mover, still, NONE, short)[0][0] == 0.0
    # the same point moving away at 0.3 m/s is never reached
    away = np.array([[0.3, 0.0]])
    assert rollout_penalty(0.0, 0.0, 0.0, 0.0, 0.0, cv, cw, mover, away, NONE, long)[0][0] == 0.0


def test_nothing_moving_or_a_clear_command_is_left_alone() -> None:
    assert check_command(0.0, 0.0, 0.0, 0.3, 0.0, 0.4, 0.0, NONE, NONE, np.array([[1.0, 0.0]]), S) is None
    # a mover 2 m to the left, going further left: no conflict
    mover, vel = np.array([[0.0, 2.0]]), np.array([[0.0, 0.3]])
    assert check_command(0.0, 0.0, 0.0, 0.3, 0.0, 0.4, 0.0, mover, vel, NONE, S) is None


def test_a_mover_crossing_ahead_makes_the_robot_give_way() -> None:
    # robot at 0.35 m/s along +x; a disc's near edge at (1.0, 0.7) coming down at 0.3 m/s crosses its path
    # about when the robot gets there
    mover = np.array([[1.0, 0.7], [0.9, 0.75], [1.1, 0.75]])
    vel = np.tile([0.0, -0.3], (3, 1))
    want = (0.35, 0.0)
    got = check_command(0.0, 0.0, 0.0, 0.35, 0.0, *want, mover, vel, NONE, S)
    assert got is not None
    cv, cw = np.array([want[0], got[0]]), np.array([want[1], got[1]])
    before, after = rollout_penalty(0.0, 0.0, 0.0, 0.35, 0.0, cv, cw, mover, vel, NONE, S)[0]
    assert before > 0.0
    assert after < 0.5 * before


def test_a_mover_from_behind_gets_the_stopped_robot_moving() -> None:
    # stopped robot, something 0.6 m behind it coming on at 0.3 m/s along its axis: staying is the worst choice
    mover, vel = np.array([[-0.6, 0.0]]), np.array([[0.3, 0.0]])
    got = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S)
    assert got is not None
    assert got[0] > 0.0 or abs(got[1]) > 0.0


def test_the_way_out_does_not_run_into_a_static_wall() -> None:
    # the same threat from behind, and a wall 0.4 m ahead: every way that touches the wall within 1 s is worse
    # than any near miss of the mover
    mover, vel = np.array([[-0.6, 0.0]]), np.array([[0.3, 0.0]])
    wall = np.array([[0.4, y] for y in np.linspace(-1.0, 1.0, 41)])
    got = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, wall, S)
    assert got is not None
    _, static = rollout_penalty(0.0, 0.0, 0.0, 0.0, 0.0, np.array([got[0]]), np.array([got[1]]), mover, vel,
                                wall, S)
    assert static[0] == 0.0


@pytest.mark.parametrize("theta", [0.0, 1.0, -2.5])
def test_the_check_is_the_same_in_any_frame(theta: float) -> None:
    # rotating and shifting the whole situation rotates the rollouts: the same candidate wins
    mover = np.array([[1.0, 0.7]])
    vel = np.array([[0.0, -0.3]])
    c, s_ = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s_], [s_, c]])
    base = check_command(0.0, 0.0, 0.0, 0.35, 0.0, 0.35, 0.0, mover, vel, NONE, S)
    moved = check_command(2.0, -1.0, theta, 0.35, 0.0, 0.35, 0.0, mover @ rot.T + [2.0, -1.0], vel @ rot.T, NONE,
                          S)
    assert base is not None and moved is not None
    assert moved == pytest.approx(base)


def test_a_measured_approach_overrides_a_lagging_velocity() -> None:
    # a mover 1 m ahead whose fitted velocity still says it leaves (+x at 0.25 m/s) although its distance
    # shrinks at 0.25 m/s (it turned back): the check sees it come at 0.25 m/s towards the robot; a point
    # approaching no faster than rate_min keeps its velocity
    pts = np.array([[1.0, 0.0], [0.0, 1.0]])
    vel = np.array([[0.25, 0.0], [0.1, 0.0]])
    out = radial_at_least(0.0, 0.0, pts, vel, np.array([0.25, 0.15]), 0.2)
    np.testing.assert_allclose(out[0], [-0.25, 0.0])
    np.testing.assert_allclose(out[1], [0.1, 0.0])
    # a velocity that already comes faster is left as it is
    fast = radial_at_least(0.0, 0.0, pts[:1], np.array([[-0.4, 0.1]]), np.array([0.25]), 0.2)
    np.testing.assert_allclose(fast[0], [-0.4, 0.1])



def test_the_check_keeps_to_its_previous_way_out_unless_it_fails() -> None:
    # a stopped robot, a mover 0.6 m behind coming on at 0.3 m/s: on its own the check drives ahead at 0.3 m/s;
    # told it chose (0.3 m/s, 0.87 rad/s) last cycle, a way out as good, it keeps that; backing into the mover
    # is no way out, and it is dropped
    mover, vel = np.array([[-0.6, 0.0]]), np.array([[0.3, 0.0]])
    assert check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S) == pytest.approx((0.3, 0.0))
    kept = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S, prefer=(0.3, 0.87))
    assert kept == pytest.approx((0.3, 0.87))
    dropped = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S, prefer=(-0.25, 0.0))
    assert dropped is not None and dropped[0] > 0.0


def test_the_way_out_keeps_to_the_speeds_the_safety_cap_allows() -> None:
    # a stopped robot, a mover's edge 0.9 m to its left and 0.2 m ahead, coming down at 0.3 m/s: free, the
    # check edges forwards and turns right; when the cap allows no forward speed (something just ahead, as
    # fig6's robot had) that would end as a stop in the mover's way, so the check backs off instead, clear of
    # the mover as the free choice is
    mover, vel = np.array([[0.2, 0.9]]), np.array([[0.0, -0.3]])
    free = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S)
    assert free is not None and free[0] > 0.0
    held = check_command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mover, vel, NONE, S, v_limits=(-0.25, 0.0))
    assert held is not None and -0.25 <= held[0] < 0.0
    cv, cw = np.array([0.0, held[0]]), np.array([0.0, held[1]])
    stay, chosen = rollout_penalty(0.0, 0.0, 0.0, 0.0, 0.0, cv, cw, mover, vel, NONE, S)[0]
    assert stay > 0.0
    assert chosen == 0.0


def test_a_receding_mover_is_also_checked_coming_back() -> None:
    # a point 0.8 m ahead leaving at 0.25 m/s, one 1 m to the left coming nearer: only the first gets a copy
    # going the other way
    pts = np.array([[0.8, 0.0], [0.0, 1.0]])
    vel = np.array([[0.25, 0.0], [0.0, -0.2]])
    out_pts, out_vel = with_reversals(0.0, 0.0, pts, vel)
    np.testing.assert_array_equal(out_pts, [[0.8, 0.0], [0.0, 1.0], [0.8, 0.0]])
    np.testing.assert_array_equal(out_vel, [[0.25, 0.0], [0.0, -0.2], [-0.25, 0.0]])
    # a robot driving at the leaving point is clear of it as it is, but not of it turning back
    cv, cw = np.array([0.3]), np.array([0.0])
    alone = rollout_penalty(0.0, 0.0, 0.0, 0.3, 0.0, cv, cw, pts[:1], vel[:1], NONE, S)[0][0]
    both = rollout_penalty(0.0, 0.0, 0.0, 0.3, 0.0, cv, cw, out_pts, out_vel, NONE, S)[0][0]
    assert alone == 0.0
    assert both > 0.0
