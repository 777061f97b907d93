"""Loading the recorded ARCOS conversations of tests/data/vectors."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True, slots=True)
class Frame:
    t: float
    direction: str  # "c2r" or "r2c"
    data: bytes

    @property
    def body(self) -> bytes:
        return self.data[3:-2]


def load(path: Path) -> list[Frame]:
    frames = []
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            frames.append(Frame(float(r["t"]), r["dir"], bytes.fromhex(r["hex"])))
    return frames
