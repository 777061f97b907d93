"""The stall recovery (not in the paper; docs/planner.md, "Stall recovery").

In metres, eq. 18's φ2 · Σ 1/d outweighs φ1 · Path near a gap: between two obstacles 0.8 m apart the swarm
keeps the robot out for good (paper-fig4b's r2). After ``stall_s`` s in which the robot has not come
``progress`` m nearer its goal, eqs. 16-18 are computed with lengths in units of ``unit`` m (Path weighs
1 / unit² more against Σ Dist_j: 11 times for 0.3) until it has, in the cycles in which nothing is seen
moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RecoverySettings", "StallDetector"]


@dataclass(frozen=True, slots=True)
class RecoverySettings:
    """The stall detector and the recovery's weighing."""

    stall_s: float = 15.0  # s without ``progress`` towards the goal that starts the recovery (0: off)
    progress: float = 0.3  # m, progress towards the goal that counts (and ends a recovery)
    unit: float = 0.3  # m, the length unit of eqs. 16-18 during a recovery

    def __post_init__(self) -> None:
        if self.stall_s < 0.0:
            raise ValueError(f"stall_s must be >= 0 (0: no stall recovery), got {self.stall_s}")
        if not (self.progress > 0.0 and self.unit > 0.0):
            raise ValueError("progress and unit must be positive")


class StallDetector:
    """No ``progress`` m towards the goal for ``stall_s`` s: ``recovering`` until that progress is made."""

    __slots__ = ("_mark", "_since", "cycle", "settings")

    def __init__(self, settings: RecoverySettings, cycle: float) -> None:
        self.settings = settings
        self.cycle = cycle
        self._mark = math.inf  # goal distance at the last progress
        self._since = 0.0  # s since then

    @property
    def recovering(self) -> bool:
        return self.settings.stall_s > 0.0 and self._since >= self.settings.stall_s

    def reset(self) -> None:
        self._mark = math.inf
        self._since = 0.0

    def update(self, d_goal: float) -> None:
        """One cycle at goal distance ``d_goal`` (m)."""
        if self.settings.stall_s <= 0.0:
            return
        if d_goal <= self._mark - self.settings.progress:
            self._mark = d_goal
            self._since = 0.0
        else:
            self._since += self.cycle
