"""``controller view``: a recorded run replayed in the browser, on the live view's own page (``emulator.view``)."""

from __future__ import annotations

from emulator.view.http import ViewServer, view_url

__all__ = ["serve_recording"]


async def serve_recording(lines: list[str], port: int) -> ViewServer:
    """The live view's page replaying a recording (its JSON lines) on 127.0.0.1:``port``; prints
    ``view on http://127.0.0.1:<port>/``."""
    view = ViewServer(recording=lines)
    got = await view.start(port)
    print(f"view on {view_url(got)}", flush=True)
    return view
