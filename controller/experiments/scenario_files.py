"""Which scenario files a command runs: files as given, folders as their ``*.toml``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = ["ScenarioFilesError", "scenario_files", "scenario_folder"]


class ScenarioFilesError(ValueError):
    """A scenario file or folder that does not exist, or nothing to run (nothing was run)."""


def scenario_files(items: Sequence[Path]) -> tuple[Path, ...]:
    """Scenario files as given, folders as their ``*.toml`` (sorted, not recursive); ScenarioFilesError names a
    path that is neither, or says there is nothing to run."""
    out: list[Path] = []
    for p in items:
        if p.is_dir():
            out += sorted(p.glob("*.toml"))
        elif p.is_file():
            out.append(p)
        else:
            raise ScenarioFilesError(f"{p}: no such scenario file or folder")
    if not out:
        raise ScenarioFilesError(f"{', '.join(str(p) for p in items)}: no scenario file (*.toml)")
    return tuple(out)


def scenario_folder(folder: Path) -> tuple[Path, ...]:
    """The ``*.toml`` files of one folder (``suite``'s argument): ScenarioFilesError when it is not a folder or
    holds none."""
    if not folder.exists():
        raise ScenarioFilesError(f"{folder}: no such folder")
    if not folder.is_dir():
        raise ScenarioFilesError(f"{folder}: not a folder (suite runs every *.toml of a folder; run takes one file)")
    return scenario_files([folder])
