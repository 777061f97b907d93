"""Every robot model against AMRISim (MobileSim's successor), field by field: record the golden file, or compare.

    python bench/mobilesim_models.py record  --amrisim DIR [--probe PATH] [--models p3dx,p3at,...]
    python bench/mobilesim_models.py compare [--probe PATH] [--models ...] [--golden FILE]

``record`` runs AMRISim (``DIR/AMRISim``, under its own Xvfb on display ``--display``, default :83) once per
model and writes ``tests/golden/amrisim-models.json``; ``compare`` runs ``python -m emulator`` the same way and
prints the comparison table of docs/emulator.md against that file. Per model, with the project's client:

* in ``tests/golden/box.map`` (a copy of the recorded vectors' world), the robot put at the origin facing +x
  (SIM_SET_POSE): the SYNC2 reply, the CONFIG packet (every field), the first SIP's fields, the sonar ranges
  (median of 5 SIPs, mm), the SIP rate over 30 SIPs, and, for a model with a laser, the laser sweep at
  MobileSim's defaults (median of 5 sweeps, mm, SIM_LRF_ENABLE 1);
* SIMSTAT's flags and odometry-error fields with ``--odom-error-mode constant``;
* with ``--probe`` (``ariaprobe``, a small ARIA program outside this repository), ARIA's own client driving
  the robot in an empty world (``--nomap``) with odometry error off (``--no-error``): its final pose and SIP
  rate, five runs one after the other (each a new session, so odometry starts at 0 again) and their median;
  the comparison takes the AMRISim run nearest to the emulator's pose, because ARIA drives for 3 s of wall
  time and AMRISim's runs end one or two SIP cycles (17-35 mm, 1-2 degrees) apart.

The last line of ``compare`` is one JSON object: per model the largest differences.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import math
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "amrisim-models.json"
BOX_MAP = ROOT / "tests" / "golden" / "box.map"
MODELS = ("p3dx", "p3dx-sh", "p3at", "p3at-sh", "amigo", "amigo-sh", "peoplebot-sh", "powerbot", "patrolbot-sh")
PROBE_RE = re.compile(r"final pose x=(-?[\d.]+) y=(-?[\d.]+) th=(-?[\d.]+)\s+sips_per_sec=([\d.]+)")
CONFIG_SKIP = ("extra",)
PROBE_RUNS = 5  # ARIA's end pose varies by one or two SIP cycles from run to run on AMRISim: keep five


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def started(cmd: list[str], ready: str, *, cwd: Path | None = None, env: dict[str, str] | None = None,
            timeout: float = 30.0) -> Iterator[subprocess.Popen[str]]:
    """A peer process, until it printed ``ready``; killed (its whole group) on the way out."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        assert proc.stdout is not None
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                raise RuntimeError(f"{cmd[0]} exited with {proc.wait()} before it was ready")
            if ready in line:
                break
        else:
            raise RuntimeError(f"{cmd[0]} not ready after {timeout} s")
        threading_drain(proc)
        time.sleep(0.5)
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, 15)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait(5.0)


def threading_drain(proc: subprocess.Popen[str]) -> None:
    """Keep reading the peer's output so that it never blocks on a full pipe."""
    import threading

    def drain() -> None:
        assert proc.stdout is not None
        for _ in proc.stdout:
            pass

    threading.Thread(target=drain, daemon=True).start()


class Amrisim:
    """AMRISim under its own Xvfb (``--nogui`` still needs a display)."""

    def __init__(self, folder: Path, display: str) -> None:
        self.folder = folder
        self.display = display
        self.xvfb: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> Amrisim:
        self.xvfb = subprocess.Popen(["Xvfb", self.display, "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.xvfb is not None:
            self.xvfb.terminate()
            self.xvfb.wait(5.0)

    def robot(self, model: str, port: int, extra: list[str]) -> contextlib.AbstractContextManager[Any]:
        env = dict(os.environ, DISPLAY=self.display, AMRISIM=str(self.folder))
        cmd = [str(self.folder / "AMRISim"), "--nogui", "-r", f"{model}:robot1", "-p", str(port),
               "--no-crash-handler", "--no-network-discovery", "--noninteractive", *extra]
        return started(cmd, f"client to connect on TCP port {port}", cwd=self.folder, env=env)


def emulator(model: str, port: int, extra: list[str]) -> contextlib.AbstractContextManager[Any]:
    args = [a if a != "--nomap" else "" for a in extra]
    args = [a for a in args if a]
    if "-m" in args:
        k = args.index("-m")
        args[k] = "--map"
    cmd = [sys.executable, "-m", "emulator", "-r", f"{model}:robot1", "--port", str(port), *args]
    return started(cmd, "listening on", cwd=ROOT)


async def _median_sonar(client: Any, n: int) -> list[int]:
    rows = []
    for _ in range(n):
        st = await client.wait_sip(2.0)
        rows.append({r.number: r.range for r in st.raw.sonar})
    keys = sorted(rows[-1])
    return [round(statistics.median(row[k] for row in rows)) for k in keys]


async def _median_scan(client: Any, n: int) -> list[int]:
    await client.laser_on()
    scans = [await client.wait_scan(3.0) for _ in range(n)]
    await client.laser_off()
    return [round(statistics.median(s.ranges[k] for s in scans) * 1000) for k in range(len(scans[0].ranges))]


async def observe(port: int, laser: bool) -> dict[str, Any]:
    """SYNC2, CONFIG, the first SIP, sonar, SIP rate and laser of the robot on ``port`` (module docstring)."""
    from arcos import connect_tcp

    async with await connect_tcp("127.0.0.1", port, timeout=15.0) as c:
        assert c.sync_reply is not None and c.config is not None
        first = (await c.wait_sip(2.0)).raw
        assert first is not None
        await c.sim_set_pose(0.0, 0.0, 0.0)
        for _ in range(3):
            await c.wait_sip(2.0)
        out: dict[str, Any] = {
            "sync2": {"name": c.sync_reply.name, "class": c.sync_reply.robot_class, "subtype": c.sync_reply.subtype},
            "config": {k: v for k, v in dataclasses.asdict(c.config).items() if k not in CONFIG_SKIP},
            "first_sip": {k: v for k, v in dataclasses.asdict(first).items() if k not in ("x", "y", "th", "sonar",
                                                                                        "extra")},
            "sonar_count": len(first.sonar),
            "sonar_boxmap_mm": await _median_sonar(c, 5),
        }
        t0 = time.monotonic()
        for _ in range(30):
            await c.wait_sip(2.0)
        out["sip_rate"] = round(30 / (time.monotonic() - t0), 2)
        if laser:
            out["laser_boxmap_mm"] = await _median_scan(c, 5)
        return out


async def simstat(port: int) -> dict[str, int]:
    from arcos import connect_tcp

    async with await connect_tcp("127.0.0.1", port, timeout=15.0) as c:
        await c.wait_sip(2.0)
        s = (await c.request_sim_truth(2.0)).raw
        return {"flags": s.flags, "odom_error_x": s.odom_error_x, "odom_error_y": s.odom_error_y,
                "odom_error_th": s.odom_error_th}


def probe(path: Path, aria: Path, port: int) -> dict[str, float]:
    """ariaprobe's final pose (mm, mm, deg) and SIP rate."""
    run = subprocess.run([str(path), "127.0.0.1", str(port), "3", "25"], env=dict(os.environ, ARIA=str(aria)),
                         capture_output=True, text=True, timeout=60)
    m = PROBE_RE.search(run.stdout)
    if m is None:
        raise RuntimeError(f"ariaprobe failed ({run.returncode}): {run.stdout[-300:]} {run.stderr[-300:]}")
    x, y, th, rate = (float(g) for g in m.groups())
    return {"x": x, "y": y, "th": th, "sips_per_sec": rate}


def measure(start: Any, model: str, probe_path: Path | None, aria: Path | None, *, probe_only: bool = False
            ) -> dict[str, Any]:
    """Everything of one model from one kind of peer (``start(model, port, extra_args)``)."""
    from arcos.params import ROBOT_PARAMS

    has_laser = ROBOT_PARAMS[model].sim_laser is not None
    rec: dict[str, Any] = {}
    if not probe_only:
        port = free_port()
        with start(model, port, ["-m", str(BOX_MAP), "--no-error"]):
            rec = asyncio.run(observe(port, has_laser))
        port = free_port()
        with start(model, port, ["--nomap", "--odom-error-mode", "constant"]):
            rec["simstat_constant"] = asyncio.run(simstat(port))
    if probe_path is not None and aria is not None:
        port = free_port()
        with start(model, port, ["--nomap", "--no-error"]):
            runs = [probe(probe_path, aria, port) for _ in range(PROBE_RUNS)]
        rec["probe_runs"] = runs
        rec["probe"] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    return rec


def nearest_probe(runs: list[dict[str, float]], pose: dict[str, float]) -> tuple[float, float]:
    """Distance (mm) and heading difference (deg) from ``pose`` to the nearest of AMRISim's probe runs: its own
    runs end up to two SIP cycles apart (ARIA drives for 3 s of wall time), more than the tolerance."""
    best = min(runs, key=lambda r: math.hypot(r["x"] - pose["x"], r["y"] - pose["y"]))
    return math.hypot(best["x"] - pose["x"], best["y"] - pose["y"]), abs(best["th"] - pose["th"])


def differences(gold: dict[str, Any], got: dict[str, Any]) -> dict[str, Any]:
    """The comparison of one model: CONFIG fields that differ, largest sonar/laser/probe differences."""
    cfg = [k for k, v in gold["config"].items() if got["config"].get(k) != v and k != "name"]
    sonar = [abs(a - b) for a, b in zip(gold["sonar_boxmap_mm"], got["sonar_boxmap_mm"], strict=False)]
    out: dict[str, Any] = {
        "sync2_same": gold["sync2"]["class"] == got["sync2"]["class"]
        and gold["sync2"]["subtype"] == got["sync2"]["subtype"],
        "config_differs": cfg, "sonar_count": [gold["sonar_count"], got["sonar_count"]],
        "sonar_max_mm": max(sonar, default=None),
        "simstat_same": gold["simstat_constant"] == got["simstat_constant"],
        "sip_rate": [gold["sip_rate"], got["sip_rate"]],
    }
    if "laser_boxmap_mm" in gold and "laser_boxmap_mm" in got:
        lz = [abs(a - b) for a, b in zip(gold["laser_boxmap_mm"], got["laser_boxmap_mm"], strict=True)]
        out["laser_max_mm"] = max(lz)
        out["laser_readings"] = [len(gold["laser_boxmap_mm"]), len(got["laser_boxmap_mm"])]
    if "probe_runs" in gold and "probe" in got:
        e = got["probe"]
        mm, deg = nearest_probe(gold["probe_runs"], e)
        out["probe_mm"], out["probe_deg"] = round(mm, 1), round(deg, 2)
        xs = [r["x"] for r in gold["probe_runs"]]
        ths = [r["th"] for r in gold["probe_runs"]]
        out["amrisim_probe_spread"] = [min(xs), max(xs), min(ths), max(ths)]
        out["probe_emulator"] = [e["x"], e["y"], e["th"]]
    return out


def table(rows: dict[str, dict[str, Any]]) -> str:
    head = ("| model | SYNC2 | CONFIG fields differing (name aside) | sonar n | sonar max diff mm | laser max diff mm "
            "| probe pose: to nearest AMRISim run, mm / deg | SIP/s AMRISim / emulator | SIMSTAT odom error |")
    lines = [head, "|" + "---|" * 9]
    for m, d in rows.items():
        probe_cell = "—"
        if "probe_mm" in d:
            x0, x1, t0, t1 = d["amrisim_probe_spread"]
            probe_cell = f"{d['probe_mm']} / {d['probe_deg']} (AMRISim x {x0:g}-{x1:g}, th {t0:g}-{t1:g})"
        laser_cell = f"{d['laser_max_mm']} ({d['laser_readings'][0]})" if "laser_max_mm" in d else "no laser"
        cfg = ", ".join(d["config_differs"]) or "none"
        lines.append(f"| {m} | {'same' if d['sync2_same'] else 'DIFFERS'} | {cfg} | {d['sonar_count'][0]} / "
                     f"{d['sonar_count'][1]} | {d['sonar_max_mm']} | {laser_cell} | {probe_cell} | "
                     f"{d['sip_rate'][0]} / {d['sip_rate'][1]} | {'same' if d['simstat_same'] else 'DIFFERS'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=("record", "compare"))
    p.add_argument("--amrisim", type=Path, help="the folder of a built AMRISim (record)")
    p.add_argument("--display", default=":83", help="Xvfb display for AMRISim (record)")
    p.add_argument("--probe", type=Path, default=None, help="ariaprobe binary (../shared/peers)")
    p.add_argument("--aria", type=Path, default=None, help="AriaCoda folder for ariaprobe (ARIA=)")
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--golden", type=Path, default=GOLDEN)
    p.add_argument("--probe-only", action="store_true",
                   help="record: only the probe, its runs added to those already in the golden file")
    args = p.parse_args(argv)
    models = [m for m in args.models.split(",") if m]
    if args.probe is not None and args.aria is None:
        p.error("--probe needs --aria (the AriaCoda folder ariaprobe loads libAria from)")
    if args.what == "record":
        if args.amrisim is None or shutil.which("Xvfb") is None:
            p.error("record needs --amrisim DIR and Xvfb on PATH")
        gold = json.loads(args.golden.read_text()) if args.golden.exists() else {}
        with Amrisim(args.amrisim, args.display) as sim:
            for m in models:
                new = measure(sim.robot, m, args.probe, args.aria, probe_only=args.probe_only)
                if args.probe_only and "probe_runs" in gold.get(m, {}):  # more runs of AMRISim's spread
                    runs = gold[m]["probe_runs"] + new["probe_runs"]
                    new = {"probe_runs": runs, "probe": {k: statistics.median(r[k] for r in runs) for k in runs[0]}}
                gold[m] = {**gold.get(m, {}), **new}
                print(m, json.dumps(gold[m])[:200], flush=True)
        args.golden.parent.mkdir(parents=True, exist_ok=True)
        args.golden.write_text(json.dumps(gold, indent=1, sort_keys=True) + "\n")
        return 0
    gold = json.loads(args.golden.read_text())
    rows = {m: differences(gold[m], measure(emulator, m, args.probe, args.aria)) for m in models if m in gold}
    print(table(rows))
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
