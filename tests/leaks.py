"""The asyncio half of the leak guard: an autouse fixture that fails a test leaving tasks running.

Import ``no_leaked_tasks`` into a test module that runs asyncio code (the thread half is in conftest.py and
applies to every test).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest


def leftover_tasks() -> list[str]:
    me = asyncio.current_task()
    return [t.get_name() for t in asyncio.all_tasks() if t is not me and not t.done()]


async def assert_no_tasks_left() -> None:
    for _ in range(50):
        if not leftover_tasks():
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"tasks left running: {leftover_tasks()}")


@pytest.fixture(autouse=True)
async def no_leaked_tasks() -> AsyncIterator[None]:
    yield
    await assert_no_tasks_left()
