"""Planner benchmark: cycle compute time, a particles × iterations sweep, and pyswarms as a reference.

Also the kernels' compile time in a fresh process with an empty numba cache, the cached load in the next
process, one fitness evaluation of 16 particles (compiled and the numpy reference), and the whole loop cycle
(memory, prediction, pipeline) with the ``dcf2`` and ``paper`` presets. Pinned to one core.
Prints one JSON object on the last line.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from controller.planner import Dcf2Planner, ObstacleMemory, PlannerConfig, preset
from controller.planner.pso import CycleFitness, ParticleSwarm, PsoSettings


def _points(rng: np.random.Generator) -> np.ndarray:
    """16 sonar-like endpoints around a robot at the origin, 0.4-3 m away."""
    ang = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    r = rng.uniform(0.4, 3.0, 16)
    return np.stack((r * np.cos(ang), r * np.sin(ang)), axis=1)


def _cycle_times(config: PlannerConfig, cycles: int, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    planner = Dcf2Planner((2.5, 2.0), config, rng)
    pts = _points(rng)
    times = []
    for i in range(cycles):
        t0 = time.perf_counter()
        planner.step(0.0, 0.0, 0.01 * i, 0.3, pts)
        times.append(time.perf_counter() - t0)
    return times


def _loop_cycle_times(config: PlannerConfig, cycles: int, seed: int = 0) -> list[float]:
    """The whole per-cycle work of ``ControlLoop``: every 2.5 cycles (a 100 ms SIP) 16 sonar readings into the
    memory (hits and free-space rays), then ``points_and_motion`` and ``step`` with approach rates and
    velocities. One reading is an echo off a mover coming at the robot, so the prediction and evasion run."""
    rng = np.random.default_rng(seed)
    planner = Dcf2Planner((2.5, 2.0), config, rng)
    memory = ObstacleMemory(config.perception)
    ang = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    base = rng.uniform(0.8, 3.0, 16)
    times = []
    for i in range(cycles):
        t = i * config.cycle
        t0 = time.perf_counter()
        if i % 5 in (0, 3):  # SIPs at 0 and 100 ms of every 200 ms
            r = base.copy()
            r[4] = 1.6 - 0.3 * ((t % 4.0) / 1.0)  # the mover, 0.3 m/s towards the robot, every 4 s again
            ends = np.stack((r * np.cos(ang), r * np.sin(ang)), axis=1)
            memory.add(t, ends)
            memory.add_rays(t, np.zeros((16, 2)), ends)
        pts, approach, velocity = memory.points_and_motion(t, 0.0, 0.0)
        planner.step(0.0, 0.0, 0.01 * i, 0.3, pts, approach, velocity)
        times.append(time.perf_counter() - t0)
    return times


def _pct(times: list[float]) -> dict[str, float]:
    a = np.array(times) * 1e3
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99))}


def _fitness(config: PlannerConfig) -> CycleFitness:
    rng = np.random.default_rng(1)
    return CycleFitness(
        0.0, 0.0, 0.3, 0.3, (2.5, 2.0), _points(rng), config.field_settings(),
        phi1=config.phi1, phi2=config.phi2, m_nearest=config.pso.m_nearest, horizon_steps=config.horizon_steps,
    )


_COMPILE_PROBE = """
import json, time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
from controller.planner import kernel
t2 = time.perf_counter()
kernel.warm_up()
t3 = time.perf_counter()
print(json.dumps({"numba_import_s": t1 - t0, "decorate_s": t2 - t1, "warm_up_s": t3 - t2}))
"""


def _compile_times() -> dict[str, float]:
    """``kernel.warm_up`` in a new process with an empty numba cache (the first process's compile), then in a
    second one with that cache (the load every later process pays), and numba's own import time."""
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="dcf2-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for key in ("compile_s", "cached_load_s"):
            run = subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True,
                                 check=True)
            probe = json.loads(run.stdout.strip().splitlines()[-1])
            out[key] = probe["warm_up_s"]
            out["numba_import_s"] = probe["numba_import_s"]
    return out


def _fitness_us(config: PlannerConfig, reps: int = 20000, repeats: int = 7) -> dict[str, float]:
    """µs per fitness evaluation of 16 particles: the compiled ``CycleFitness`` and its numpy ``reference``."""
    fit = _fitness(config)
    lo, hi = config.bounds.arrays()
    x = np.random.default_rng(3).uniform(lo, hi, (16, 5))
    out = {}
    for name, fn, n in (("fitness_us", fit, reps), ("reference_fitness_us", fit.reference, reps // 10)):
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(n):
                fn(x)
            best = min(best, (time.perf_counter() - t0) / n)
        out[name] = best * 1e6
    return out


def _ours(config: PlannerConfig, particles: int, iters: int, reps: int, repeats: int = 7) -> float:
    """Seconds per ``optimize``: the best of ``repeats`` runs of ``reps`` cycles (as ``timeit`` advises: the
    minimum is the least disturbed by other work on the machine)."""
    fit = _fitness(config)
    swarm = ParticleSwarm(config.bounds, PsoSettings(particles=particles, iterations=iters), np.random.default_rng(2))
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(reps):
            swarm.optimize(fit, None)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def _pyswarms(config: PlannerConfig, particles: int, iters: int, reps: int, repeats: int = 7) -> float | None:
    """Seconds per pyswarms ``GlobalBestPSO`` run on the same fitness object, measured as ``_ours``."""
    try:
        import logging

        import pyswarms

        logging.getLogger("pyswarms").setLevel(logging.ERROR)
    except ImportError:
        return None
    fit = _fitness(config)
    lo, hi = config.bounds.arrays()
    opts = {"w": config.pso.w, "c1": config.pso.c1, "c2": config.pso.c2}
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(reps):
            opt = pyswarms.single.GlobalBestPSO(n_particles=particles, dimensions=5, options=opts, bounds=(lo, hi))
            opt.optimize(fit, iters=iters, verbose=False)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def main() -> int:
    pinned: Any = None
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        pinned = cpu
    config = PlannerConfig()
    compile_times = _compile_times()
    _cycle_times(config, 200)  # warm-up
    default = _pct(_cycle_times(config, 3000))
    _loop_cycle_times(config, 200)
    loop = _pct(_loop_cycle_times(config, 3000))
    loop_paper = _pct(_loop_cycle_times(preset("paper"), 3000))
    sweep = []
    for particles in (8, 16, 32):
        for iters in (4, 8, 16):
            cfg = PlannerConfig(pso=PsoSettings(particles=particles, iterations=iters))
            sweep.append({"particles": particles, "iterations": iters, **_pct(_cycle_times(cfg, 500))})
    p, it = config.pso.particles, config.pso.iterations
    ours = _ours(config, p, it, 500)
    fitness_us = _fitness_us(config)
    ref = _pyswarms(config, p, it, 10)
    result: dict[str, Any] = {
        "benchmark": "planner",
        "cpu": pinned,
        "default": {"particles": p, "iterations": it, "sonar_points": 16, **default},
        "budget_ms": 2.0,
        "meets_budget": default["p99_ms"] <= 2.0 and loop["p99_ms"] <= 2.0,
        "loop_cycle": {"memory": "16 readings per SIP, rays, one mover", **loop},
        "loop_cycle_paper_preset": loop_paper,
        "sweep": sweep,
        "kernel": compile_times,
        **fitness_us,
        "pso_only_ms": ours * 1e3,
    }
    if ref is None:
        result["pyswarms"] = "not installed (pip install pyswarms)"
    else:
        result["pyswarms_ms"] = ref * 1e3
        result["speedup_vs_pyswarms"] = ref / ours
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
