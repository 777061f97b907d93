"""Coverage-guided fuzzing (atheris / libFuzzer) of the framer, the command decoder and the robot session.

``python bench/fuzz_atheris.py --seconds 60`` runs libFuzzer in a child process for that long on one input
function: the bytes are fed to a fresh ``Framer``, every frame body to ``decode_command`` (which may only raise
``ArcosError`` and must round-trip), and the same bytes, in chunks chosen by the input, to a ``RobotSession``
whose handshake is done first, interleaved with SIP ticks. Any other exception, a framer holding more than one
maximal frame, or a session that no longer obeys a VEL after the garbage is a crash (libFuzzer saves the input
as ``crash-*``). Not part of ``make test``: needs ``pip install atheris``.

The last output line is a JSON object: executions, coverage edges and features, crashes, seconds.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# run as ``python bench/fuzz_atheris.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

MAX_FRAME = 258


def _seeds() -> list[bytes]:
    from arcos.commands import CommandPacket
    from arcos.constants import Command

    return [
        b"WMS2\r" + CommandPacket(0).encode() + CommandPacket(1).encode() + CommandPacket(2).encode(),
        CommandPacket.build(Command.VEL, -200).encode() + CommandPacket.build(Command.SIM_MESSAGE, "Hello").encode(),
        CommandPacket.sim_set_pose(1000, -500, 90).encode() + CommandPacket.build(Command.SIM_STAT, 2).encode(),
        b"\xfa\xfb\x00\xfa\xfb\xff" + bytes(40),
    ]


def child(corpus: Path, seconds: int) -> None:
    import atheris

    with atheris.instrument_imports():
        from arcos.commands import CommandPacket, decode_command
        from arcos.constants import Command
        from arcos.errors import ArcosError
        from arcos.framing import Framer
        from emulator.session import RobotSession
        from emulator.world import World

    world = World.empty(1)
    vel = CommandPacket.build(Command.VEL, 123).encode()
    hello = b"".join(CommandPacket(k).encode() for k in range(3)) + CommandPacket.build(Command.OPEN, 1).encode() \
        + CommandPacket.build(Command.ENABLE, 1).encode()

    def one_input(data: bytes) -> None:
        f = Framer()
        for body in f.feed(data):
            try:
                cmd = decode_command(body)
            except ArcosError:
                continue
            assert cmd.body() == body, (body, cmd)
        assert f.pending < MAX_FRAME
        s = RobotSession(world, 0)
        s.connection_made()
        s.data_received(hello)
        step = 1 + (data[0] % 16 if data else 0)
        for k in range(0, len(data), step):
            s.data_received(data[k : k + step])
            assert s.framer.pending < MAX_FRAME
            if k % (3 * step) == 0:
                s.tick(None)
            if s.closed:
                return
        s.framer.reset()  # ARIA's 100 ms inter-byte timeout: a partial frame at the end is given up
        s.data_received(CommandPacket.build(Command.OPEN, 1).encode() + CommandPacket.build(Command.ENABLE, 1).encode()
                        + CommandPacket.build(Command.STOP).encode())
        if not world.drive.estopped[0]:
            s.data_received(vel)
            assert abs(world.drive.v_cmd[0] - 0.123) < 1e-9, "VEL not obeyed after garbage"
        s.connection_lost()
        world.drive.reset(0, 0.0, 0.0, 0.0)

    atheris.Setup([sys.argv[0], str(corpus), f"-max_total_time={seconds}", "-print_final_stats=1",
                   "-max_len=4096"], one_input)
    atheris.Fuzz()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds", type=int, default=60)
    p.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child is not None:
        child(args.child, args.seconds)
        return 0
    try:
        import atheris  # noqa: F401
    except ImportError:
        print(json.dumps({"error": "atheris is not installed"}))
        return 2
    with tempfile.TemporaryDirectory(prefix="dcf2-fuzz-") as tmp:
        corpus = Path(tmp)
        for k, seed in enumerate(_seeds()):
            (corpus / f"seed{k}").write_bytes(seed)
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, __file__, "--child", str(corpus), "--seconds", str(args.seconds)],
                              capture_output=True, text=True, cwd=tmp, check=False)
        elapsed = time.monotonic() - t0
        crashes = sorted(q.name for q in Path(tmp).glob("crash-*"))
        corpus_size = len(list(corpus.iterdir()))
    err = proc.stderr
    sys.stderr.write(err[-3000:])
    rss = re.findall(r"stat::peak_rss_mb:\s*(\d+)", err)
    execs = re.findall(r"stat::number_of_executed_units:\s*(\d+)", err)
    done = re.findall(r"#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+)", err)  # the last status line (DONE)
    figures = {
        "seconds": round(elapsed, 1),
        "executions": int(execs[-1]) if execs else (int(done[-1][0]) if done else 0),
        "coverage_edges": int(done[-1][1]) if done else 0,
        "features": int(done[-1][2]) if done else 0,
        "corpus": corpus_size,
        "crashes": len(crashes),
        "peak_rss_mb": int(rss[-1]) if rss else 0,
        "exit_status": proc.returncode,
    }
    print(json.dumps(figures))
    return 0 if proc.returncode == 0 and not crashes else 1


if __name__ == "__main__":
    sys.exit(main())
