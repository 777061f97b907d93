"""Shared fixtures: where the golden data lives (``tests/data``), a guard against leaked threads, and the
emulator's compiled kernels loaded once per session."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"  # recorded conversations and their map (data/vectors/README.md)


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session", autouse=True)
def emulator_kernels() -> None:
    """Compile the emulator's kernels, or load them from numba's cache, before the first test: with an empty
    cache that takes seconds, which would otherwise count against the start-up timeouts of the tests that run
    an emulator in another process (those then load the cache)."""
    from emulator.kernels import warm_up

    warm_up()


@pytest.fixture(autouse=True)
def no_leaked_threads() -> Iterator[None]:
    """Fail a test that leaves a non-daemon or helper thread running (pymodbus-style guard)."""
    before = set(threading.enumerate())
    yield
    for _ in range(50):
        leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not leaked:
            return
        threading.Event().wait(0.02)
    pytest.fail(f"test left threads running: {[t.name for t in leaked]}")
