"""Viewers of an emulator's live view, in their own process (so that reading frames does not disturb the SIP
timing measured in the benchmark's process): ``python bench/view_watchers.py URL N``. The first viewer reads
every frame, as a browser that keeps up; the others read nothing after connecting, as a stalled or hidden
tab whose socket fills up. Prints ``ready`` once all are connected; on SIGTERM, prints one JSON line with the
frames the reading viewer got."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
import time

import aiohttp


async def watch(url: str, n: int) -> dict[str, float]:
    frames = 0

    async def read(ws: aiohttp.ClientWebSocketResponse) -> None:
        nonlocal frames
        async for msg in ws:
            if msg.type == aiohttp.WSMsgType.TEXT and msg.data.startswith('{"type": "frame"'):
                frames += 1

    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    async with aiohttp.ClientSession() as session:
        sockets = [await session.ws_connect(url + "ws") for _ in range(n)]
        task = asyncio.create_task(read(sockets[0]))
        print("ready", flush=True)
        t0 = time.monotonic()
        await stop.wait()
        seconds = time.monotonic() - t0
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        for ws in sockets:
            await ws.close()
    return {"frames": frames, "seconds": round(seconds, 3)}


def main() -> int:
    print(json.dumps(asyncio.run(watch(sys.argv[1], int(sys.argv[2])))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
