"""``wrap_angles``: angles wrapped to (-π, π], elementwise, for the emulator's kinematics and the planner's field.

It computes π − ((π − a) mod 2π) with Python's ``%`` (numpy's ``np.mod`` on arrays, the same fmod-then-adjust
on floats), so a float and an array element give the same bits. Angles already in range come back rounded to
π's ulp grid. ``arcos.units.wrap_angle`` is the protocol's scalar conversion, exact (IEEE remainder); the two
differ in the last bit for most angles, which is why each keeps its own arithmetic: a run's every figure
depends on the bits of the one it uses.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["wrap_angles"]

A = TypeVar("A", float, NDArray[np.float64])
_TWO_PI = 2.0 * math.pi


def wrap_angles(a: A) -> A:
    """``a`` (a float or a float64 array) wrapped to (-π, π]."""
    return math.pi - (math.pi - a) % _TWO_PI
