"""Moving obstacles: a shape carried along a waypoint path at a constant speed (a scenario's
``[[movers]]``, docs/scenarios.md).

A mover's position is a pure function of simulated time, so it is deterministic, costs nothing to query
at any t and never depends on the step size:

* before ``start_delay_s`` it waits at the first waypoint;
* ``once``: it travels the polyline once and stays at the last waypoint;
* ``loop``: it travels the polyline and back to the first waypoint along the closing leg, forever;
* ``pingpong``: there and back along the same polyline, forever.

A speed of 0 keeps it at its first waypoint. The shape is given around the mover's reference point (the
current path position): a circle or box is centred on it, a polygon's points are offsets from it. Movers
do not rotate and do not react to robots (the world resolves that, see ``emulator.world``).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from emulator.geometry import Shape, translate_shape

__all__ = ["MODES", "Mover", "MoverSet"]

MODES = ("pingpong", "loop", "once")
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Mover:
    """A moving obstacle. ``shape`` is placed around the origin; ``position(t)`` moves it."""

    name: str
    shape: Shape
    path: tuple[tuple[float, float], ...]
    speed: float
    mode: str = "pingpong"
    start_delay_s: float = 0.0

    def __post_init__(self) -> None:
        if len(self.path) < 2:
            raise ValueError("a mover path needs at least 2 points")
        if self.speed < 0.0:
            raise ValueError("mover speed must be >= 0")
        if self.mode not in MODES:
            raise ValueError(f"mover mode must be one of {', '.join(MODES)}")
        if self.start_delay_s < 0.0:
            raise ValueError("start_delay_s must be >= 0")

    def _route(self) -> FloatArray:
        pts = np.array(self.path, dtype=np.float64)
        if self.mode == "loop":
            pts = np.vstack([pts, pts[:1]])
        elif self.mode == "pingpong":
            pts = np.vstack([pts, pts[-2::-1]])
        return pts

    def position(self, t: float) -> tuple[float, float]:
        """Where the mover's reference point is at simulated time ``t`` (s)."""
        x, y = self.positions(np.array([t], dtype=np.float64))
        return float(x[0]), float(y[0])

    def positions(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Vectorized :meth:`position` over an array of times."""
        pts = self._route()
        seg = np.hypot(*(pts[1:] - pts[:-1]).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = float(cum[-1])
        s = np.maximum(np.asarray(t, dtype=np.float64) - self.start_delay_s, 0.0) * self.speed
        if total <= 0.0:
            s = np.zeros_like(s)
        elif self.mode == "once":
            s = np.minimum(s, total)
        else:
            s = np.mod(s, total)
        x = np.interp(s, cum, pts[:, 0])
        y = np.interp(s, cum, pts[:, 1])
        return x, y

    def shape_at(self, t: float) -> Shape:
        """The shape in world coordinates at time ``t`` (for plotting and checks)."""
        x, y = self.position(t)
        return translate_shape(self.shape, x, y)


class MoverSet:
    """All movers of a world with their routes precomputed: cheap scalar evaluation every physics step."""

    def __init__(self, movers: Sequence[Mover]) -> None:
        self.movers = tuple(movers)
        self._routes: list[tuple[list[float], list[float], list[float], float]] = []
        for m in self.movers:
            pts = m._route()
            seg = np.hypot(*(pts[1:] - pts[:-1]).T)
            cum = [0.0, *np.cumsum(seg).tolist()]
            self._routes.append((cum, pts[:, 0].tolist(), pts[:, 1].tolist(), cum[-1]))

    def __len__(self) -> int:
        return len(self.movers)

    def positions(self, t: float) -> FloatArray:
        """(n, 2) reference-point positions of all movers at time ``t``, same values as Mover.position."""
        out = np.zeros((len(self.movers), 2))
        for k, (m, (cum, xs, ys, total)) in enumerate(zip(self.movers, self._routes, strict=True)):
            s = max(t - m.start_delay_s, 0.0) * m.speed
            if total <= 0.0:
                s = 0.0
            elif m.mode == "once":
                s = min(s, total)
            else:
                s = s % total
            j = min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)
            span = cum[j + 1] - cum[j]
            u = (s - cum[j]) / span if span > 0.0 else 0.0
            out[k, 0] = xs[j] + u * (xs[j + 1] - xs[j])
            out[k, 1] = ys[j] + u * (ys[j + 1] - ys[j])
        return out

    @property
    def max_speed(self) -> float:
        return max((m.speed for m in self.movers), default=0.0)
