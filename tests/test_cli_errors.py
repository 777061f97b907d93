"""Bad input and signals on the command lines, each as a subprocess: the exact exit status, one line saying what
is wrong (after argparse's usage lines for a bad argument), no traceback, and nothing overwritten."""

from __future__ import annotations

import asyncio
import json
import re
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from arcos.client import connect_tcp
from arcos.errors import ConnectError
from controller.experiments.metrics import RobotMetrics, RunMetrics
from controller.experiments.suite import results_table
from emulator.world import World
from tests.emulator_helpers import running, until
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
WAIT = 60.0  # wall seconds for a subprocess on a loaded 2-core machine


def _message(err: str) -> str:
    """The one line a failing command wrote to stderr (after argparse's usage lines, if any)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    assert lines, "nothing on stderr"
    if lines[0].startswith("usage:"):
        assert all(ln.startswith(" ") for ln in lines[1:-1]), err  # the usage block, then the message
    else:
        assert len(lines) == 1, err
    return lines[-1]


def _cli(*args: str, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=WAIT,
                          check=False, **kw)  # type: ignore[call-overload]


ARG_ERRORS = {
    "goal-not-a-number": (["drive", "--goal", "2,x"], r"argument --goal: wants X,Y in metres, got '2,x'"),
    "goal-one-number": (["drive", "--goal", "2"], r"argument --goal: wants X,Y in metres, got '2'"),
    "goal-nan": (["drive", "--goal", "nan,1"], r"argument --goal: wants finite X,Y"),
    "port-too-big": (["drive", "--goal", "1,1", "--port", "99999"], r"argument --port: a TCP port is 1\.\.65535"),
    "cycle-zero": (["drive", "--goal", "1,1", "--cycle-ms", "0"], r"argument --cycle-ms: must be > 0"),
    "cycle-negative": (["drive", "--goal", "1,1", "--cycle-ms", "-40"], r"argument --cycle-ms: must be > 0"),
    "timeout-negative": (["drive", "--goal", "1,1", "--timeout", "-1"], r"argument --timeout: must be > 0"),
    "run-speed-zero": (["run", "scenarios/paper-fig5.toml", "--speed", "0"], r"argument --speed: must be > 0"),
    "run-speed-negative": (["run", "scenarios/paper-fig5.toml", "--speed", "-2"], r"argument --speed: must be > 0"),
    "run-seed-negative": (["run", "scenarios/paper-fig5.toml", "--seed", "-1"], r"argument --seed: a seed is"),
    "suite-speed-nan": (["suite", "scenarios", "--speed", "nan"], r"argument --speed: must be a finite number"),
    "virtual-and-processes": (["run", "scenarios/paper-fig5.toml", "--virtual-time", "--processes"],
                              r"--virtual-time .* cannot go with --processes"),
}


@pytest.mark.parametrize("case", sorted(ARG_ERRORS))
def test_bad_argument_exits_2_with_one_line(case: str) -> None:
    args, pattern = ARG_ERRORS[case]
    p = _cli("-m", "controller", *args)
    assert p.returncode == 2, p.stderr
    line = _message(p.stderr)
    assert line.startswith(f"python -m controller {args[0]}: error: "), line
    assert re.search(pattern, line), line


@pytest.mark.parametrize("what", ["missing", "empty", "file"])
def test_suite_with_nothing_to_run_exits_2_and_keeps_the_index(what: str, tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "README.md").write_text("the demo's index\n")
    folder = {"missing": tmp_path / "nonexistent", "empty": tmp_path / "empty",
              "file": SCENARIOS / "paper-fig5.toml"}[what]
    if what == "empty":
        folder.mkdir()
    p = _cli("-m", "controller", "suite", str(folder), "--out", str(out))
    assert p.returncode == 2, p.stderr
    line = _message(p.stderr)
    expected = {"missing": "no such folder", "empty": "no scenario file", "file": "not a folder"}[what]
    assert line.startswith(f"error: {folder}: {expected}"), line
    assert (out / "README.md").read_text() == "the demo's index\n"
    assert sorted(q.name for q in out.iterdir()) == ["README.md"]


UNREACHABLE = """name = "unreachable"
time_limit_s = 10
[[robots]]
name = "r1"
start = [0.0, 0.0, 0.0]
goal = [1.0, 0.0]
[[obstacles]]
shape = "circle"
center = [1.3, 0.0]
radius = 0.2
"""


def test_goal_the_footprint_cannot_reach_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "unreachable.toml"
    path.write_text(UNREACHABLE)  # the goal is 0.1 m outside the disc; a P3-DX's radius is larger
    p = _cli("-m", "controller", "run", str(path), "--out", str(tmp_path / "out"))
    assert p.returncode == 2, p.stderr
    line = _message(p.stderr)
    assert line.startswith(f"error: {path}: robots[0].goal: the robot's footprint"), line
    assert "cannot reach the goal" in line and "0.100 m from obstacle 'obstacle1'" in line, line
    assert not (tmp_path / "out").exists()


def test_emulator_out_of_file_descriptors_exits_2() -> None:
    hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1]

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (256, hard))

    p = _cli("-m", "emulator", "--robots", "1000", "--port", "0", preexec_fn=limit)
    assert p.returncode == 2, p.stderr
    line = _message(p.stderr)
    assert re.fullmatch(r"error: cannot open a listening socket for robot \d+ of 1000 on 127\.0\.0\.1:0: out of "
                        r"file descriptors \(ulimit -n 256\); serve fewer robots or raise the limit", line), line


def test_unresolvable_host_says_so() -> None:
    p = _cli("-m", "controller", "drive", "--host", "nosuchhost.invalid", "--goal", "1,1")
    assert p.returncode == 2, p.stderr
    assert _message(p.stderr).startswith("error: cannot connect: unresolved: cannot resolve host "
                                         "'nosuchhost.invalid'")


async def test_second_client_on_a_busy_port_is_told_the_port_is_taken() -> None:
    async with running(World.empty(1)) as server:
        port = server.endpoints[0].port
        async with connect_tcp("127.0.0.1", port) as first:
            await first.wait_sip(5.0)
            with pytest.raises(ConnectError) as ei:
                async with connect_tcp("127.0.0.1", port):
                    pass
            assert ei.value.reason == "busy"
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "controller", "drive", "--port", str(port), "--goal", "1,0", cwd=ROOT,
                stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE)
            _, err = await asyncio.wait_for(proc.communicate(), WAIT)
            assert proc.returncode == 2
            line = _message(err.decode())
            assert line.startswith("error: cannot connect: busy: ") and "taken by another client" in line, line


async def _interrupt_after_a_second(sig: signal.Signals, *args: str,
                                    started: bytes = rb"t = +[1-9]\d*\.\d s", wait: float = 0.0) -> tuple[int, str]:
    """Start ``python -m controller ARGS``, send ``sig`` ``wait`` s after ``started`` appears on stderr (by default
    once a simulated second has passed); (status, stderr)."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "controller", *args, cwd=ROOT, stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE)
    assert proc.stderr is not None
    seen = b""
    try:
        while re.search(started, seen) is None:
            chunk = await asyncio.wait_for(proc.stderr.read(256), WAIT)
            assert chunk, seen
            seen += chunk
        await asyncio.sleep(wait)
        proc.send_signal(sig)
        rest = await asyncio.wait_for(proc.stderr.read(), WAIT)
        await asyncio.wait_for(proc.wait(), WAIT)
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    assert proc.returncode is not None
    return proc.returncode, (seen + rest).decode()


@pytest.mark.parametrize("signals", [1, 2])
async def test_drive_on_a_signal_stops_the_robot_and_exits_0(signals: int) -> None:
    # one signal stops the running loop (the robot is told to stop, the drive reports it); a second cancels
    world = World.empty(1)
    async with running(world) as srv:
        port = srv.endpoints[0].port
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "controller", "drive", "--port", str(port), "--goal", "20,0", "-v", cwd=ROOT,
            stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE)
        assert proc.stderr is not None
        seen = b""
        try:
            while re.search(rb"t = +[1-9]\d*\.\d s", seen) is None:  # a second of driving
                chunk = await asyncio.wait_for(proc.stderr.read(256), WAIT)
                assert chunk, seen
                seen += chunk
            for _ in range(signals):
                proc.send_signal(signal.SIGINT)
            rest = await asyncio.wait_for(proc.stderr.read(), WAIT)
            await asyncio.wait_for(proc.wait(), WAIT)
        finally:
            if proc.returncode is None:
                proc.kill()
                await proc.wait()
        err = (seen + rest).decode()
        assert proc.returncode == 0 and "Traceback" not in err, err
        assert [ln for ln in err.splitlines() if ln.strip()][-1] == "interrupted: robot stopped"
        await until(lambda: float(world.drive.v[0]) == 0.0, 5.0, "the robot at rest")  # it decelerates to 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
async def test_run_on_a_signal_stops_writes_and_exits_0(sig: signal.Signals, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, err = await _interrupt_after_a_second(sig, "run", "scenarios/paper-fig5.toml", "--out", str(out))
    assert code == 0
    assert "Traceback" not in err, err
    last = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()][-1]
    assert re.fullmatch(rf"interrupted at t = \d+\.\d s simulated: robots stopped, outputs so far in {out}", last)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False and 1.0 <= metrics["sim_time_s"] < 40.0
    assert (out / "trajectories.csv").stat().st_size > 0 and (out / "trajectory.png").exists()


async def test_suite_on_a_signal_writes_the_index_of_what_ran(tmp_path: Path) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("paper-fig2a", "paper-fig5"):
        (folder / f"{name}.toml").write_bytes((SCENARIOS / f"{name}.toml").read_bytes())
    out = tmp_path / "out"
    # the suite's progress bar names the run it starts; two wall seconds later the first run is under way
    code, err = await _interrupt_after_a_second(signal.SIGTERM, "suite", str(folder), "--out", str(out),
                                                started=rb"0/2 paper-fig2a \[dcf2\]", wait=2.0)
    assert code == 0 and "Traceback" not in err, err
    index = (out / "README.md").read_text()
    assert "0 of 1 runs succeeded" in index and "The suite was interrupted" in index, index
    assert (out / "dcf2" / "paper-fig2a" / "metrics.json").exists()
    assert not (out / "dcf2" / "paper-fig5").exists()


def _robot(name: str) -> RobotMetrics:
    return RobotMetrics(name=name, reached=True, time_to_goal_s=1.0, path_length_m=2.0, straight_line_m=1.0,
                        min_clearance_m=0.3, min_robot_separation_m=None, collisions=0, cycle_ms_p50=0.5,
                        cycle_ms_p99=1.0, cycle_overruns=0)


@pytest.mark.parametrize("fig", ["dcf2/s/trajectory.png", None])
def test_results_table_rows_have_as_many_cells_as_the_header(fig: str | None) -> None:
    m = RunMetrics("s", "dcf2", 0, True, 2.0, [_robot("r1"), _robot("r2")])
    lines = results_table([(m, fig)]).splitlines()
    cells = [ln.count("|") for ln in lines]
    assert len(set(cells)) == 1, lines
    assert cells[0] == (12 if fig else 11)


@pytest.mark.parametrize(("script", "module"), [("dcf2-controller", "controller"), ("dcf2-emulator", "emulator")])
def test_usage_names_the_command_it_was_started_by(script: str, module: str) -> None:
    exe = Path(sys.executable).parent / script
    assert exe.exists(), f"{exe}: the console script is not installed"
    p = subprocess.run([str(exe), "--no-such-option"], capture_output=True, text=True, timeout=WAIT, check=False)
    assert p.returncode == 2 and p.stderr.startswith(f"usage: {script} "), p.stderr
    p = _cli("-m", module, "--no-such-option")
    assert p.returncode == 2 and p.stderr.startswith(f"usage: python -m {module} "), p.stderr


def test_every_package_ships_py_typed() -> None:
    from importlib.resources import files

    for pkg in ("arcos", "emulator", "controller"):
        assert files(pkg).joinpath("py.typed").is_file(), pkg


def test_help_shows_defaults_and_exit_status() -> None:
    for cmd in ("drive", "run", "suite"):
        p = _cli("-m", "controller", cmd, "--help")
        assert p.returncode == 0
        text = " ".join(p.stdout.split())
        assert "exit status: 0" in text and "(default: " in text and "SPEC" not in text, text
        assert "--seed SEED seed of" in text, text
    p = _cli("-m", "emulator", "--help")
    text = " ".join(p.stdout.split())
    assert p.returncode == 0 and "exit status: 0 on SIGINT/SIGTERM" in text and "(default: 8101)" in text, text
