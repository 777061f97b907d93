"""arcos.state: the client's SIP -> state update as a pure function, on decoded SIPs (no asyncio, no sockets).

The SIPs are real decoded packets: the recorded MobileSim conversations of tests/data/vectors, or packets built
with ``arcos.packets.Sip``, encoded by ``arcos.codec`` and framed, then decoded again through ``Framer`` and
``decode_robot_packet`` as the client's reader does.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from arcos.codec import decode_robot_packet, encode_robot_packet
from arcos.framing import Framer, encode_frame
from arcos.packets import SimStat, Sip, SonarReading, SyncReply
from arcos.params import P3DX, P3DX_SH, RobotParams
from arcos.state import (
    ClientStats,
    Identity,
    SessionState,
    StateSnapshot,
    after_seto,
    apply_sip,
    initial_state,
    measured_rate,
    truth_from_simstat,
    with_params,
)
from arcos.units import Units

from .vectors import load

STATS = ClientStats(frames=7, garbage_bytes=1, bad_checksums=2, undecodable=3, unknown_packets=4)


def decoded(**fields: object) -> Sip:
    """A SIP through the wire: encoded, framed, re-framed and decoded."""
    base: dict[str, object] = {"x": 0, "y": 0, "th": 0, "left_vel": 0, "right_vel": 0, "battery": 130,
                               "stall_bumpers": 0, "control": 0, "flags": 0x1F, "compass": 0}
    sip = Sip(**{**base, **fields})  # type: ignore[arg-type]
    (body,) = Framer().feed(encode_frame(encode_robot_packet(sip)))
    out = decode_robot_packet(body)
    assert isinstance(out, Sip) and out == sip
    return out


def step(prev: SessionState, sip: Sip, now: float, params: RobotParams = P3DX) -> SessionState:
    return apply_sip(prev, sip, now, Units(params), params, STATS)


def snap(state: SessionState) -> StateSnapshot:
    assert state.snapshot is not None
    return state.snapshot


def raw(st: StateSnapshot) -> Sip:
    assert st.raw is not None
    return st.raw


def run(sips: list[Sip], params: RobotParams = P3DX, dt: float = 0.1) -> SessionState:
    state = initial_state(params)
    for k, sip in enumerate(sips):
        state = step(state, sip, k * dt, params)
    return state


# --- the recorded conversation: backing up and turning from the origin, SETO, SIMSTAT ------------------------


def recorded(data_dir: Path) -> list[tuple[float, Sip | SimStat]]:
    frames = load(data_dir / "vectors" / "simcommands-to-mobilesim-boxmap.jsonl")
    packets = [(f.t, decode_robot_packet(f.body)) for f in frames if f.direction == "r2c"]
    return [(t, p) for t, p in packets if isinstance(p, (Sip, SimStat))]


def replay(data_dir: Path) -> list[SessionState]:
    """Every state after a SIP of the recording, SIMSTATs applied as the client does."""
    state, out = initial_state(P3DX), []
    for t, p in recorded(data_dir):
        if isinstance(p, SimStat):
            state = dataclasses.replace(state, sim=truth_from_simstat(p, t))
        else:
            state = step(state, p, t)
            out.append(state)
    return out


def test_recorded_backing_up_unwraps_across_zero(data_dir: Path) -> None:
    states = replay(data_dir)
    assert len(states) == 54
    moving = [snap(s) for s in states if raw(snap(s)).x != 0]
    first = moving[0]
    assert raw(first).x == 65530  # -6 units as a u16: 0x7FFA in the low 15 bits
    assert first.x == pytest.approx(-6 * 0.485 / 1000, abs=1e-12) and first.y == 0.0
    last = moving[-1]  # stopped, just before SETO
    assert (raw(last).x, raw(last).y, raw(last).th) == (65097, 65405, 341)
    assert last.x == pytest.approx(-0.212915, abs=1e-9)  # (65097 - 65536) x 0.485 mm
    assert last.y == pytest.approx(-0.063535, abs=1e-9)  # (65405 - 65536) x 0.485 mm
    assert math.degrees(last.th) == pytest.approx(341 * 360 / 4096, abs=1e-9)


def test_recorded_velocities_battery_sonar_and_rate(data_dir: Path) -> None:
    states = replay(data_dir)
    turning = next(snap(s) for s in states if raw(snap(s)).left_vel == -212)
    assert turning.v == pytest.approx(-0.1495) and turning.left_vel == pytest.approx(-0.212)
    assert turning.right_vel == pytest.approx(-0.087)
    assert turning.w == pytest.approx(math.radians(20.0))  # ROTVEL 200 x 0.1 deg/s
    final = snap(states[-1])
    assert final.battery == 13.0 and final.motors_enabled and final.sonar_enabled
    assert final.sip_count == 54 and final.stats == STATS
    assert final.sonar_ranges()[:4] == pytest.approx((1.364, 1.803, 2.138, 0.644))  # back at the origin (SIM_RESET)
    assert not any(e.is_max_range or e.is_min_range for e in final.sonar if e)
    assert len(states[-1].sip_times) == 20
    assert final.sip_rate == pytest.approx(10.0, rel=0.01)  # SIPs every ~100 ms


def test_recorded_simstat_lands_in_the_next_snapshots(data_dir: Path) -> None:
    states = replay(data_dir)
    sims = [None if (s := snap(st).sim) is None else (s.x, s.y, round(math.degrees(s.th), 9)) for st in states]
    # SIMSTATs came after SIP 5 (where the previous recording left the robot), 14 (after SIM_SET_POSE) and 51
    # (after SIM_RESET); each snapshot carries the latest one
    assert sims[:5] == [None] * 5
    assert sims[5:14] == [(0.386, 0.082, 20.0)] * 9
    assert sims[14:51] == [(-1.0, 0.5, 45.0)] * 37
    assert sims[51:] == [(0.0, 0.0, 0.0)] * 3
    assert snap(states[-1]).sim is states[-1].sim


def test_apply_sip_pose_is_arias_unwrapping(data_dir: Path) -> None:
    # the oracle, written out: a signed 15-bit start, then each counter delta, a jump beyond ±0x1000 read as a
    # wrap of ±0x8000, times DistConvFactor, summed as the client sums them (the replay applies no SETO)
    mm = P3DX.dist_conv / 1000.0
    last: tuple[int, int] | None = None
    x = y = 0.0
    for state in replay(data_dir):
        st = snap(state)
        xr, yr = raw(st).x & 0x7FFF, raw(st).y & 0x7FFF
        if last is None:
            x, y = (xr - 0x8000 if xr >= 0x4000 else xr) * mm, (yr - 0x8000 if yr >= 0x4000 else yr) * mm
        else:
            dx, dy = (d - 0x8000 if d > 0x1000 else d + 0x8000 if d < -0x1000 else d
                      for d in (xr - last[0], yr - last[1]))
            x, y = x + dx * mm, y + dy * mm
        last = (xr, yr)
        assert (st.x, st.y) == (x, y)  # the same floats, bit for bit


# --- synthetic decoded SIPs ------------------------------------------------------------------------------------


def _states(sips: list[Sip], params: RobotParams) -> list[SessionState]:
    state, out = initial_state(params), []
    for k, sip in enumerate(sips):
        state = step(state, sip, k * 0.1, params)
        out.append(state)
    return out


def test_unwrap_forward_and_back_across_the_15_bit_wrap() -> None:
    states = [snap(s) for s in _states([decoded(x=0x7FF0), decoded(x=0x0010), decoded(x=0xFFF0 & 0xFFFF)],
                                       P3DX_SH)]
    assert [s.x for s in states] == pytest.approx([-0.016, 0.016, -0.016])  # signed start, +32 units, -32 units


def test_odometer_accumulates_many_wraps() -> None:
    sips = [decoded(x=(k * 3000) & 0xFFFF) for k in range(30)]  # 90 000 units forward: two 15-bit wraps
    st = snap(run(sips, P3DX_SH))
    assert st.x == pytest.approx(29 * 3.0) and st.sip_count == 30


def test_stall_and_bumper_bits() -> None:
    st = snap(run([decoded(stall_bumpers=0x0101 | (0x05 << 9) | (0x03 << 1))]))
    assert st.left_stalled and st.right_stalled and st.stalled
    assert (st.front_bumpers, st.rear_bumpers) == (5, 3)
    only_right = snap(run([decoded(stall_bumpers=0x0100)]))
    assert (only_right.left_stalled, only_right.right_stalled) == (False, True)


def test_sonar_echo_geometry_flags_and_ignored_transducers() -> None:
    # heading 1024 units = 90 deg: the odometry frame's x is the robot's -y
    sip = decoded(x=2062, y=0, th=1024, sonar=(SonarReading(3, 1000), SonarReading(5, 5000),
                                               SonarReading(7, 80), SonarReading(20, 500)))
    state = run([sip])
    st = snap(state)
    e3 = st.sonar[3]
    assert e3 is not None and e3.range == 1.0 and e3.received_at == 0.0
    assert e3.robot_x == pytest.approx(0.166 + math.cos(math.radians(10)))
    assert e3.robot_y == pytest.approx(0.027 + math.sin(math.radians(10)))
    assert e3.odom_x == pytest.approx(2062 * 0.485 / 1000 - e3.robot_y)
    assert e3.odom_y == pytest.approx(e3.robot_x)
    assert not e3.is_max_range and not e3.is_min_range
    e5, e7 = st.sonar[5], st.sonar[7]
    assert e5 is not None and e5.is_max_range and e7 is not None and e7.is_min_range and e7.range == 0.08
    assert [i for i, e in enumerate(st.sonar) if e is not None] == [3, 5, 7]
    assert state.sonar_ignored == 1 and st.stats == dataclasses.replace(STATS, sonar_ignored=1)
    later = snap(step(state, decoded(sonar=(SonarReading(3, 2000),)), 0.1))  # only 3 is replaced
    assert later.sonar[3] is not None and later.sonar[3].range == 2.0 and later.sonar[5] == e5
    assert later.stats.sonar_ignored == 1  # a running count


def test_rot_vel_from_wheels_and_battery_without_optional_fields() -> None:
    st = snap(run([decoded(left_vel=-100, right_vel=100, battery=121)]))
    assert st.w == pytest.approx(100 * 0.0056)  # (R - L)/2 x DiffConvFactor
    assert st.v == 0.0 and st.battery == pytest.approx(12.1)
    with_fields = snap(run([decoded(battery=121, grip_state=0, an_port=0, analog=0, digin=0, digout=0,
                                    battery_x10=127, charge_state=0, rot_vel=-150)]))
    assert with_fields.battery == pytest.approx(12.7) and with_fields.w == pytest.approx(math.radians(-15.0))


def test_seto_reanchors_the_next_two_sips() -> None:
    state = run([decoded(x=1000), decoded(x=1100)], P3DX_SH)
    assert snap(state).x == pytest.approx(1.1)
    state = after_seto(state)
    assert state.reanchor == 2
    state = step(state, decoded(x=1200), 0.2, P3DX_SH)  # in flight: still the old frame's counters
    assert snap(state).x == pytest.approx(1.2) and state.reanchor == 1
    state = step(state, decoded(x=5), 0.3, P3DX_SH)  # the robot zeroed: re-anchored, no wrap read into it
    assert snap(state).x == pytest.approx(0.005) and state.reanchor == 0
    state = step(state, decoded(x=15), 0.4, P3DX_SH)
    assert snap(state).x == pytest.approx(0.015)


def test_rate_window_and_measured_rate() -> None:
    state = run([decoded() for _ in range(25)], dt=0.05)
    assert list(state.sip_times) == pytest.approx([k * 0.05 for k in range(5, 25)])
    assert snap(state).sip_rate == pytest.approx(20.0)
    assert measured_rate(()) == 0.0 and measured_rate((1.0,)) == 0.0 and measured_rate((1.0, 1.0)) == 0.0
    assert measured_rate((0.0, 0.5, 1.0)) == 2.0


def test_apply_sip_is_pure() -> None:
    prev = run([decoded(x=100, sonar=(SonarReading(0, 700),))])
    before = dataclasses.replace(prev)
    sip = decoded(x=200, th=300, sonar=(SonarReading(1, 900),))
    a = step(prev, sip, 1.0)
    b = step(prev, sip, 1.0)
    assert prev == before and a == b and a is not b
    assert prev.sonar[1] is None and a.sonar[1] is not None and a.sip_count == prev.sip_count + 1


def test_with_params_and_the_initial_state() -> None:
    start = initial_state(P3DX)
    assert start.snapshot is None and start.sonar == (None,) * 16 and start.sip_count == 0
    few = dataclasses.replace(P3DX, sonar_poses=P3DX.sonar_poses[:8])
    state = with_params(run([decoded(x=3000, sonar=(SonarReading(2, 500),))]), few)
    assert state.sonar == (None,) * 8 and state.sip_count == 1
    st = snap(step(state, decoded(x=100, sonar=(SonarReading(9, 500),)), 0.1, few))
    assert st.x == pytest.approx(0.0485)  # the odometry restarted from this SIP's counters
    assert st.stats.sonar_ignored == 1 and len(st.sonar) == 8


def test_truth_from_simstat() -> None:
    t = truth_from_simstat(SimStat(true_x=-1000, true_y=500, true_th=45), 3.5)
    assert (t.x, t.y, t.received_at) == (-1.0, 0.5, 3.5) and t.th == pytest.approx(math.pi / 4)
    assert truth_from_simstat(SimStat(true_th=180), 0.0).th == math.pi
    assert truth_from_simstat(SimStat(true_th=270), 0.0).th == pytest.approx(-math.pi / 2)


def test_identity_from_the_recorded_sync2_reply(data_dir: Path) -> None:
    frames = load(data_dir / "vectors" / "aria-to-mobilesim-nomap.jsonl")
    reply = next(p for f in frames if f.direction == "r2c" and isinstance(p := decode_robot_packet(f.body), SyncReply)
                 and p.seq == 2)
    assert Identity.from_sync_reply(reply) == Identity("AMRISim", "Pioneer", "p3dx")
    assert Identity.from_sync_reply(SyncReply(2, "x", None)) == Identity("x", "", "")
    assert Identity.from_sync_reply(SyncReply(2, "x", "Pioneer", "P3DX-SH")).subtype == "p3dx-sh"
