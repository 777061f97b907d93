"""The field's equations (paper eqs. 5-15) against values worked out by hand, and its properties."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.planner.config import PlannerConfig
from controller.planner.field import (
    angular_velocity,
    attractive_force,
    d_max,
    d_min,
    direction_floor,
    e_r,
    edge_distance,
    escape_force,
    field_control,
    field_force,
    heading_error,
    linear_velocity,
    obstacle_geometry,
    repulsive_directions,
    repulsive_magnitude,
    total_force,
)
from controller.planner.pso import CycleFitness
from numerics.angles import wrap_angles

A = np.array
FIELD = PlannerConfig().field_settings()  # the planner's defaults


def test_attractive_force_eqs_8_9() -> None:
    # goal (3, 4) from (0, 0): unit (0.6, 0.8); Q = 5 -> (3, 4); Q = 2 -> (1.2, 1.6)
    f = attractive_force(A([5.0, 2.0]), 0.0, 0.0, 3.0, 4.0)
    np.testing.assert_allclose(f, [[3.0, 4.0], [1.2, 1.6]])
    assert np.all(attractive_force(A([5.0]), 1.0, 1.0, 1.0, 1.0) == 0.0)


def test_e_r_eq_14_floor_and_clip() -> None:
    # 0.2 / (0.4 * 2) = 0.25; stopped robot: floor 0.1 / (0.4 * 2) = 0.125; 0.4 / (0.4 * 1) = 1 -> clip 0.95
    np.testing.assert_allclose(e_r(0.2, 0.4, A([2.0])), [0.25])
    np.testing.assert_allclose(e_r(0.0, 0.4, A([2.0]), v_floor=0.1), [0.125])
    np.testing.assert_allclose(e_r(-0.2, 0.4, A([2.0])), [0.25])  # |v_r|
    np.testing.assert_allclose(e_r(0.4, 0.4, A([1.0]), e_r_max=0.95), [0.95])


def test_d_max_eq_13_and_d_min_eq_12() -> None:
    # k_r = 2, E_r = 0.5, R_r = 0.25: ahead (cos 0 = 1): 2*0.5*0.25/(1-0.5) = 0.5; side: 0.25/1 = 0.25;
    # behind: 0.25/1.5 = 0.1667. D_min with k_dmin = 0.3: 0.15, 0.075, 0.05
    dm = d_max(A([2.0]), A([0.5]), 0.25, A([1.0, 0.0, -1.0]))
    np.testing.assert_allclose(dm, [[0.5, 0.25, 0.25 / 1.5]])
    np.testing.assert_allclose(d_min(A([0.3]), dm), [[0.15, 0.075, 0.05]])
    # floor: a stopped robot (E_r = 0) would get D_max = 0; floored at 0.25
    np.testing.assert_allclose(d_max(A([2.0]), A([0.0]), 0.25, A([1.0]), floor=0.25), [[0.25]])


def test_direction_floor_keeps_a_bubble_beside_and_behind() -> None:
    # side + (ahead - side) max(cos, 0): ahead 0.25, at 60° 0.45 - 0.2*0.5 = 0.35, beside and behind 0.45
    np.testing.assert_allclose(direction_floor(A([1.0, 0.5, 0.0, -1.0]), 0.25, 0.45), [0.25, 0.35, 0.45, 0.45])
    # eq. 13 behind a moving robot is short (0.1667 m here); the floor lifts it, the long lobe ahead is kept
    dm = d_max(A([2.0]), A([0.5]), 0.25, A([1.0, 0.0, -1.0]), floor=0.25, floor_side=0.45)
    np.testing.assert_allclose(dm, [[0.5, 0.45, 0.45]])


def test_repulsive_magnitude_eq_11_bands() -> None:
    # D_max = 1, D_min = 0.2, k_f = 10, F_max = 30:
    # D_j = 1.5 -> 0; 1.0 -> 0; 0.6 -> 10*(1-0.6)/0.8 = 5; 0.2 -> 10; 0.1 -> 30; -0.05 (inside robot) -> 30
    d_j = A([1.5, 1.0, 0.6, 0.2, 0.1, -0.05])
    dm = np.ones((1, 6))
    mag = repulsive_magnitude(d_j, dm, 0.2 * dm, A([10.0]), 30.0)
    np.testing.assert_allclose(mag, [[0.0, 0.0, 5.0, 10.0, 30.0, 30.0]])


def test_edge_distance_and_directions_eq_10() -> None:
    # robot at (1, 1), points (4, 5) (distance 5, unit away (-0.6, -0.8)) and (1, 0) (distance 1, unit (0, 1))
    units, centre = repulsive_directions(1.0, 1.0, A([[4.0, 5.0], [1.0, 0.0]]))
    np.testing.assert_allclose(units, [[-0.6, -0.8], [0.0, 1.0]])
    np.testing.assert_allclose(centre, [5.0, 1.0])
    np.testing.assert_allclose(edge_distance(centre, 0.25), [4.75, 0.75])


def test_bearing_eq_15() -> None:
    # heading 90° (facing +y); point straight ahead: θ = 0, cos 1; point at +x: θ = -90°, cos 0; behind: cos -1
    g = obstacle_geometry(0.0, 0.0, math.pi / 2, A([[0.0, 2.0], [2.0, 0.0], [0.0, -2.0]]), 0.25)
    np.testing.assert_allclose(g.cos_theta, [1.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(g.d_j, [1.75, 1.75, 1.75])


def test_total_force_eq_5() -> None:
    # F_att (1, 0) + 2*(0, 1) + 3*(-1, 0) = (-2, 2)
    f = total_force(A([[1.0, 0.0]]), A([[2.0, 3.0]]), A([[0.0, 1.0], [-1.0, 0.0]]))
    np.testing.assert_allclose(f, [[-2.0, 2.0]])


def test_angular_velocity_eq_6_wrap_and_clamp() -> None:
    # force at 10°, heading 0: 0.1745 / 0.08 = 2.18 rad/s -> clamp 1.745; force at 2°: 0.0349/0.08 = 0.436
    err = heading_error(A([[math.cos(0.0349), math.sin(0.0349)], [math.cos(0.1745), math.sin(0.1745)]]), 0.0)
    w = angular_velocity(err, 0.08, 1.745)
    np.testing.assert_allclose(w, [0.0349 / 0.08, 1.745], rtol=1e-6)
    # heading 170°, force at -170°: error wraps to +20°, not -340°
    e = heading_error(A([[math.cos(-170 * math.pi / 180), math.sin(-170 * math.pi / 180)]]), math.radians(170))
    np.testing.assert_allclose(e, [math.radians(20.0)])
    # straight behind wraps to +π (turn left)
    np.testing.assert_allclose(wrap_angles(-math.pi), math.pi)
    # braking cap: error 0.1 rad with 1.745 rad/s²: sqrt(2*1.745*0.1) = 0.5908 < 0.1/0.08 = 1.25
    np.testing.assert_allclose(angular_velocity(A([0.1]), 0.08, 1.745, 1.745), [math.sqrt(0.349)])
    assert heading_error(A([[0.0, 0.0]]), 1.0)[0] == 0.0


def test_linear_velocity_eq_7() -> None:
    # no repulsion -> 0.4; |F| = k_f -> 0.2; F_max = 30 with k_f = 10 -> 0.4/4 = 0.1
    np.testing.assert_allclose(linear_velocity(0.4, A([0.0, 10.0, 30.0]), A([10.0, 10.0, 10.0])), [0.4, 0.2, 0.1])


def test_escape_force_tangent() -> None:
    # goal +x, wall ahead: F_att (1, 0), F_rep (-3, 0) -> F_total (-2, 0) points away: escape active.
    # unit rep r = (-1, 0); side +1: t = (0, -1); direction t + 0.25 r = (-0.25, -1)
    f, side = escape_force(A([[1.0, 0.0]]), A([[-3.0, 0.0]]), 1.0)
    np.testing.assert_allclose(f, [[-0.25, -1.0]])
    assert side[0] == 1.0
    # not active when the total still points to the goal
    f, side = escape_force(A([[1.0, 0.0]]), A([[-0.5, 0.2]]), 0.0)
    np.testing.assert_allclose(f, [[0.5, 0.2]])
    assert side[0] == 0.0


def test_field_settings_validation() -> None:
    with pytest.raises(ValueError):
        dataclasses.replace(FIELD, e_r_max=1.0)
    with pytest.raises(ValueError):
        dataclasses.replace(FIELD, v_floor=-0.1)


def test_a_stopped_robot_without_v_floor_has_no_band() -> None:
    """v_floor 0 (the paper's eq. 14): a stopped robot has E_r = 0, D_max = D_min = 0; eq. 11 gives F_max for a
    point inside its disc and 0 elsewhere, in numpy and in the compiled kernel alike."""
    s = dataclasses.replace(FIELD, v_floor=0.0, d_max_floor=0.0, d_max_floor_side=0.0)
    pts = A([[0.2, 0.0], [1.0, 0.5]])
    g = obstacle_geometry(0.0, 0.0, 0.0, pts, s.r_r)
    f_tot, max_rep, _ = field_force(PARAMS, 0.0, 0.0, 0.0, (3.0, 0.0), g, s)
    assert max_rep[0] == s.f_max
    np.testing.assert_allclose(f_tot[0], [5.0 - 30.0, 0.0])
    fit = CycleFitness(0.0, 0.0, 0.0, 0.0, (3.0, 0.0), pts, s)
    assert float(fit(PARAMS)[0]) == pytest.approx(float(fit.reference(PARAMS)[0]))


SETTINGS = FIELD
PARAMS = A([[3.0, 1.5, 10.0, 5.0, 0.3]])


@settings(max_examples=60, deadline=None)
@given(
    bearing=st.floats(-math.pi, math.pi),
    dist=st.floats(0.3, 1.5),
    theta=st.floats(-math.pi, math.pi),
)
def test_repulsion_points_away_from_obstacle(bearing: float, dist: float, theta: float) -> None:
    pt = A([[dist * math.cos(bearing), dist * math.sin(bearing)]])
    g = obstacle_geometry(0.0, 0.0, theta, pt, 0.25)
    er = e_r(0.3, 0.4, A([1.5]), 0.1)
    dm = d_max(A([3.0]), er, 0.25, g.cos_theta, 0.25)
    mag = repulsive_magnitude(g.d_j, dm, d_min(A([0.3]), dm), A([10.0]), 30.0)
    f_rep = mag @ g.units
    # F_rep · (A - p) <= 0: never towards the obstacle
    assert float(f_rep[0] @ pt[0]) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(d_far=st.floats(0.35, 3.0), d_gap=st.floats(0.01, 1.0), theta=st.floats(-0.5, 0.5))
def test_speed_falls_as_obstacle_nears(d_far: float, d_gap: float, theta: float) -> None:
    def speed(d: float) -> float:
        pt = A([[d * math.cos(theta), d * math.sin(theta)]])
        g = obstacle_geometry(0.0, 0.0, 0.0, pt, 0.25)
        v, _, _, _ = field_control(PARAMS, 0.0, 0.0, 0.0, 0.3, (5.0, 0.0), g, SETTINGS)
        return float(v[0])

    d_near = max(d_far - d_gap, 0.26)
    assert speed(d_near) <= speed(d_far) + 1e-12


@settings(max_examples=60, deadline=None)
@given(gx=st.floats(-5, 5), gy=st.floats(-5, 5), theta=st.floats(-math.pi, math.pi))
def test_no_obstacles_heads_for_goal(gx: float, gy: float, theta: float) -> None:
    if math.hypot(gx, gy) < 0.1:
        return
    g = obstacle_geometry(0.0, 0.0, theta, np.zeros((0, 2)), 0.25)
    v, w, rep, _ = field_control(PARAMS, 0.0, 0.0, theta, 0.3, (gx, gy), g, SETTINGS)
    err = float(wrap_angles(math.atan2(gy, gx) - theta))
    assert rep[0] == 0.0
    # turns towards the goal (sign of the bearing), full speed scaled by the heading slowdown
    assert w[0] * err >= 0.0
    assert abs(float(w[0])) <= SETTINGS.w_max + 1e-12
    np.testing.assert_allclose(v[0], 0.4 * max(math.cos(err), 0.0), atol=1e-12)
