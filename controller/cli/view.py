"""The watching and keeping options of ``run``/``suite`` and the ``view``, ``animate`` and ``export-rrd``
commands over a recorded run (docs/emulator.md, "Live view and recordings")."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from pathlib import Path
from typing import Any

from controller.viz.recording import RecordingError, load_recording

__all__ = ["VIEW_COMMANDS", "add_view_commands", "add_watch_arguments", "run_view_command", "watch_options"]

VIEW_COMMANDS = ("view", "animate", "export-rrd")
EXIT_BAD_INPUT = 2


def _port(text: str) -> int:
    port = int(text)
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError("a port is 0..65535")
    return port


def add_watch_arguments(p: argparse.ArgumentParser) -> None:
    """``--view [PORT]``, ``--record`` and ``--format`` of ``run`` and ``suite``."""
    p.add_argument("--view", type=_port, nargs="?", const=0, default=None, metavar="PORT",
                   help="serve a live view on 127.0.0.1:PORT (a free port without PORT)")
    p.add_argument("--record", action="store_true",
                   help="keep the run's recording (recording.jsonl.gz) in the output folder")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure format (default png)")


def watch_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``RunOptions`` fields the watching arguments set."""
    return {"view_port": args.view, "record": args.record, "figure_format": args.format}


def add_view_commands(sub: Any) -> list[argparse.ArgumentParser]:
    v = sub.add_parser("view", help="replay a recorded run in the browser, with a time slider")
    v.add_argument("folder", type=Path, help="a run's output folder (with recording.jsonl.gz)")
    v.add_argument("--port", type=_port, default=0, help="port on 127.0.0.1 (default: a free one)")
    a = sub.add_parser("animate", help="write an animation (GIF or MP4) of a recorded run")
    a.add_argument("folder", type=Path)
    a.add_argument("--out", type=Path, default=None, help="FILE.gif or FILE.mp4 (default FOLDER/run.gif)")
    a.add_argument("--fps", type=int, default=10, help="frames per second of the animation (default 10)")
    a.add_argument("--pace", type=float, default=2.0, help="simulated seconds per animation second (default 2)")
    a.add_argument("--width", type=int, default=560, help="width in pixels (default 560)")
    a.add_argument("--no-sonar", action="store_true", help="leave the sonar rays out")
    e = sub.add_parser("export-rrd", help="export a recorded run to a Rerun .rrd file (extra: rerun)")
    e.add_argument("folder", type=Path)
    e.add_argument("--out", type=Path, default=None, help="FILE.rrd (default FOLDER/run.rrd)")
    return [v, a, e]


def run_view_command(args: argparse.Namespace) -> int:
    """Run ``view``, ``animate`` or ``export-rrd``; a one-line error and exit 2 for bad input."""
    try:
        rec = load_recording(args.folder)
        if args.command == "view":
            return asyncio.run(_serve(rec.lines, args.port))
        if args.command == "animate":
            from controller.viz.animate import AnimationError, animate

            out = args.out if args.out is not None else args.folder / "run.gif"
            try:
                animate(rec, out, fps=args.fps, pace=args.pace, width_px=args.width, sonar=not args.no_sonar)
            except AnimationError as e:
                print(f"error: {e}", file=sys.stderr)
                return EXIT_BAD_INPUT
            print(f"animation written to {out}", flush=True)
            return 0
        from controller.viz.rerun_export import RerunMissing, export_rrd

        out = args.out if args.out is not None else args.folder / "run.rrd"
        try:
            export_rrd(rec, out)
        except RerunMissing as e:
            print(f"error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f"Rerun recording written to {out}", flush=True)
        return 0
    except RecordingError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 0


async def _serve(lines: list[str], port: int) -> int:
    """The replay page until SIGINT or SIGTERM (exit 0); 2 when the port cannot be had."""
    from controller.viz.replay import serve_recording

    try:
        view = await serve_recording(lines, port)
    except OSError as e:
        print(f"error: cannot serve the view on port {port}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, stop.set)
    try:
        await stop.wait()
    finally:
        await view.close()
    return 0
