"""A run's trajectory as plain records: a row per robot or mover every recorded step, and its contacts (what the
figures draw and ``trajectories.csv`` holds)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ContactMark", "TrajectoryRow"]


@dataclass(frozen=True, slots=True)
class TrajectoryRow:
    t_s: float
    robot: str  # a robot's or a mover's name
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    w_radps: float


@dataclass(frozen=True, slots=True)
class ContactMark:
    """A contact as the emulator counted it, with the robot's true position when it began."""

    t_s: float
    robot: str
    other: str
    x_m: float
    y_m: float
