"""The 40 ms control loop: one planner driving one robot through an ``arcos`` client (paper §IV).

Every cycle (``arcos.cycle.TaskCycle``, 40 ms on the client's clock, as the authors' ARIA callback):

1. take the client's latest state (SIPs come every 100 ms, so most cycles see the same SIP; when a new one
   arrived, its sonar echoes that are real hits — not at the sonar's maximum range — are added to the
   planner's ``ObstacleMemory`` in the odometry frame at the SIP's time; a reading at the sonar's minimum
   range says only "this close or closer", so its hit is placed where the transducer's axis leaves the
   robot's disc, ``edge_point``); a new laser sweep (``RobotClient.laser_scan``, when the planner reads the
   laser: ``RobotModel.sensors``) is added the same way, its hits within ``LASER_REACH`` placed through the
   laser's mount at the pose of the SIP it followed (``laser_rays``), the memory keeping one per
   ``perception.laser_cell``;
2. estimate the state's age (``arcos.age.SipAge``: the time since the SIP arrived, its lateness against the
   SIP grid, half the smallest CONFIG round trip; the loop sends a CONFIG request every ``age.probe_s``) and
   extrapolate the odometric pose over it with the unicycle model (eq. 4) using the measured v and ω, so a
   cycle 80 ms after a SIP, or on a SIP that took 100 ms to come, does not plan from where the robot was then;
   over a link that delays (the age's lateness and floor, its ``link`` share, above the estimator's
   resolution) the loop plans for the moment its command lands rather than now: the pose goes on by the
   link's delay once more (the way back taken as long as the way in), and the points of moving things by
   their velocity over both ways (``at_actuation``); over loopback the share is 0 and nothing moves;
3. ``planner.step`` gives (v, ω); the data-age stage (``controller.planner.age``) caps |v| as the age grows and
   commands a stop (v = ω = 0) at ``age.limit_s``; the loop sends them as VEL and RVEL in one write;
4. when the planner reports the goal reached, the loop stops the robot and ends.

The planner only ever sees its own robot's odometry, its own sensors and its own goal: other robots are
obstacles its sonar or laser sees (the decentralization of DC-F²).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcos.age import SIP_PERIOD, DataAge, SipAge
from arcos.client import RobotClient, StateSnapshot
from arcos.commands import CommandPacket
from arcos.constants import Command
from arcos.cycle import TaskCycle, Tick
from arcos.errors import ConnectionLost
from arcos.laser import LaserScan
from arcos.packets import ConfigPacket, RobotPacket
from arcos.params import LaserSpec, SonarPose
from controller.planner import Planner, PlannerOutput, make_planner
from controller.planner.age import age_speed_cap
from controller.planner.safety import safe_speed
from controller.planner.sensing import Perception
from controller.planner.sonar_health import SonarFault, SonarHealth, blind_points

FloatArray = NDArray[np.float64]

__all__ = ["LASER_REACH", "ControlLoop", "LoopResult", "edge_point", "laser_rays", "make_planner", "predict_pose"]

LASER_REACH = 5.0  # m, the laser's hits and free space are taken this far (the sonar's maximum range)


def laser_rays(scan: LaserScan, pose: tuple[float, float, float],
               reach: float = LASER_REACH) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """A sweep's rays in the odometry frame, with the robot at ``pose``: the laser's position (K, 2), each ray's
    end (K, 2) at its range or at ``reach``, whichever is nearer, and which ends are hits (a reading below the
    maximum range and within ``reach``). The mount is the model's (ARIA's LaserX/LaserY/LaserTh); a scan without
    one is taken at the robot's centre, facing forward."""
    mount = scan.mount if scan.mount is not None else LaserSpec()
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    ox, oy = x + c * mount.x - s * mount.y, y + s * mount.x + c * mount.y
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    ang = th + mount.th + np.asarray(scan.angles, dtype=np.float64)
    length = np.minimum(ranges, reach)
    ends = np.stack((ox + length * np.cos(ang), oy + length * np.sin(ang)), axis=1)
    hit = (ranges < scan.max_range - 1e-6) & (ranges <= reach)
    origins = np.broadcast_to(np.array([ox, oy]), ends.shape)
    return origins, ends, hit


def edge_point(pose: SonarPose, radius: float, min_range: float) -> tuple[float, float]:
    """Where the axis of the transducer at ``pose`` (robot frame) leaves the disc of ``radius`` about the centre
    (the transducer itself when it sits outside the disc), or ``min_range`` along it if that comes first:
    the hit of a reading at the minimum range.

    A reading at the sonar's minimum range means something lies that close to the transducer or closer
    (MobileSim clamps shorter ranges: its PioneerRobotModels.world.inc). On the P3-DX the rear
    transducers sit 0.24-0.26 m behind the centre, so a hit placed at the minimum range (0.1 m) lies 0.1 m
    behind the robot's 0.25 m disc while the obstacle may already touch it; the safety cap would let the
    robot back into it at 0.08 m/s for as long as the reading stays clamped (docs/planner.md, "Perception").
    In front the transducers sit 0.17 m from the centre and the same hit is about 2 cm outside the disc;
    beside it, 0.1 m along the axis is already inside.
    """
    c, s = math.cos(pose.th), math.sin(pose.th)
    along = pose.x * c + pose.y * s
    beyond = pose.x * pose.x + pose.y * pose.y - radius * radius
    t = 0.0 if beyond >= 0.0 else -along + math.sqrt(along * along - beyond)
    t = min(t, min_range)
    return pose.x + t * c, pose.y + t * s


def predict_pose(s: StateSnapshot, age: float) -> tuple[float, float, float]:
    """The odometric pose of ``s`` moved on by ``age`` seconds with its measured v and ω (eq. 4, one step)."""
    x, y, th = s.x, s.y, s.th
    if age > 0.0:
        x += s.v * math.cos(th) * age
        y += s.v * math.sin(th) * age
        th += s.w * age
    return x, y, th


def at_actuation(s: StateSnapshot, age: DataAge, pose: tuple[float, float, float], points: FloatArray,
                 velocity: FloatArray) -> tuple[tuple[float, float, float], FloatArray]:
    """The pose and the obstacle points as they will be when a command sent now reaches the robot.

    ``pose`` is ``predict_pose(s, age.total)``, returned as it is when the link's share of the age
    (``age.total − age.since``: lateness + floor, 0 under the resolution) is 0. Otherwise the pose is moved on by
    the whole age and that share once more (the command's way down taken as long as the SIP's way up), each
    moving point (``velocity`` ≠ 0) by its velocity over the share twice (its echo came up the link, the command
    goes down it; the perception already treats a point as of its SIP's arrival)."""
    link = age.total - age.since
    if link <= 0.0:
        return pose, points
    pose = predict_pose(s, age.total + link)
    if not points.shape[0]:
        return pose, points
    return pose, points + velocity * (2.0 * link)


@dataclass(frozen=True, slots=True)
class LoopResult:
    """How a run ended and the cycle's statistics (compute times in wall ms; the data's age in clock s, the
    cycles the age cap lowered |v| and those it stopped the robot in: ``controller.planner.age``)."""

    reached: bool
    lost: bool
    timed_out: bool
    reached_at: float | None  # clock time the goal was reached
    cycles: int
    cycle_ms_p50: float
    cycle_ms_p99: float
    cycle_ms_max: float
    cycle_overruns: int
    cycles_skipped: int
    final_pose: tuple[float, float, float]
    age_p50_s: float = math.nan
    age_p99_s: float = math.nan
    age_max_s: float = math.nan
    cycles_age_capped: int = 0
    cycles_age_stopped: int = 0
    sonar_flags: tuple[tuple[int, str, float], ...] = ()  # (transducer, "dead" or "stuck", clock time) raised


class ControlLoop:
    """Runs ``planner`` on ``client`` every ``period`` until the goal, ``timeout`` (clock s) or a lost link."""

    def __init__(self, client: RobotClient, planner: Planner, *, period: float = 0.04,
                 timeout: float = 120.0, on_cycle: Callable[[float, PlannerOutput], None] | None = None) -> None:
        self.client = client
        self.planner = planner
        self.period = period
        self.timeout = timeout
        self.on_cycle = on_cycle
        robot = planner.config.robot.model()
        self.perception = Perception(planner.config.perception, planner.config.tracking, laser=robot.sensors.laser)
        self.memory = self.perception.memory
        self._laser_cell = planner.config.perception.laser_cell
        p = client.params
        self.sensors = robot.sensors
        edge = robot.radius + 0.01  # 1 cm outside the disc, as predict_points keeps its points
        # per transducer, robot frame: where a reading at the minimum range is placed
        self._edges = np.array([edge_point(pose, edge, p.sonar_min_range) for pose in p.sonar_poses],
                               dtype=np.float64)
        self.last_output: PlannerOutput | None = None
        self._last_sip = -1
        self._last_scan: LaserScan | None = None
        self._states: tuple[StateSnapshot | None, StateSnapshot | None] = (None, None)  # the last two SIPs' states
        self._reached_at: float | None = None
        self._lost = False
        self._t_end = 0.0
        self._stop_requested = False
        self._cycle = TaskCycle(period, self._tick, clock=client.clock, name="dcf2-control")
        self.age_settings = planner.config.age
        self._v_max = robot.v_max
        self.sip_age = self._make_sip_age()
        self.ages: list[float] = []  # every cycle's estimated data age, s
        self.cycles_age_capped = 0
        self.cycles_age_stopped = 0
        self._damage = 0  # the client's dropped frames and garbage bytes at the last SIP
        self._mounts = np.array([(q.x, q.y, q.th) for q in p.sonar_poses], dtype=np.float64).reshape(-1, 3)
        self.health = SonarHealth(planner.config.sonar_health, self._mounts[:, 2])

    def _make_sip_age(self) -> SipAge:
        """The estimator on the robot's SIP cycle (CONFIG's SipCycle, else 100 ms), seeded with the newest SIP."""
        client, a = self.client, self.planner.config.age
        cfg = client.config
        period = cfg.sip_cycle / 1000.0 if cfg is not None and cfg.sip_cycle else SIP_PERIOD
        est = SipAge(period=period, window_s=a.window_s, probe_s=a.probe_s, start=client.clock.now())
        if client.last_state is not None:
            est.sip(client.last_state.sip_time)
        return est

    def _on_sip(self, s: StateSnapshot) -> None:
        damage = s.stats.dropped + s.stats.garbage_bytes
        self.sip_age.sip(s.sip_time, damaged=damage != self._damage)
        self._damage = damage

    def _on_packet(self, pkt: RobotPacket) -> None:
        if isinstance(pkt, ConfigPacket):
            self.sip_age.config_received(self.client.clock.now())

    def _limit(self, out: PlannerOutput, age: float) -> PlannerOutput:
        """The data-age stage (``controller.planner.age``) on the planner's command."""
        self.ages.append(age)
        if out.reached:
            return dataclasses.replace(out, age_s=age)
        a = self.age_settings
        if a.enabled and age >= a.limit_s:
            self.cycles_age_stopped += 1
            return dataclasses.replace(out, v=0.0, w=0.0, age_s=age, stale=True)
        cap = age_speed_cap(age, a, self._v_max)
        if abs(out.v) > cap:
            self.cycles_age_capped += 1
            return dataclasses.replace(out, v=math.copysign(cap, out.v), age_s=age, age_capped=True)
        return dataclasses.replace(out, age_s=age)

    def _blind(self, out: PlannerOutput, pose: tuple[float, float, float]) -> PlannerOutput:
        """The safety cap against the blind sectors of flagged transducers (``sonar_health.blind_points``)."""
        flagged = self.health.flagged != SonarFault.NONE
        if out.reached or out.v == 0.0 or not flagged.any():
            return out
        cfg = self.planner.config
        pts = blind_points(pose, self._mounts, flagged, self.health.neighbours, cfg.sonar_health.blind_range)
        robot = cfg.robot.model()
        v = safe_speed(out.v, *pose, pts, cfg.safety, robot.radius, robot.trans_decel)
        return out if v == out.v else dataclasses.replace(out, v=v, limited=True)

    async def _probe(self, now: float) -> None:
        """A CONFIG request when one is due: its reply closes a round trip (``arcos.age``)."""
        if self.sip_age.probe_due(now):
            await self.client.send(CommandPacket.build(Command.CONFIG, 1))
            self.sip_age.probe_sent(now)

    def request_stop(self) -> None:
        """End at the next cycle as on a timeout (robot stopped, statistics kept): the runner's time limit,
        which it measures on the world's clock, or SIGTERM."""
        self._stop_requested = True

    def observe(self, s: StateSnapshot, scan: LaserScan | None = None) -> None:
        """Add what the sensors the planner reads brought since the last cycle to the memory: a new SIP's sonar
        readings and a new laser sweep (step 1 above)."""
        if s.sip_count != self._last_sip:
            self._last_sip = s.sip_count
            self._states = (self._states[1], s)
            if self.sensors.sonar:
                self._check_sonar(s, self._states[0])
                self._observe_sonar(s)
        if scan is not None and scan is not self._last_scan and self.sensors.laser:
            self._last_scan = scan
            self._observe_laser(scan)

    def _observe_laser(self, scan: LaserScan) -> None:
        """A sweep, placed at the pose of the SIP it followed (MobileSim sends a sweep right after each SIP, taken
        in the same world step), at that SIP's time."""
        older, newest = self._states
        s = newest if (newest is not None and newest.sip_time <= scan.received_at) or older is None else older
        if s is None:
            return
        origins, ends, hit = laser_rays(scan, s.pose)
        self.perception.add_scan(s.sip_time, origins, ends, hit, cell=self._laser_cell)

    def _check_sonar(self, s: StateSnapshot, before: StateSnapshot | None) -> None:
        """A SIP's readings to the transducers' health (``controller.planner.sonar_health``), with the odometric
        motion since the SIP before."""
        n = len(self._mounts)
        ranges = np.full(n, np.nan)
        at_max = np.zeros(n, dtype=bool)
        for e in s.sonar:
            if e is not None and e.received_at >= s.sip_time and e.index < n:
                ranges[e.index], at_max[e.index] = e.range, e.is_max_range
        moved = 0.0 if before is None else math.hypot(s.x - before.x, s.y - before.y)
        turned = 0.0 if before is None else math.remainder(s.th - before.th, math.tau)
        self.health.update(s.sip_time, ranges, at_max, moved, turned)

    def _observe_sonar(self, s: StateSnapshot) -> None:
        """A SIP's sonar readings: the echoes that are real hits, and every reading's ray (a flagged transducer's
        are left out)."""
        flagged = self.health.flagged
        fresh = [e for e in s.sonar if e is not None and e.received_at >= s.sip_time
                 and not (e.index < len(flagged) and flagged[e.index])]
        if not fresh:
            return
        ends = np.array([(e.odom_x, e.odom_y) for e in fresh], dtype=np.float64)
        ang = np.array([s.th + e.pose.th for e in fresh])
        rng = np.array([e.range for e in fresh])
        origins = ends - rng[:, None] * np.stack((np.cos(ang), np.sin(ang)), axis=1)
        hit = np.array([not e.is_max_range for e in fresh])
        near = np.array([e.is_min_range for e in fresh])
        if near.any():  # edge_point: "this close or closer"
            edges = self._edges[[e.index for e, n in zip(fresh, near, strict=True) if n]]
            c, sn = math.cos(s.th), math.sin(s.th)
            ends[near] = np.stack((s.x + c * edges[:, 0] - sn * edges[:, 1],
                                   s.y + sn * edges[:, 0] + c * edges[:, 1]), axis=1)
        # every reading's ray (max range too) is free space up to its end (ObstacleMemory.add_rays)
        self.perception.add_scan(s.sip_time, origins, ends, hit)

    async def _tick(self, tick: Tick) -> None:
        client = self.client
        if client.is_lost:
            self._lost = True
            self._cycle.stop()
            return
        s = client.last_state
        if s is None:
            return
        self.observe(s, client.laser_scan)
        est = self.sip_age.age(tick.now)
        age = est.total
        x, y, th = predict_pose(s, age)  # eq. 4 over the state's age
        pts, approach, velocity = self.perception.scene(tick.now, x, y)
        (x, y, th), pts = at_actuation(s, est, (x, y, th), pts, velocity)
        out = self.planner.step(x, y, th, s.v, pts, approach, velocity, w_measured=s.w)
        out = self._limit(self._blind(out, (x, y, th)), age)
        self.last_output = out
        if self.on_cycle is not None:
            self.on_cycle(tick.now, out)
        if out.reached:
            self._reached_at = tick.now
            await client.stop()
            self._cycle.stop()
            return
        if tick.now >= self._t_end or self._stop_requested:
            await client.stop()
            self._cycle.stop()
            return
        await client.drive(out.v, out.w)
        await self._probe(tick.now)

    async def run(self) -> LoopResult:
        client = self.client
        self._t_end = client.clock.now() + self.timeout
        self.sip_age = self._make_sip_age()
        self._damage = client.stats.dropped + client.stats.garbage_bytes
        unsubscribe = (client.on_sip(self._on_sip), client.on_packet(self._on_packet))
        try:
            await self._cycle.run()
        except ConnectionLost:
            self._lost = True
        finally:
            for off in unsubscribe:
                off()
        st = self._cycle.stats
        last = self.client.last_state
        ms = 1000.0
        p50, p99, top = self.age_percentiles()
        return LoopResult(
            reached=self._reached_at is not None, lost=self._lost,
            timed_out=self._reached_at is None and not self._lost, reached_at=self._reached_at,
            cycles=st.runs, cycle_ms_p50=st.compute_p50() * ms, cycle_ms_p99=st.compute_p99() * ms,
            cycle_ms_max=st.compute_max() * ms, cycle_overruns=st.overruns, cycles_skipped=st.skipped,
            final_pose=last.pose if last is not None else (math.nan, math.nan, math.nan),
            age_p50_s=p50, age_p99_s=p99, age_max_s=top, cycles_age_capped=self.cycles_age_capped,
            cycles_age_stopped=self.cycles_age_stopped,
            sonar_flags=tuple((i, kind.name.lower(), t) for i, kind, t in self.health.events),
        )

    def age_percentiles(self) -> tuple[float, float, float]:
        """The data age's p50, p99 and max over the cycles so far (nan before any)."""
        ages = np.asarray(self.ages, dtype=np.float64)
        if not ages.size:
            return math.nan, math.nan, math.nan
        return float(np.percentile(ages, 50)), float(np.percentile(ages, 99)), float(ages.max())
