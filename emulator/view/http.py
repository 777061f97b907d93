"""The view's web server (aiohttp): the page, its script, and either a live WebSocket or a recording.

aiohttp serves the static page and the WebSocket from one asyncio server on the emulator's own event loop,
so a frame costs no thread hand-over and no copy beyond its one JSON encoding. Routes:

* ``/`` and ``/view.js``: the page (plain canvas and JavaScript shipped in this package, no build step and
  no fetch from outside);
* ``/mode``: ``{"mode": "live"}`` or ``{"mode": "replay"}``;
* ``/ws`` (live): the scene, the trails so far, then frames as the hub publishes them (``emulator.view.hub``);
* ``/recording`` (replay): the recording as JSON lines, the scene first (docs/emulator.md).

It binds to 127.0.0.1 only.
"""

from __future__ import annotations

import asyncio
import contextlib
import weakref
from importlib import resources
from typing import Any

from aiohttp import WSMsgType, web

from emulator.view.hub import Viewer, ViewHub

__all__ = ["ViewServer", "view_url"]

HOST = "127.0.0.1"
CLOSE_WAIT_S = 1.0  # wall seconds a browser gets to acknowledge the close, and handlers to finish
_STATIC = {"/": ("index.html", "text/html"), "/view.js": ("view.js", "text/javascript")}


def view_url(port: int) -> str:
    return f"http://{HOST}:{port}/"


def _static(name: str) -> bytes:
    return resources.files("emulator.view").joinpath("static", name).read_bytes()


class ViewServer:
    """Serves the page for a live ``hub`` or for ``recording`` (a list of JSON lines); ``start`` returns the
    port (``port=0`` picks a free one), ``close`` ends every connection."""

    def __init__(self, hub: ViewHub | None = None, recording: list[str] | None = None) -> None:
        if (hub is None) == (recording is None):
            raise ValueError("a view serves either a live hub or a recording")
        self.hub = hub
        self.recording = recording
        self._sockets: weakref.WeakSet[web.WebSocketResponse] = weakref.WeakSet()
        self._runner: web.AppRunner | None = None
        self.port = 0

    def _app(self) -> web.Application:
        app = web.Application()
        for path, (name, ctype) in _STATIC.items():
            body = _static(name)

            async def page(_req: web.Request, body: bytes = body, ctype: str = ctype) -> web.Response:
                return web.Response(body=body, content_type=ctype, headers={"Cache-Control": "no-store"})

            app.router.add_get(path, page)
        app.router.add_get("/mode", self._mode)
        app.router.add_get("/ws", self._ws)
        app.router.add_get("/recording", self._recording)
        return app

    async def start(self, port: int = 0) -> int:
        self._runner = web.AppRunner(self._app(), handle_signals=False, access_log=None,
                                     shutdown_timeout=CLOSE_WAIT_S)
        await self._runner.setup()
        site = web.TCPSite(self._runner, HOST, port)
        await site.start()
        addr: Any = self._runner.addresses[0]
        self.port = int(addr[1])
        return self.port

    async def close(self) -> None:
        """End every viewer's sender, close the sockets (a stalled browser gets ``CLOSE_WAIT_S``), stop."""
        if self.hub is not None:
            for v in list(self.hub.viewers):
                v.close()
        for ws in list(self._sockets):
            with contextlib.suppress(Exception):
                await asyncio.wait_for(ws.close(), CLOSE_WAIT_S)
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def _mode(self, _req: web.Request) -> web.Response:
        return web.json_response({"mode": "live" if self.hub is not None else "replay"})

    async def _recording(self, _req: web.Request) -> web.Response:
        if self.recording is None:
            raise web.HTTPNotFound(text="no recording: this view is live")
        return web.Response(text="\n".join(self.recording) + "\n", content_type="application/x-ndjson")

    async def _ws(self, req: web.Request) -> web.WebSocketResponse:
        if self.hub is None:
            raise web.HTTPNotFound(text="no live world: this view replays a recording")
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(req)
        self._sockets.add(ws)
        viewer = self.hub.join()
        reader = asyncio.create_task(_read_until_closed(ws, viewer))
        try:
            for text in viewer.hello:
                await ws.send_str(text)
            while (frame := await viewer.next()) is not None and not ws.closed:
                await ws.send_str(frame)
                viewer.sent += 1
        except (ConnectionError, RuntimeError):
            pass  # the browser went away
        finally:
            self.hub.leave(viewer)
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader
        return ws


async def _read_until_closed(ws: web.WebSocketResponse, viewer: Viewer) -> None:
    """Reads (and ignores) what the page sends, so that a browser that closes is seen at once."""
    try:
        async for msg in ws:
            if msg.type in (WSMsgType.CLOSE, WSMsgType.ERROR):
                break
    finally:
        viewer.close()
