"""The MPPI planner (``controller.planner.mppi``): the compiled rollouts against their numpy statement, costs by
hand, the settings, closed-loop runs in a small unicycle simulation, and one run over the real emulator.

The simulation here hands the planner the obstacle points themselves (no sonar): a unicycle stepped at 40 ms
with the P3-DX's acceleration limits (0.3 m/s², 100 °/s²), the measured speeds being the true ones.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from controller.cli.planner_options import setting
from controller.experiments.runner import PERTURBED, RunOptions, run_blocking
from controller.planner import PlannerConfig, PlannerOutput, SettingsError, apply_overrides, preset
from controller.planner import mppi_kernel as mk
from controller.planner.config import RobotModel, Sensors
from controller.planner.mppi import ESCAPES, MppiPlanner, MppiSettings, moving_points, shifted
from controller.planner.registry import default_preset, make_planner, planner_factory
from emulator.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CONFIG = preset("mppi")
ROBOT = CONFIG.robot.model()
CYCLE = 0.04
TRANS, ROT = 0.3, math.radians(100.0)  # the P3-DX's accelerations (m/s², rad/s²)

# --------------------------------------------------------------------------------- kernel against the oracle


def _random_cycle(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wanted controls (K, T, 2) beyond the limits too, and a cycle's packed inputs with random weights, limits,
    0-30 static and 0-4 moving points around a random pose."""
    k, n = int(rng.integers(1, 40)), int(rng.integers(1, 30))
    settings = MppiSettings(
        samples=8, horizon_steps=n, dt=float(rng.uniform(0.02, 0.2)), clearance_margin=float(rng.uniform(0.05, 0.5)),
        moving_growth=float(rng.uniform(0.0, 0.3)), goal_weight=float(rng.uniform(0.0, 3.0)),
        goal_terminal=float(rng.uniform(0.0, 3.0)), collision_weight=float(rng.uniform(0.0, 2000.0)),
        clearance_weight=float(rng.uniform(0.0, 3.0)), smooth_weight=float(rng.uniform(0.0, 1.0)),
        forward_weight=float(rng.uniform(0.0, 3.0)), stop_weight=float(rng.uniform(0.0, 3.0)),
        stop_far=float(rng.uniform(0.0, 3.0)), stop_speed=float(rng.uniform(0.01, 0.2)),
    )
    robot = RobotModel(radius=float(rng.uniform(0.1, 0.5)), v_max=float(rng.uniform(0.2, 1.0)),
                       v_reverse=float(rng.uniform(0.05, 0.3)), w_max=float(rng.uniform(0.5, 3.0)),
                       trans_decel=float(rng.uniform(0.1, 1.0)), rot_decel=float(rng.uniform(0.5, 3.0)),
                       sensors=Sensors.SONAR)
    x, y = (float(v) for v in rng.uniform(-3.0, 3.0, 2))
    static = np.array([x, y]) + rng.uniform(-1.5, 1.5, (int(rng.integers(0, 31)), 2))
    n_moving = int(rng.integers(0, 5))
    moving = np.concatenate((np.array([x, y]) + rng.uniform(-2.0, 2.0, (n_moving, 2)),
                             rng.uniform(-0.6, 0.6, (n_moving, 2))), axis=1)
    goal = (float(rng.uniform(-4.0, 4.0)), float(rng.uniform(-4.0, 4.0)))
    c, st, mv = mk.pack(x, y, float(rng.uniform(-4.0, 4.0)), float(rng.uniform(-0.3, 1.0)),
                        float(rng.uniform(-2.0, 2.0)), (float(rng.uniform(-0.5, 1.0)), float(rng.uniform(-2.0, 2.0))),
                        goal, settings, robot, static, moving)
    controls = np.stack((rng.uniform(-1.5, 1.5, (k, n)), rng.uniform(-4.0, 4.0, (k, n))), axis=2)
    return controls, c, st, mv


@pytest.mark.parametrize("seed", range(3))
def test_kernel_matches_the_numpy_statement(seed: int) -> None:
    # mppi_kernel.rollouts (compiled) against reference_rollouts (numpy, one function per cost) on 300 random
    # cycles per seed: the limited controls, the costs to 1e-9 and the first collision steps
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(300):
        controls, c, st, mv = _random_cycle(rng)
        u, cost, first = mk.rollouts(controls, c, st, mv)
        u_ref, cost_ref, first_ref = mk.reference_rollouts(controls, c, st, mv)
        np.testing.assert_allclose(u, u_ref, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(cost, cost_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(first, first_ref)
        hits += int((first < controls.shape[1]).sum())
    assert hits > 100  # collisions were among the cases


def _straight(points: np.ndarray, moving: np.ndarray | None = None, **kw: float) -> tuple[float, int]:
    """Cost and first collision of five steps at 0.4 m/s along +x from the origin (dt 0.1), goal (1, 0)."""
    settings = dataclasses.replace(MppiSettings(), horizon_steps=5, **kw)  # type: ignore[arg-type]
    mv = np.zeros((0, 4)) if moving is None else moving
    c, st, mv = mk.pack(0.0, 0.0, 0.0, 0.4, 0.0, (0.4, 0.0), (1.0, 0.0), settings, ROBOT, points, mv)
    controls = np.tile([0.4, 0.0], (1, 5, 1))
    _u, cost, first = mk.rollouts(controls, c, st, mv)
    _u, cost_ref, first_ref = mk.reference_rollouts(controls, c, st, mv)
    assert cost[0] == pytest.approx(cost_ref[0]) and first[0] == first_ref[0]
    return float(cost[0]), int(first[0])


def test_costs_by_hand() -> None:
    # centres at x = 0.04, ..., 0.2: distances to (1, 0) 0.96 ... 0.8, mean 0.88, terminal 0.8 -> goal 1.68;
    # constant speed: no smoothness cost; nothing near: no collision or clearance; v > 0, never slow
    cost, first = _straight(np.zeros((0, 2)))
    assert cost == pytest.approx(1.68) and first == 5
    # a point at (0.4, 0): the edge gap 0.4 - x - 0.25 is negative from x = 0.16, step 3 (0-based):
    # collision 1000 * (1 + 2/5) = 1400; clearance p = (0.25 - gap) / 0.25 at gaps 0.11, 0.07, 0.03, -0.01, -0.05
    cost, first = _straight(np.array([[0.4, 0.0]]))
    p2 = [((0.25 - g) / 0.25) ** 2 for g in (0.11, 0.07, 0.03, -0.01, -0.05)]
    assert first == 3 and cost == pytest.approx(1.68 + 1400.0 + sum(p2) / 5)
    # a moving point at (1.0, 0) coming at 0.5 m/s with a radius growing by 0.1 m/s: the gap at τ is
    # 1 - 0.5 τ - 0.04 τ/0.1 - 0.25 - 0.1 τ = 0.75 - τ: negative from τ = 0.8 s, never within five steps (0.5 s)
    _cost, first = _straight(np.zeros((0, 2)), np.array([[1.0, 0.0, -0.5, 0.0]]))
    assert first == 5
    _cost, first = _straight(np.zeros((0, 2)), np.array([[1.0, 0.0, -0.5, 0.0]]), moving_growth=1.0)
    assert first == 3  # 0.75 - 1.9 τ < 0 from τ = 0.4 s


def test_warm_up_compiled_the_types_of_the_real_calls() -> None:
    planner = MppiPlanner((2.0, 1.0), CONFIG, np.random.default_rng(0))
    pts = np.array([[1.0, 0.2], [0.5, -0.8]])
    planner.step(0.0, 0.0, 0.1, 0.2, pts, np.array([0.3, 0.0]), np.array([[-0.3, 0.0], [0.0, 0.0]]), w_measured=0.1)
    planner.step(0.0, 0.0, 0.1, 0.2, np.zeros((0, 2)))
    assert len(mk.rollouts.signatures) == 1


# --------------------------------------------------------------------------------------- settings and names


@pytest.mark.parametrize(("kw", "reason"), [
    ({"samples": 7}, "mppi.samples must be at least 8"),
    ({"horizon_steps": 0}, "mppi.horizon_steps must be at least 1"),
    ({"dt": 0.0}, "mppi.dt must be positive"),
    ({"temperature": 0.0}, "mppi.temperature must be positive"),
    ({"clearance_margin": 0.0}, "mppi.clearance_margin must be positive"),
    ({"noise_w": -0.1}, "mppi.noise_w must be non-negative"),
    ({"collision_weight": math.inf}, "mppi.collision_weight must be finite"),
    ({"goal_weight": -1.0}, "mppi.goal_weight must be non-negative"),
])
def test_settings_are_checked(kw: dict[str, float], reason: str) -> None:
    with pytest.raises(ValueError, match=re.escape(reason)):
        MppiSettings(**kw)  # type: ignore[arg-type]


def test_settings_through_overrides_and_the_registry() -> None:
    cfg = apply_overrides(PlannerConfig(), {"mppi.samples": "64", "mppi.temperature": "0.2"})
    assert cfg.mppi.samples == 64 and cfg.mppi.temperature == 0.2
    assert setting("mppi.samples=256") == ("mppi.samples", "256")
    with pytest.raises(SettingsError, match=re.escape("mppi.samples: mppi.samples must be at least")):
        apply_overrides(PlannerConfig(), {"mppi.samples": "2"})
    assert planner_factory("mppi") is MppiPlanner and default_preset("mppi") == "mppi"
    planner = make_planner("mppi", (3.0, 0.0))
    assert isinstance(planner, MppiPlanner) and planner.config == preset("mppi") == PlannerConfig()
    fast = preset("mppi-fast").mppi
    assert fast.samples < CONFIG.mppi.samples and fast.horizon < CONFIG.mppi.horizon
    assert CONFIG.mppi.horizon == pytest.approx(2.8) and ROBOT.v_max == 0.4


def test_shifted_warm_start() -> None:
    u = np.array([[0.0, 1.0], [0.1, 2.0], [0.2, 3.0]])
    np.testing.assert_allclose(shifted(u, 1.0), [[0.1, 2.0], [0.2, 3.0], [0.2, 3.0]])
    np.testing.assert_allclose(shifted(u, 0.4), [[0.04, 1.4], [0.14, 2.4], [0.2, 3.0]])
    np.testing.assert_array_equal(shifted(u, 0.0), u)


def test_moving_points_and_reach() -> None:
    pts = np.array([[1.0, 0.0], [0.0, 2.0], [5.0, 0.0], [3.5, 0.0]])
    vel, moving = moving_points(0.0, 0.0, pts, None, np.array([[0, 0], [0, -2.0], [0, 0], [-0.5, 0]]), 0.6, 0.1)
    assert moving.tolist() == [False, True, False, True]
    np.testing.assert_allclose(vel[1], [0.0, -0.6])  # capped at prediction.approach_max
    vel, moving = moving_points(0.0, 0.0, pts, np.array([0.0, 0.3, 0.05, 0.0]), None, 0.6, 0.1)
    assert moving.tolist() == [False, True, False, False]
    np.testing.assert_allclose(vel[1], [0.0, -0.3])  # the approach rate, towards the robot
    planner = MppiPlanner((3.0, 0.0), CONFIG, np.random.default_rng(0))
    assert planner.reach == pytest.approx(0.4 * 2.8 + 0.25 + 0.25)
    # in reach: the static point at 1 m, the mover at 2 m; the static one at 5 m and the slow mover at 3.5 m
    # (3.5 - 0.5·2.8 = 2.1 m > 1.62 m) are out
    out = planner.step(0.0, 0.0, 0.0, 0.0, pts, None, np.array([[0, 0], [0, -0.5], [0, 0], [-0.5, 0]]))
    assert out.n_points == 2 and out.nearest == pytest.approx(0.75) and out.evaluations == CONFIG.mppi.samples


def _all_collide(planner: MppiPlanner, *args: object, **kw: object) -> tuple[PlannerOutput, np.ndarray]:
    """One step with every rollout colliding (checked): the output and the costs of the samples."""
    costs: list[np.ndarray] = []
    kernel = planner._kernel

    class Spy:
        def __getattr__(self, name: str) -> object:
            return getattr(kernel, name)

        def rollouts(self, *a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            u, cost, first = kernel.rollouts(*a)
            assert (first < a[0].shape[1]).all()
            costs.append(cost)
            return u, cost, first

    planner._kernel = Spy()  # type: ignore[assignment]
    out = planner.step(*args, **kw)  # type: ignore[arg-type]
    assert len(costs) == 1  # no weighted mean was rolled out: the fallback
    return out, costs[0]


def test_every_sample_colliding_takes_the_latest_collision() -> None:
    # points all round within the radius: every rollout collides at its first step; the cheapest sample is the
    # solution, here the least motion: v falls at the full deceleration from the measured 0.3 m/s
    ring = 0.2 * np.stack((np.cos(np.arange(12) * math.pi / 6), np.sin(np.arange(12) * math.pi / 6)), axis=1)
    planner = MppiPlanner((3.0, 0.0), CONFIG, np.random.default_rng(0))
    out, cost = _all_collide(planner, 0.0, 0.0, 0.0, 0.3, ring, w_measured=0.0)
    assert out.fitness == cost.min()
    assert out.v_field == pytest.approx(0.3 - ROBOT.trans_decel * CONFIG.mppi.dt)
    assert out.v == 0.0 and out.limited  # a point ahead inside the disc: the safety cap stops the robot
    # a wall of points 0.6 m ahead coming at 0.5 m/s: no rollout escapes it, backing off puts the contact latest
    wall = np.stack((np.full(15, 0.6), np.linspace(-0.7, 0.7, 15)), axis=1)
    planner = MppiPlanner((3.0, 0.0), CONFIG, np.random.default_rng(0))
    out, cost = _all_collide(planner, 0.0, 0.0, 0.0, 0.0, wall, np.full(15, 0.5), np.tile([-0.5, 0.0], (15, 1)),
                             w_measured=0.0)
    assert out.fitness == cost.min() and out.v_field < 0.0 and out.v < 0.0
    backing = [(-ROBOT.v_reverse, turn * CONFIG.mppi.brake_turn) for speed, turn in ESCAPES if speed < 0.0]
    assert any(np.allclose(planner._u[-1], end) for end in backing)  # one of the escape sequences backing off


# ------------------------------------------------------------------------------------------ closed loop


Scene = Callable[[float], tuple[np.ndarray, np.ndarray]]  # t -> points (M, 2), their velocities (M, 2)


@dataclass
class Drive:
    """A closed-loop run: the centres driven, the planner's outputs, and the smallest centre distance to a point."""

    path: np.ndarray
    outputs: list[PlannerOutput]
    closest: float

    @property
    def reached(self) -> bool:
        return self.outputs[-1].reached

    @property
    def path_ratio(self) -> float:
        """Length driven over the straight line from the start to where the robot ended."""
        length = float(np.hypot(*np.diff(self.path, axis=0).T).sum())
        return length / float(np.hypot(*(self.path[-1] - self.path[0])))


def drive(goal: tuple[float, float], scene: Scene, *, seed: int = 0, t_max: float = 25.0,
          config: PlannerConfig = CONFIG) -> Drive:
    """The planner from (0, 0, 0) to ``goal`` in the unicycle simulation, seeing ``scene``'s points each cycle
    with their velocities and approach rates."""
    planner = MppiPlanner(goal, config, np.random.default_rng(seed))
    x = y = th = v = w = 0.0
    path, outputs, closest = [(x, y)], [], math.inf
    for i in range(round(t_max / CYCLE)):
        pts, vel = scene(i * CYCLE)
        to_robot = np.stack((x - pts[:, 0], y - pts[:, 1]), axis=1)
        d = np.hypot(to_robot[:, 0], to_robot[:, 1])
        approach = np.maximum((vel * to_robot).sum(axis=1) / np.maximum(d, 1e-9), 0.0)
        closest = min(closest, float(d.min()) if len(d) else math.inf)
        out = planner.step(x, y, th, v, pts, approach, vel, w_measured=w)
        outputs.append(out)
        if out.reached:
            break
        v += float(np.clip(out.v - v, -TRANS * CYCLE, TRANS * CYCLE))
        w += float(np.clip(out.w - w, -ROT * CYCLE, ROT * CYCLE))
        x, y, th = x + v * math.cos(th) * CYCLE, y + v * math.sin(th) * CYCLE, th + w * CYCLE
        path.append((x, y))
    return Drive(np.array(path), outputs, closest)


def static_scene(points: np.ndarray) -> Scene:
    return lambda _t: (points, np.zeros_like(points))


def test_open_floor_goes_straight_to_the_goal() -> None:
    run = drive((3.0, 0.0), static_scene(np.zeros((0, 2))))
    assert run.reached and run.path_ratio <= 1.1
    assert math.hypot(*(run.path[-1] - (3.0, 0.0))) <= CONFIG.goal_tolerance
    assert len(run.outputs) * CYCLE < 11.0  # 3 m at up to 0.4 m/s, 1.3 s to reach it: about 9 s
    assert not any(o.limited or o.evading for o in run.outputs[:-1])


def test_a_wall_across_the_line_is_gone_round() -> None:
    # a 1 m wall of points at x = 1.5 across the straight line: the centre never comes within the radius
    wall = np.stack((np.full(21, 1.5), np.linspace(-0.5, 0.5, 21)), axis=1)
    run = drive((3.0, 0.0), static_scene(wall))
    assert run.reached
    assert run.closest > ROBOT.radius
    assert np.abs(run.path[:, 1]).max() > 0.5  # round an end of the wall, not through it


def test_a_point_coming_at_the_robot_is_given_way() -> None:
    # a 0.15 m disc of points coming head-on along the line at 0.3 m/s, seen with its velocity
    ring = 0.15 * np.stack((np.cos(np.arange(8) * math.pi / 4), np.sin(np.arange(8) * math.pi / 4)), axis=1)

    def mover(t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([3.5 - 0.3 * t, 0.0]) + ring, np.tile([-0.3, 0.0], (8, 1))

    run = drive((3.0, 0.0), mover)
    assert run.reached
    assert run.closest > ROBOT.radius


def test_the_same_seed_gives_the_same_run() -> None:
    posts = np.array([[1.2, 0.3], [1.2, -0.3], [2.0, 0.0]])
    a, b = (drive((3.0, 0.0), static_scene(posts), seed=7, t_max=3.0) for _ in range(2))
    np.testing.assert_array_equal(a.path, b.path)
    assert [o.fitness for o in a.outputs] == [o.fitness for o in b.outputs]
    c = drive((3.0, 0.0), static_scene(posts), seed=8, t_max=3.0)
    assert not np.array_equal(a.path, c.path)


# ------------------------------------------------------------------------------------------ the emulator


def test_paper_fig4a_over_the_emulator() -> None:
    """``python -m controller run scenarios/paper-fig4a.toml --planner mppi --virtual-time --perturb --seed 0``:
    both robots reach their goals without contact, through the real protocol and perception."""
    scenario = load_scenario(ROOT / "scenarios" / "paper-fig4a.toml")
    metrics, _rec = run_blocking(scenario, RunOptions(planner="mppi", seed=0, virtual_time=True, progress=False,
                                                      perturbation=PERTURBED))
    assert metrics.success
    assert all(r.reached and r.collisions == 0 for r in metrics.robots)
