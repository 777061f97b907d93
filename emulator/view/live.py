"""Attach a live view to a running ``EmulatorServer``: the hub on its world loop's hooks and the page's server."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from emulator.server import EmulatorServer
from emulator.view.http import ViewServer, view_url
from emulator.view.hub import ViewHub
from emulator.view.scene import scene_of

__all__ = ["attach_hub", "start_view"]


def attach_hub(server: EmulatorServer, *, name: str = "", time_limit_s: float | None = None,
               goal_tolerance_m: float | None = None,
               record: Callable[[dict[str, Any]], None] | None = None) -> ViewHub:
    """A hub fed by ``server``'s world loop (after every step and every SIP round)."""
    world = server.world
    hub = ViewHub(world, scene_of(world, name=name, time_limit_s=time_limit_s, goal_tolerance_m=goal_tolerance_m),
                  record=record)
    server.on_step.append(hub.on_step)
    server.on_sonar.append(hub.on_sonar)
    return hub


async def start_view(hub: ViewHub, port: int) -> ViewServer:
    """Serve ``hub`` on 127.0.0.1:``port`` (0: a free port) and print ``view on http://127.0.0.1:<port>/``."""
    view = ViewServer(hub=hub)
    got = await view.start(port)
    print(f"view on {view_url(got)}", flush=True)
    return view
