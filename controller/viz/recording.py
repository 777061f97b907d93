"""A run's recording: what the live view shows, kept in the output folder as ``recording.jsonl.gz``.

Gzipped JSON lines: the first line is the scene, every further line a frame, every 0.1 s of simulated time
(the schema is ``emulator.view.scene``'s, described in docs/emulator.md "Live view and recordings"). It is read
back by ``controller view`` (the same page, with a time slider), ``controller animate`` and
``controller export-rrd``; plain ``zcat`` and ``jq`` read it too.
"""

from __future__ import annotations

import gzip
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["RECORDING_NAME", "Recording", "RecordingError", "load_recording", "write_recording"]

RECORDING_NAME = "recording.jsonl.gz"


class RecordingError(Exception):
    """No readable recording where one was asked for (the message says where and why)."""


@dataclass(frozen=True, slots=True)
class Recording:
    scene: dict[str, Any]
    frames: list[dict[str, Any]]
    lines: list[str]  # the file's lines as they are (the replay page gets them unchanged)


def write_recording(out: Path, items: list[dict[str, Any]]) -> Path:
    """Write the scene and frames ``items`` (scene first) to ``out/recording.jsonl.gz``."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / RECORDING_NAME
    with gzip.open(path, "wt", encoding="utf-8", compresslevel=6) as f:
        for item in items:
            f.write(json.dumps(item, separators=(",", ":")) + "\n")
    return path


def load_recording(where: Path) -> Recording:
    """The recording in folder ``where`` (or the file itself); RecordingError when it is missing or broken."""
    path = where / RECORDING_NAME if where.is_dir() else where
    if not path.exists():
        raise RecordingError(f"{path}: no recording (run with --record to keep one)")
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            lines = [ln.rstrip("\n") for ln in f if ln.strip()]
        items = [json.loads(ln) for ln in lines]
    except (OSError, EOFError, ValueError, UnicodeDecodeError) as e:
        raise RecordingError(f"{path}: not a readable recording ({e})") from e
    if not items or not isinstance(items[0], dict) or items[0].get("type") != "scene":
        raise RecordingError(f"{path}: not a recording (its first line is not a scene)")
    frames = [x for x in items[1:] if isinstance(x, dict) and x.get("type") == "frame"]
    if not frames:
        raise RecordingError(f"{path}: the recording has no frames")
    return Recording(items[0], frames, lines)
