"""The data age (arcos.age, the control loop's age cap and stop: controller.planner.age), measured against the
real emulator with its link faults switched on: a real client on real loopback TCP (virtual time, so the lags are
exact simulated seconds) and over a real pty; the truth is when the emulator sent each SIP."""

from __future__ import annotations

import asyncio
import statistics
from dataclasses import dataclass, field

import numpy as np
import pytest

from arcos.age import DataAge, SipAge, WindowMin
from arcos.client import connect_serial, connect_tcp
from arcos.clock import Clock
from arcos.params import P3DX
from arcos.state import ClientStats, StateSnapshot
from arcos.virtual import VirtualTimeLoop, run_virtual
from controller.control.drive import drive
from controller.control.loop import ControlLoop, LoopResult, at_actuation, predict_pose
from controller.planner import PlannerOutput, preset
from controller.planner.age import AgeSettings, age_speed_cap
from emulator.faults import Faults, Window
from emulator.server import EmulatorServer, ServerConfig
from emulator.world import RobotSpec, World
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

GOAL = (8.0, 0.0)  # far ahead on an open floor: the robot drives all the time


@dataclass
class Cycle:
    t: float
    age: float  # the loop's estimate
    truth: float  # now − when the emulator sent the SIP the cycle planned on
    v: float
    stale: bool


@dataclass
class Trace:
    cycles: list[Cycle] = field(default_factory=list)
    world: list[tuple[float, float, float]] = field(default_factory=list)  # t, true v, commanded v
    result: LoopResult | None = None
    loop: ControlLoop | None = None


async def _drive(faults: Faults, run_s: float, *, serial: bool = False, speed: float = 1.0) -> Trace:
    """One p3dx driving towards ``GOAL`` for ``run_s`` clock seconds under ``faults``, every cycle traced."""
    world = World([RobotSpec("r1", P3DX)], np.random.default_rng(0), faults=faults)
    loop = asyncio.get_running_loop()
    clock: Clock | None = loop.clock if isinstance(loop, VirtualTimeLoop) else None
    trace = Trace()
    sent: dict[int, float] = {}  # SIP number (1-based) -> clock time the emulator sent it
    async with EmulatorServer(world, ServerConfig(port=0, serial=serial, speed=speed, seed=4), clock=clock) as srv:
        clk = srv.clock
        session = srv.ports[0].session
        srv.on_sonar.append(lambda w, s: sent.setdefault(session.stats.sips_sent, clk.now()))
        srv.on_step.append(lambda w: trace.world.append((w.t, float(w.drive.v[0]), float(w.drive.v_cmd[0]))))

        def on_cycle(now: float, out: PlannerOutput) -> None:
            assert trace.loop is not None
            st = trace.loop.client.last_state
            assert st is not None
            trace.cycles.append(Cycle(now, out.age_s, now - sent[st.sip_count], out.v, out.stale))

        def on_loop(lp: ControlLoop) -> None:
            trace.loop = lp
            lp.on_cycle = on_cycle

        connect = (connect_serial(srv.endpoints[0].device, 9600, switch_to_baud=None, clock=clk, lost_after=3.0)
                   if serial else connect_tcp("127.0.0.1", srv.endpoints[0].port, clock=clk, lost_after=3.0))
        async with connect as client:
            trace.result = await drive(client, GOAL, planner="dvsf2", timeout=run_s, on_loop=on_loop)
    return trace


def _errors(trace: Trace, after: float) -> list[float]:
    return [c.age - c.truth for c in trace.cycles if c.t >= after]


def test_loopback_age_is_the_time_since_the_sip_and_never_caps() -> None:
    trace = run_virtual(_drive(Faults(), 4.0))
    assert trace.loop is not None and trace.result is not None
    ages = [c.age for c in trace.cycles]
    assert len(ages) > 90 and min(ages) >= 0.0 and max(ages) <= 0.1 + 1e-9
    assert all(c.age == c.truth for c in trace.cycles)  # nothing added: exactly the time since the SIP
    est = trace.loop.sip_age
    assert est.round_trips >= 6 and est.floor == 0.0  # the probes went out and came back at once
    r = trace.result
    assert r.cycles_age_capped == 0 and r.cycles_age_stopped == 0 and r.age_max_s <= 0.1 + 1e-9


def test_age_under_100_plus_minus_50_ms_follows_the_truth_over_tcp() -> None:
    trace = run_virtual(_drive(Faults(link_delay_s=0.1, link_jitter_s=0.05), 12.0))
    err = _errors(trace, after=2.0)
    truth = [c.truth for c in trace.cycles if c.t >= 2.0]
    assert len(err) > 200
    mean_abs, mean = statistics.fmean(abs(e) for e in err), statistics.fmean(err)
    print(f"tcp 100±50 ms: truth mean {statistics.fmean(truth):.3f} s, |error| mean {mean_abs * 1000:.1f} ms, "
          f"error mean {mean * 1000:+.1f} ms, p90 |error| {np.percentile(np.abs(err), 90) * 1000:.1f} ms")
    assert mean_abs < 0.03
    assert trace.loop is not None and 0.04 <= trace.loop.sip_age.floor <= 0.1


@pytest.mark.timeout(60)
async def test_age_under_100_plus_minus_50_ms_over_a_pty() -> None:
    trace = await _drive(Faults(link_delay_s=0.1, link_jitter_s=0.05), 10.0, serial=True, speed=2.0)
    err = _errors(trace, after=2.0)
    mean_abs = statistics.fmean(abs(e) for e in err)
    print(f"pty 100±50 ms: |error| mean {mean_abs * 1000:.1f} ms, error mean {statistics.fmean(err) * 1000:+.1f} ms")
    assert trace.loop is not None and trace.loop.sip_age.round_trips >= 10
    assert mean_abs < 0.04  # the wall clock at speed 2 on a loaded machine adds its own lateness


def _stall_figures(trace: Trace, start: float, end: float) -> dict[str, float]:
    """When the true age passed the limit, when the loop decided to stop, when the robot got the stop (its
    commanded speed 0), when the loop resumed and when the robot got that command, the robot's true speed when
    it got the stop and its slowest until it got the next command."""
    limit = AgeSettings().limit_s
    passed = next(c.t - c.truth + limit for c in trace.cycles if c.t >= start and c.truth >= limit - 0.04)
    decided = next(c.t for c in trace.cycles if c.stale)
    stopped = next(t for t, _v, cmd in trace.world if t >= decided and cmd == 0.0)
    resumed = next(c.t for c in trace.cycles if c.t > decided and not c.stale and c.v > 0.0)
    go = next((t for t, _v, cmd in trace.world if t > stopped and cmd > 0.0), end)
    held = [v for t, v, _cmd in trace.world if stopped <= t <= go]
    return {"passed": passed, "decided": decided, "stopped": stopped, "resumed": resumed, "go": go,
            "v_at_stop": held[0], "v_min": min(held)}


def test_a_1_s_link_stall_stops_the_robot_and_it_resumes() -> None:
    trace = run_virtual(_drive(Faults(link_stall=Window(3.0, 1.0)), 6.0))
    f = _stall_figures(trace, 3.0, 4.0)
    print("stall 3.0-4.0 s: " + ", ".join(f"{k} {v:.3f}" for k, v in f.items()))
    assert 3.0 <= f["passed"] <= 3.5
    assert 0.0 <= f["decided"] - f["passed"] <= 0.3  # the loop told the robot to stop
    assert 4.0 <= f["stopped"] <= 4.05  # the stall held the stop back until its end, with the fresh SIPs
    assert 4.0 <= f["resumed"] <= 4.2  # fresh data: driving again
    assert trace.result is not None and trace.result.cycles_age_stopped >= 10
    capped = [c for c in trace.cycles if not c.stale and c.age > AgeSettings().fresh_s]
    assert capped and all(abs(c.v) <= age_speed_cap(c.age, AgeSettings(), 0.4) + 1e-12 for c in capped)


# --- the estimator alone, on arrivals made up to a known delay ---------------------------------------------------


def test_window_min_forgets_what_left_the_window() -> None:
    w = WindowMin(1.0)
    for t, v in ((0.0, 3.0), (0.5, 1.0), (1.0, 2.0), (1.6, 5.0), (2.4, 4.0)):
        w.add(t, v)
    assert w.min() == 4.0  # 1.0 (t 0.5) and 2.0 (t 1.0) are more than 1 s old at 2.4


def test_sip_age_is_delay_floor_plus_lateness_plus_time_since() -> None:
    rng = np.random.default_rng(0)
    est = SipAge(window_s=10.0, probe_s=0.5, start=-0.5)
    delays = 0.08 + rng.uniform(0.0, 0.04, size=60)  # 80-120 ms
    for k, d in enumerate(delays):
        t = 0.1 * k
        if est.probe_due(t):
            est.probe_sent(t)
            est.config_received(t + 0.16)  # 80 ms each way
        est.sip(t + d)
        a = est.age(t + d + 0.03)
        assert a.since == pytest.approx(0.03) and a.floor == pytest.approx(0.08)
        assert a.lateness == pytest.approx(d - min(delays[: k + 1]), abs=1e-12)
        assert a.total == pytest.approx(0.03 + a.lateness + 0.08, abs=1e-12)
    # the truth is 0.03 + d: the estimate misses it by how far the window's smallest delay is above 80 ms
    assert abs(a.total - (0.03 + delays[-1])) <= min(delays) - 0.08 + 1e-12


def test_a_damaged_stretch_keeps_the_sip_grid() -> None:
    est = SipAge()
    for k in (0, 1, 2, 4, 5):  # SIP 3 was lost to a bit error
        est.sip(0.1 * k + 0.02, damaged=k == 4)
    assert est.age(0.52).lateness == pytest.approx(0.0, abs=1e-12)
    blind = SipAge()
    for k in (0, 1, 2, 4, 5):
        blind.sip(0.1 * k + 0.02)
    assert blind.age(0.52).lateness == pytest.approx(0.1)  # counting it as the next SIP makes it a period late


def test_probes_one_at_a_time_and_a_stray_config_is_no_round_trip() -> None:
    est = SipAge(probe_s=0.5, probe_timeout_s=2.0)
    est.config_received(0.2)  # a late reply to the handshake's CONFIG
    assert est.round_trips == 0 and not est.probe_due(0.4) and est.probe_due(0.5)
    est.probe_sent(0.5)
    assert not est.probe_due(1.5) and est.probe_due(2.5)  # given up after 2 s
    est.probe_sent(2.5)
    est.config_received(2.7)
    assert est.round_trips == 1 and est.floor == pytest.approx(0.1)
    assert not SipAge(probe_s=0.0).probe_due(100.0)


def test_the_age_cap_falls_from_full_to_zero() -> None:
    s = AgeSettings()
    assert age_speed_cap(0.1, s, 0.4) == 0.4 and age_speed_cap(0.15, s, 0.4) == 0.4
    assert age_speed_cap(0.325, s, 0.4) == pytest.approx(0.2) and age_speed_cap(0.5, s, 0.4) == 0.0
    assert age_speed_cap(1.0, AgeSettings(enabled=False), 0.4) == float("inf")
    with pytest.raises(ValueError):
        AgeSettings(fresh_s=0.5, limit_s=0.5)
    assert preset("paper").age.enabled is False and preset("mppi").age.enabled is True


# --- planning for the moment the command lands ---------------------------------------------------------------


def _snapshot(v: float, w: float) -> StateSnapshot:
    return StateSnapshot(x=1.0, y=2.0, th=0.0, v=v, w=w, left_vel=v, right_vel=v, battery=12.5, stall_bumpers=0,
                         motors_enabled=True, sonar_enabled=True, sonar=(), sip_count=1, sip_time=0.0,
                         sip_rate=10.0, stats=ClientStats())


def test_over_loopback_the_pose_is_the_age_ahead_and_nothing_moves() -> None:
    s = _snapshot(0.4, 0.0)
    pts = np.array([[2.0, 2.0], [3.0, 2.0]])
    vel = np.array([[0.0, 0.0], [-0.5, 0.0]])
    pose, out = at_actuation(s, DataAge(since=0.08, lateness=0.0, floor=0.0, total=0.08), predict_pose(s, 0.08),
                             pts, vel)
    assert pose == predict_pose(s, 0.08) and out is pts


def test_over_a_delaying_link_pose_and_movers_go_on_to_the_command_landing() -> None:
    s = _snapshot(0.4, 0.5)
    pts = np.array([[2.0, 2.0], [3.0, 2.0]])
    vel = np.array([[0.0, 0.0], [-0.5, 0.0]])
    age = DataAge(since=0.05, lateness=0.04, floor=0.1, total=0.19)  # the link's share 0.14 s
    pose, out = at_actuation(s, age, predict_pose(s, 0.19), pts, vel)
    assert pose == pytest.approx(predict_pose(s, 0.19 + 0.14))
    assert out[0] == pytest.approx([2.0, 2.0])  # static: where it was seen
    assert out[1] == pytest.approx([3.0 - 0.5 * 0.28, 2.0])  # moving: on over the way up and the way down
