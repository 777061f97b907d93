"""The suite's progress bar on stderr, one line rewritten in place."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """``[#####.....] 5/10 name  1.2 min`` on one stderr line, rewritten in place."""

    WIDTH = 28

    def __init__(self, total: int, out: TextIO | None = None) -> None:
        self.total = max(total, 1)
        self.out = out if out is not None else sys.stderr
        self.t0 = time.monotonic()
        self.done = 0

    def show(self, label: str) -> None:
        filled = round(self.WIDTH * self.done / self.total)
        mins = (time.monotonic() - self.t0) / 60.0
        self.out.write(f"\r[{'#' * filled}{'.' * (self.WIDTH - filled)}] {self.done}/{self.total} {label[:40]:<40} "
                       f"{mins:4.1f} min")
        self.out.flush()

    def advance(self, label: str) -> None:
        self.done += 1
        self.show(label)
        if self.done >= self.total:
            self.out.write("\n")
            self.out.flush()
