"""``drive -v``'s progress line, once a clock second (stderr)."""

from __future__ import annotations

import sys
from typing import TextIO

from controller.planner import PlannerOutput
from controller.planner.stage import stage_of

__all__ = ["DriveProgress"]


class DriveProgress:
    """A ``ControlLoop.on_cycle`` callback printing the distance to the goal, the commanded speed and turn
    rate and the planner's stage at most once per ``every_s`` of the loop's clock."""

    def __init__(self, out: TextIO | None = None, every_s: float = 1.0) -> None:
        self.out = out if out is not None else sys.stderr
        self.every_s = every_s
        self._start: float | None = None
        self._next = 0.0

    def __call__(self, now: float, o: PlannerOutput) -> None:
        if self._start is None:
            self._start = now
        if now + 1e-9 < self._next and not o.reached:
            return
        self._next = now + self.every_s
        self.out.write(f"t = {now - self._start:6.1f} s  to goal {o.goal_distance:6.2f} m  v {o.v:+.2f} m/s  "
                       f"w {o.w:+.2f} rad/s  {stage_of(o)}\n")
        self.out.flush()
