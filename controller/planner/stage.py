"""The planner's stage in one cycle, named for the live view and the recording."""

from __future__ import annotations

from collections.abc import Callable

from controller.planner import PlannerOutput

__all__ = ["stage_of", "stage_writer"]


def stage_of(out: PlannerOutput) -> str:
    """``reached``, ``evasion`` (the evasive move or the mover check replaced the field's command),
    ``recovery`` (the stall recovery weighed the fitness), ``capped`` (the safety cap or the goal approach
    lowered v) or ``field`` (the potential field's own command, eqs. 5-17), first that applies."""
    if out.reached:
        return "reached"
    if out.evading:
        return "evasion"
    if out.recovering:
        return "recovery"
    if out.limited:
        return "capped"
    return "field"


def stage_writer(stages: list[str | None], i: int) -> Callable[[float, PlannerOutput], None]:
    """A ``ControlLoop.on_cycle`` callback that keeps robot i's stage in ``stages[i]``."""

    def write(_now: float, out: PlannerOutput) -> None:
        stages[i] = stage_of(out)

    return write
