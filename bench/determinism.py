"""Does a virtual-time run depend on which CPU features the math libraries pick? Runs scenarios under
environment variants that make this machine take the code paths another x86-64 CPU would take, and compares
each run's ``trajectories.csv`` byte for byte with the default run's.

Variants (each one environment setting, read when the process starts):

* ``numpy-baseline``: ``NPY_DISABLE_CPU_FEATURES=X86_V3 X86_V4 ...``: numpy's ufuncs (sin, cos, exp,
  arctan2, hypot, ...) take their baseline (SSE4.2) loops instead of the AVX2/AVX-512 ones dispatched at run time;
* ``numba-generic``: ``NUMBA_CPU_NAME=generic``: the compiled kernels are built for a generic x86-64 instead
  of this CPU (numba's cache keeps one entry per CPU name and feature set);
* ``libm-no-fma``: ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``: glibc's libm (behind numba's and numpy's
  scalar sin, cos, exp, log, atan2) takes its SSE2 variants instead of its FMA ones;
* ``blas-prescott``: ``OPENBLAS_CORETYPE=Prescott``: numpy's OpenBLAS (the ``@`` products) takes its
  oldest kernels instead of this CPU's;
* ``portable``: the three settings that pin numpy, libm and OpenBLAS to code every x86-64-v2 CPU runs alike
  (the Makefile's ``PORTABLE``), and ``portable-numba-generic`` the same with generic numba kernels: compare
  them with ``--reference portable``.

Wall time per run is measured too (variants interleaved, each scenario once per variant after one warm-up
run per variant), since virtual-time runs are bound by computation. Prints one JSON object on the last line.

    .venv/bin/python bench/determinism.py [SCENARIO.toml ...] [--seeds 0-1] [--planner dcf2]
                                          [--variants NAME ...] [--reference default]
    .venv/bin/python bench/determinism.py --cycles 2000 --variants default portable   # the planner's cost
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from controller.experiments.sweep import parse_seeds

ROOT = Path(__file__).resolve().parents[1]
PAPER = sorted((ROOT / "scenarios").glob("paper-*.toml"))
ABOVE_BASELINE = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
VARIANTS: dict[str, dict[str, str]] = {
    "default": {},
    "numpy-baseline": {"NPY_DISABLE_CPU_FEATURES": ABOVE_BASELINE},
    "numba-generic": {"NUMBA_CPU_NAME": "generic"},
    "libm-no-fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
    "blas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
}
PORTABLE = {"NPY_DISABLE_CPU_FEATURES": f"{ABOVE_BASELINE} AVX AVX2 FMA3 F16C AVX512F AVX512CD AVX512_SKX AVX512_CLX "
                                        "AVX512_CNL", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4",
            **VARIANTS["blas-prescott"]}  # what `make demo` and `make seeds` set (Makefile PORTABLE)
VARIANTS["portable"] = PORTABLE
VARIANTS["portable-numba-generic"] = {**PORTABLE, **VARIANTS["numba-generic"]}


def run_once(scenario: Path, seed: int, planner: str, env: dict[str, str], out: Path) -> tuple[str, float]:
    """One virtual-time run in a fresh process: (sha256 of trajectories.csv, wall seconds)."""
    cmd = [sys.executable, "-m", "controller", "run", str(scenario), "--virtual-time", "--seed", str(seed),
           "--planner", planner, "--out", str(out)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env={**os.environ, **env}, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr[-400:]}")
    return hashlib.sha256((out / "trajectories.csv").read_bytes()).hexdigest(), wall


CYCLE_CODE = """
import os, statistics
os.sched_setaffinity(0, {0})
from bench.planner import _cycle_times
from controller.planner import PlannerConfig
_cycle_times(PlannerConfig(), 50)
print(statistics.median(_cycle_times(PlannerConfig(), CYCLES)) * 1e3)
"""


def cycle_ms(env: dict[str, str], cycles: int) -> float:
    """Median wall ms of one planner cycle (``bench/planner.py``'s synthetic sonar), one core, in a fresh
    process with ``env``."""
    p = subprocess.run([sys.executable, "-c", CYCLE_CODE.replace("CYCLES", str(cycles))], cwd=ROOT,
                       env={**os.environ, **env}, capture_output=True, text=True, check=True)
    return float(p.stdout.split()[-1])


def speed(names: list[str], rounds: int, cycles: int) -> dict[str, Any]:
    """Planner cycle time per variant, the variants alternating ``rounds`` times (medians of the rounds)."""
    got: dict[str, list[float]] = {v: [] for v in names}
    for _ in range(rounds):
        for v in names:
            got[v].append(cycle_ms(VARIANTS[v], cycles))
    med = {v: statistics.median(x) for v, x in got.items()}
    return {"cycle_ms_median": {v: round(m, 4) for v, m in med.items()},
            "cycle_ratio_to_reference": {v: round(med[v] / med[names[0]], 3) for v in names[1:]},
            "rounds": rounds, "cycles": cycles}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", type=Path, default=PAPER)
    ap.add_argument("--seeds", type=parse_seeds, default=[0])
    ap.add_argument("--planner", choices=("dcf2", "dvsf2"), default="dcf2")
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS)[:5])
    ap.add_argument("--reference", choices=sorted(VARIANTS), default="default",
                    help="the variant the others are compared with")
    ap.add_argument("--cycles", type=int, default=0,
                    help="instead of runs: time this many planner cycles per process, variants alternating")
    ap.add_argument("--rounds", type=int, default=5, help="with --cycles: processes per variant")
    args = ap.parse_args()
    ref = args.reference
    names = [ref, *[v for v in args.variants if v != ref]]
    if args.cycles:
        print(json.dumps({"machine": f"{platform.machine()} {os.cpu_count()} cores",
                          **speed(names, args.rounds, args.cycles)}))
        return
    digests: dict[str, dict[str, str]] = {v: {} for v in names}
    walls: dict[str, float] = dict.fromkeys(names, 0.0)
    with tempfile.TemporaryDirectory(prefix="dcf2-determinism-") as tmp:
        for v in names:  # warm-up: numba compiles (or loads) the kernels for this variant's CPU name once
            run_once(args.scenarios[0], args.seeds[0], args.planner, VARIANTS[v], Path(tmp) / "warm" / v)
        for sc in args.scenarios:
            for seed in args.seeds:
                key = f"{sc.stem}/{seed}"
                for v in names:
                    digest, wall = run_once(sc, seed, args.planner, VARIANTS[v], Path(tmp) / v / key)
                    digests[v][key] = digest
                    walls[v] += wall
                same = [v for v in names if digests[v][key] == digests[ref][key]]
                print(f"{key}: same as {ref}: {', '.join(same)}", file=sys.stderr, flush=True)
    runs = len(digests[ref])
    differ = {v: sorted(k for k in digests[v] if digests[v][k] != digests[ref][k]) for v in names[1:]}
    print(json.dumps({
        "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.processor() or platform.platform()}",
        "planner": args.planner, "reference": ref, "runs_per_variant": runs,
        "runs_differing_from_reference": {v: len(d) for v, d in differ.items()},
        "differing": differ,
        "wall_s": {v: round(w, 1) for v, w in walls.items()},
        "wall_ratio_to_reference": {v: round(walls[v] / walls[ref], 3) for v in names[1:]},
    }))


if __name__ == "__main__":
    main()
