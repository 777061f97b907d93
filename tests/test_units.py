"""Units (ARIA's params/<subtype>.p factors): subtype-driven conversions and ARIA's 15-bit unwrapping."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from arcos.errors import ArcosError
from arcos.params import P3DX, P3DX_SH, RobotParams, params_for
from arcos.units import Units, UnwrappedPose, unwrap_pose, wrap_angle


class _Unwrapper:
    """``unwrap_pose`` folded over the SIPs fed to ``update``."""

    def __init__(self, params: RobotParams) -> None:
        self.params, self.pose = params, UnwrappedPose()

    def update(self, x_raw: int, y_raw: int) -> tuple[float, float]:
        self.pose = unwrap_pose(self.pose, x_raw, y_raw, self.params)
        return self.pose.x, self.pose.y


def test_subtype_picks_distconv() -> None:
    assert params_for("P3DX").dist_conv == 0.485
    assert params_for("p3dx-sh").dist_conv == 1.0
    with pytest.raises(ArcosError, match="unknown robot subtype"):
        params_for("nosuchbot")


def test_sip_example_in_si() -> None:
    # The worked SIP example (tests/test_golden.py): raw x 2061 at 0.485 mm/unit is 999.6 mm; th 1023 units
    # is 89.91 deg.
    u = _Unwrapper(P3DX)
    x, y = u.update(2061, 0xFE64)
    assert x == pytest.approx(2061 * 0.485 / 1000)
    assert y == pytest.approx(-412 * 0.485 / 1000)  # 0xFE64 & 0x7FFF = 0x7E64 -> -412 as signed 15-bit
    units = Units(P3DX)
    assert math.degrees(units.heading_rad(1023)) == pytest.approx(89.912, abs=1e-3)
    assert units.wheel_mps(100) == pytest.approx(0.1)
    assert units.rotvel_radps(-150) == pytest.approx(math.radians(-15.0))
    assert units.range_m(1234) == pytest.approx(1.234)


def test_unwrap_across_the_15_bit_boundary() -> None:
    u = _Unwrapper(P3DX_SH)
    u.update(0x7FF0, 0)
    x, _ = u.update(0x0010, 0)  # +32 units across the wrap
    assert x == pytest.approx((0x7FF0 - 0x8000 + 0x20) / 1000)


@given(st.lists(st.integers(-4000, 4000), min_size=1, max_size=50), st.integers(0, 0x7FFF))
def test_unwrapped_pose_tracks_true_counter(deltas: list[int], start: int) -> None:
    u = _Unwrapper(P3DX_SH)
    true = start - 0x8000 if start >= 0x4000 else start
    u.update(start, 0)
    for d in deltas:
        true += d
        x, _ = u.update(true & 0xFFFF, 0)
        assert x == pytest.approx(true / 1000.0)


def test_emulator_side_inverse_conversions() -> None:
    units = Units(P3DX)
    assert units.position_raw(1.0) == 2062  # round(1000 / 0.485)
    assert units.position_raw(-0.2) == 0xFE64  # the worked SIP example: -200 mm
    left, right = units.wheels_raw(0.2, math.radians(10))
    assert (left + right) / 2 == pytest.approx(200, abs=1)
    assert units.rotvel_from_wheels(left, right) == pytest.approx(math.radians(10), rel=0.02)
    assert units.heading_raw(math.pi / 2) == 1024


def test_wrap_angle_range() -> None:
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
