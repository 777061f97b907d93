"""SIP period jitter of the emulator with many connected clients.

``python -m emulator --port 0 --robots N --speed 1`` runs in a subprocess, as a user would start it; N
``arcos`` clients connect from this process, one per robot port, and record the arrival time of every SIP
(the client's wall clock at decode). Over ``seconds`` the periods between consecutive SIPs of each client
are compared with the nominal 100 ms: p50, p99 and max of ``|period - 100 ms|`` over all clients, in ms.

The machine's own scheduling noise is measured alongside, as a baseline: a separate thread sleeping 10 ms
at a time records how late it wakes (``sched_late_ms_p99``, ``sched_late_ms_max``). On a loaded machine that
figure bounds what any fixed-rate loop there can achieve.

Run alone (``python bench/emulator_sip.py [--clients 16] [--seconds 20]``) or through ``bench/emulator.py``,
whose final JSON line carries these keys.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import re
import sys
import threading
import time
from pathlib import Path

# run as ``python bench/emulator_sip.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import numpy as np

from arcos.client import RobotClient, StateSnapshot, connect_tcp

ROOT = Path(__file__).resolve().parents[1]
LISTEN = re.compile(r"robot \d+ \S+ listening on 127\.0\.0\.1:(\d+)")
VIEW = re.compile(r"view on (http://127\.0\.0\.1:\d+/)")
NOMINAL_S = 0.1


class _Lateness(threading.Thread):
    """How late a plain 10 ms sleep wakes, for as long as the measurement runs (the baseline)."""

    def __init__(self) -> None:
        super().__init__(name="sched-baseline", daemon=True)
        self.late: list[float] = []
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.is_set():
            t = time.perf_counter()
            time.sleep(0.01)
            self.late.append(time.perf_counter() - t - 0.01)


async def _measure(n_clients: int, seconds: float, speed: float, views: int = 0) -> dict[str, float]:
    cmd = [sys.executable, "-m", "emulator", "--port", "0", "--robots", str(n_clients), "--speed", str(speed)]
    proc = await asyncio.create_subprocess_exec(*cmd, *(["--view"] if views else []), cwd=ROOT,
                                                stdout=asyncio.subprocess.PIPE)
    clients: list[RobotClient] = []
    watchers = _Watchers()
    try:
        assert proc.stdout is not None
        ports: list[int] = []
        url = ""
        while len(ports) < n_clients or (views and not url):
            line = (await asyncio.wait_for(proc.stdout.readline(), 30.0)).decode()
            if not line:
                raise RuntimeError("the emulator exited before listening")
            m = LISTEN.search(line)
            if m:
                ports.append(int(m[1]))
            v = VIEW.search(line)
            if v:
                url = v[1]
        if views:
            await watchers.start(url, views)
        arrivals: list[list[float]] = [[] for _ in range(n_clients)]
        for k, port in enumerate(ports):
            c = await connect_tcp("127.0.0.1", port)
            clients.append(c)

            def record(st: StateSnapshot, out: list[float] = arrivals[k]) -> None:
                out.append(st.sip_time)

            c.on_sip(record)
        for c in clients:  # keep them all driving, as controllers would
            await c.enable_motors()
            await c.drive(0.1, 0.2)
        probe = _Lateness()
        probe.start()
        t_start = time.monotonic()
        await asyncio.sleep(seconds / speed)
        t_end = time.monotonic()
        probe.done.set()
        probe.join()
    finally:
        await watchers.close()  # the frame count covers its whole connection, a little more than the window
        for c in clients:
            await c.close()
        if proc.returncode is None:
            proc.terminate()
        await proc.wait()
    window = [np.array([t for t in a if t_start <= t <= t_end]) for a in arrivals]
    periods = np.concatenate([np.diff(a) for a in window if len(a) > 1])
    dev_ms = np.abs(periods * speed - NOMINAL_S) * 1000.0
    expected = seconds / NOMINAL_S
    return {
        "sip_clients": n_clients,
        "sip_seconds": seconds,
        "sip_jitter_ms_p50": round(float(np.percentile(dev_ms, 50)), 3),
        "sip_jitter_ms_p99": round(float(np.percentile(dev_ms, 99)), 3),
        "sip_jitter_ms_max": round(float(dev_ms.max()), 3),
        "sip_within_5ms_ratio": round(float(np.mean(dev_ms <= 5.0)), 4),
        "sip_mean_period_ms": round(float(periods.mean() * speed * 1000.0), 3),
        "sip_received_ratio": round(min(len(a) for a in window) / expected, 3),
        "sched_late_ms_p99": round(float(np.percentile(np.array(probe.late), 99)) * 1000.0, 3),
        "sched_late_ms_max": round(float(max(probe.late)) * 1000.0, 3),
        **({"view_frames_per_s": round(watchers.frames / (t_end - t_start), 2)} if views else {}),
    }


class _Watchers:
    """``bench/view_watchers.py`` in a subprocess: one viewer reading every frame, the others stalled."""

    def __init__(self) -> None:
        self.frames = 0
        self._proc: asyncio.subprocess.Process | None = None

    async def start(self, url: str, n: int) -> None:
        self._proc = await asyncio.create_subprocess_exec(sys.executable, str(ROOT / "bench" / "view_watchers.py"),
                                                          url, str(n), stdout=asyncio.subprocess.PIPE)
        assert self._proc.stdout is not None
        line = await asyncio.wait_for(self._proc.stdout.readline(), 30.0)
        if line.strip() != b"ready":
            raise RuntimeError("the viewers could not connect")

    async def close(self) -> None:
        if self._proc is None:
            return
        if self._proc.returncode is None:
            self._proc.terminate()
        out, _ = await self._proc.communicate()
        with contextlib.suppress(ValueError, IndexError):
            self.frames = int(json.loads(out.decode().strip().splitlines()[-1])["frames"])
        self._proc = None


def sip_jitter(n_clients: int = 16, seconds: float = 20.0, speed: float = 1.0, views: int = 0) -> dict[str, float]:
    """SIP period jitter figures (module docstring), as a dict of JSON-ready numbers; with ``views``, that many
    viewers watch the live view meanwhile (``_Watchers``)."""
    return asyncio.run(_measure(n_clients, seconds, speed, views))


def sip_jitter_with_views(n_clients: int = 16, seconds: float = 20.0, views: int = 2,
                          rounds: int = 2) -> dict[str, float]:
    """Side by side in one run: ``rounds`` alternations of ``seconds / rounds`` without and with ``views``
    viewers; each key of :func:`sip_jitter` is the mean over its rounds, ``..._views`` for the runs watched."""
    plain: list[dict[str, float]] = []
    watched: list[dict[str, float]] = []
    for _ in range(rounds):
        plain.append(sip_jitter(n_clients, seconds / rounds))
        watched.append(sip_jitter(n_clients, seconds / rounds, views=views))
    out: dict[str, float] = {"sip_clients": n_clients, "sip_seconds": seconds, "views": views}
    for key in ("sip_jitter_ms_p50", "sip_jitter_ms_p99", "sip_jitter_ms_max", "sip_within_5ms_ratio",
                "sip_mean_period_ms", "sip_received_ratio", "sched_late_ms_p99"):
        out[key] = round(float(np.mean([d[key] for d in plain])), 3)
        out[key + "_views"] = round(float(np.mean([d[key] for d in watched])), 3)
    out["view_frames_per_s"] = round(float(np.mean([d["view_frames_per_s"] for d in watched])), 2)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--clients", type=int, default=16)
    p.add_argument("--seconds", type=float, default=20.0)
    args = p.parse_args(argv)
    figures = sip_jitter(args.clients, args.seconds)
    print(f"{args.clients} clients: |SIP period - 100 ms| p50 {figures['sip_jitter_ms_p50']:.2f} ms, "
          f"p99 {figures['sip_jitter_ms_p99']:.2f} ms, max {figures['sip_jitter_ms_max']:.2f} ms "
          f"(machine baseline: a 10 ms sleep wakes up to {figures['sched_late_ms_p99']:.2f} ms late at p99)",
          flush=True)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
