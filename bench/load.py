"""Load: 64 robots, each with its own connected client sending VEL + RVEL every 40 ms, at speed 1.

``python bench/load.py [--robots 64] [--seconds 60] [--emulator inprocess|subprocess]``

* ``inprocess``: the emulator (``EmulatorServer`` on ``World.empty(n)``) and the n clients
  (``arcos.client.connect_tcp``) share one process and one event loop;
* ``subprocess``: the emulator runs in its own process (this file with ``--serve``: the same server as
  ``python -m emulator --port 0 --robots n``, plus a JSON dump of its counters when it is told to stop) and the
  clients stay here.

Figures: each client's SIP inter-arrival times (wall clock) against the nominal 100 ms (p50 / p99 / max of
|period - 100 ms|), lost connections, commands sent (``commands_sent`` + keep-alive PULSEs) against the commands
the emulator counted (``SessionStats.commands``) over the driving phase, SIPs the emulator dropped for slow
readers, world steps it ran late, and the emulator's RSS at the start of the driving phase, every 10 s and at the
end, and the lag of a bare 10 ms sleep in the clients' event loop (what the machine itself allows: on a shared
virtual machine the whole process is sometimes not scheduled for tens of ms). Target: p99 within 10 ms, no lost
connection, no dropped command, memory flat. The last output line is one JSON object.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import re
import resource
import signal
import sys
import time
from pathlib import Path

# run as ``python bench/load.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import numpy as np

from arcos.client import RobotClient, connect_tcp
from emulator.server import EmulatorServer, ServerConfig
from emulator.world import World

PERIOD = 0.040  # s, the clients' command period
SIP_S = 0.100  # s, nominal SIP period
_PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb(pid: int | None = None) -> float:
    """Resident set size in MiB, from /proc/<pid>/statm."""
    path = f"/proc/{pid or 'self'}/statm"
    with open(path) as f:
        return int(f.read().split()[1]) * _PAGE / 2**20


def server_counters(srv: EmulatorServer) -> dict[str, object]:
    return {
        "commands": [p.session.stats.commands for p in srv.ports],
        "bad_commands": sum(p.session.stats.bad_commands for p in srv.ports),
        "dropped_sips": sum(p.stats.dropped_sips for p in srv.ports),
        "sips_sent": sum(p.session.stats.sips_sent for p in srv.ports),
        "steps_late": srv.steps_late,
        "rss_mb": round(rss_mb(), 1),
        "maxrss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


# --- the emulator process (--serve) ------------------------------------------------------------------------------


async def serve(n: int) -> int:
    """Run the emulator; on stdin ``stats`` print the counters as JSON, on ``quit`` (or EOF) stop."""
    srv = EmulatorServer(World.empty(n), ServerConfig(port=0))
    for ep in await srv.start():
        print(ep.describe(), flush=True)
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    try:
        while line := await reader.readline():
            if line.strip() == b"stats":
                print(json.dumps(server_counters(srv)), flush=True)
            elif line.strip() == b"quit":
                break
    finally:
        await srv.close()
    return 0


class RemoteEmulator:
    """The emulator in a child process, asked for its counters over a pipe."""

    def __init__(self, proc: asyncio.subprocess.Process, ports: list[int]) -> None:
        self.proc, self.ports = proc, ports

    @classmethod
    async def start(cls, n: int) -> RemoteEmulator:
        proc = await asyncio.create_subprocess_exec(sys.executable, __file__, "--serve", str(n),
                                                    stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE)
        assert proc.stdout is not None
        ports: list[int] = []
        while len(ports) < n:
            line = (await asyncio.wait_for(proc.stdout.readline(), 30.0)).decode()
            m = re.search(r"listening on [\d.]+:(\d+)", line)
            if not m:
                raise RuntimeError(f"unexpected emulator output {line!r}")
            ports.append(int(m.group(1)))
        return cls(proc, ports)

    async def counters(self) -> dict[str, object]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(b"stats\n")
        await self.proc.stdin.drain()
        data: dict[str, object] = json.loads(await asyncio.wait_for(self.proc.stdout.readline(), 10.0))
        return data

    async def close(self) -> None:
        with contextlib.suppress(Exception):
            assert self.proc.stdin is not None
            self.proc.stdin.write(b"quit\n")
            await self.proc.stdin.drain()
            self.proc.stdin.close()
        try:
            await asyncio.wait_for(self.proc.wait(), 10.0)
        except TimeoutError:
            self.proc.kill()
            await self.proc.wait()


class LocalEmulator:
    def __init__(self, srv: EmulatorServer) -> None:
        self.srv = srv
        self.ports = [e.port for e in srv.endpoints]

    @classmethod
    async def start(cls, n: int) -> LocalEmulator:
        srv = EmulatorServer(World.empty(n), ServerConfig(port=0))
        await srv.start()
        return cls(srv)

    async def counters(self) -> dict[str, object]:
        return server_counters(self.srv)

    async def close(self) -> None:
        await self.srv.close()


# --- the clients -------------------------------------------------------------------------------------------------


async def drive_one(client: RobotClient, k: int, stop: asyncio.Event, gate: asyncio.Event) -> None:
    """VEL + RVEL every 40 ms on a deadline (small circles, so the robots 1 m apart never touch).

    While ``gate`` is clear the commands pause (for an exact count of commands on both sides)."""
    await client.enable_motors()
    loop = asyncio.get_running_loop()
    nxt = loop.time()
    while not stop.is_set():
        if not gate.is_set():
            await gate.wait()
            nxt = loop.time()
        t = loop.time()
        await client.drive(0.1 + 0.02 * math.sin(t + k), 0.5)
        nxt += PERIOD
        delay = nxt - loop.time()
        if delay < -PERIOD:
            nxt = loop.time()  # overrun: skip, do not burst
        await asyncio.sleep(max(delay, 0.0))


async def loop_lag(stop: asyncio.Event, out: list[float]) -> None:
    """How late a 10 ms sleep wakes up (ms): the floor any SIP timing in this process can reach."""
    while not stop.is_set():
        t = time.monotonic()
        await asyncio.sleep(0.01)
        out.append((time.monotonic() - t - 0.01) * 1000.0)


def sent(c: RobotClient) -> int:
    return c.commands_sent + c.pulses_sent


async def run(n: int, seconds: float, mode: str) -> dict[str, object]:
    emu: LocalEmulator | RemoteEmulator = await (LocalEmulator.start(n) if mode == "inprocess"
                                                 else RemoteEmulator.start(n))
    emu_pid = os.getpid() if mode == "inprocess" else emu.proc.pid  # type: ignore[union-attr]
    clients: list[RobotClient] = []
    tasks: list[asyncio.Task[None]] = []
    try:
        clients = list(await asyncio.gather(*(connect_tcp("127.0.0.1", p, timeout=20.0) for p in emu.ports)))
        arrivals: list[list[float]] = [[] for _ in clients]
        for c, arr in zip(clients, arrivals, strict=True):
            c.on_sip(lambda _st, arr=arr: arr.append(time.monotonic()))  # type: ignore[misc]
        stop, gate = asyncio.Event(), asyncio.Event()
        gate.set()
        tasks = [asyncio.create_task(drive_one(c, k, stop, gate), name=f"load-{k}") for k, c in enumerate(clients)]
        await asyncio.sleep(1.0)  # warm-up: every robot driving
        gate.clear()  # a 0.2 s pause (shorter than the keep-alive) so that nothing is in flight while counting
        await asyncio.sleep(0.2)
        before = await emu.counters()
        sent0 = [sent(c) for c in clients]
        gate.set()
        for arr in arrivals:
            arr.clear()
        rss = [round(rss_mb(emu_pid), 1)]
        lags: list[float] = []
        tasks.append(asyncio.create_task(loop_lag(stop, lags), name="load-lag"))
        t0 = time.monotonic()
        while (left := t0 + seconds - time.monotonic()) > 0:
            await asyncio.sleep(min(10.0, left))
            rss.append(round(rss_mb(emu_pid), 1))
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        await asyncio.sleep(0.3)  # the last commands in flight (shorter than the 0.5 s keep-alive)
        sent1 = [sent(c) for c in clients]
        after = await emu.counters()
        lost = sum(c.is_lost for c in clients)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await asyncio.gather(*(c.close() for c in clients), return_exceptions=True)
        await emu.close()
    got = [int(a) - int(b) for a, b in zip(after["commands"], before["commands"], strict=True)]  # type: ignore[call-overload]
    want = [b - a for a, b in zip(sent0, sent1, strict=True)]
    periods = np.concatenate([np.diff(np.array(a)) for a in arrivals if len(a) > 1]) * 1000.0
    dev = np.abs(periods - SIP_S * 1000.0)
    return {
        "mode": mode,
        "robots": n,
        "seconds": seconds,
        "sips": len(periods),
        "sip_period_ms_p50": round(float(np.percentile(periods, 50)), 2),
        "sip_dev_ms_p50": round(float(np.percentile(dev, 50)), 2),
        "sip_dev_ms_p99": round(float(np.percentile(dev, 99)), 2),
        "sip_dev_ms_max": round(float(dev.max()), 2),
        "loop_lag_ms_p99": round(float(np.percentile(lags, 99)), 2),
        "loop_lag_ms_max": round(float(max(lags)), 2),
        "lost_connections": lost,
        "commands_sent": sum(want),
        "commands_counted": sum(got),
        "dropped_commands": sum(want) - sum(got),
        "bad_commands": int(after["bad_commands"]) - int(before["bad_commands"]),  # type: ignore[call-overload]
        "dropped_sips": int(after["dropped_sips"]) - int(before["dropped_sips"]),  # type: ignore[call-overload]
        "steps_late": int(after["steps_late"]) - int(before["steps_late"]),  # type: ignore[call-overload]
        "emulator_rss_mb": rss,
        "emulator_rss_growth_mb": round(rss[-1] - rss[0], 1),
        "target_met": bool(np.percentile(dev, 99) <= 10.0 and lost == 0 and sum(want) == sum(got)),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=64)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--emulator", choices=("inprocess", "subprocess"), default="inprocess")
    p.add_argument("--serve", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.serve is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        return asyncio.run(serve(args.serve))
    figures = asyncio.run(run(args.robots, args.seconds, args.emulator))
    print(json.dumps(figures))
    return 0 if figures["target_met"] else 1


if __name__ == "__main__":
    sys.exit(main())
