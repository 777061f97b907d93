"""A grid of scenario runs on virtual time, on a process pool or a Dask cluster (what ``controller sweep`` runs).

The grid is scenarios × planners × presets × setting overrides × seeds (``Grid``), from a TOML file
(``--grid``, ``load_grid``) or the command line. Every cell is one ``controller.experiments.runner.run_scenario`` on
virtual time (``arcos.virtual``: real loopback TCP, a clock that jumps when everyone waits), so a cell gives
the same rows wherever it runs. Cells run as tasks of a local ``ProcessPoolExecutor`` (``--jobs``), or of a
Dask cluster through ``distributed.Client.get_executor`` (``--dask local:N`` starts a ``LocalCluster`` of N
single-threaded worker processes on 127.0.0.1, ``--dask tcp://HOST:PORT`` uses a running scheduler).

``OUT/runs.csv`` has one row per robot per run (``COLUMNS``; ``OUT/runs.parquet`` too where pyarrow is
installed). Rows are appended as cells finish, so an interrupted sweep keeps what it has done, and cells
already in the table are skipped when the sweep is run again; at the end the table is rewritten in grid
order. ``OUT/summary.md`` and ``OUT/summary.png`` come from ``controller.experiments.sweep_stats``. The pool's
workers end with the sweep: killed with it (SIGTERM, SIGKILL) they notice within ``PARENT_POLL_S`` and exit, and an
interrupted sweep (Ctrl-C, an error) terminates them, so no worker runs on with a cell whose rows go nowhere.
"""

from __future__ import annotations

import contextlib
import csv
import logging
import multiprocessing
import os
import threading
import time
import tomllib
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controller.experiments.scenario_files import scenario_files
from controller.planner import SettingsError, planner_factory
from controller.planner.overrides import parse_set, resolve

if TYPE_CHECKING:
    from controller.experiments.runner import Scenario

__all__ = ["COLUMNS", "Cell", "Grid", "SweepError", "as_text", "fault_table", "load_grid", "parse_seeds",
           "planner_settings", "run_cell", "run_sweep", "with_fault_overrides"]

COLUMNS = ("scenario", "planner", "preset", "overrides", "world", "seed", "robot", "success", "reached",
           "time_to_goal_s", "path_length_m", "straight_line_m", "min_clearance_m", "min_robot_separation_m",
           "collisions", "contacts", "turning_rad_per_m", "jerk_rms_mps3", "stopped_s", "sim_time_s")
KEY = ("scenario", "planner", "preset", "overrides", "world", "seed")  # one cell
# a cell's world: as the scenario file gives it, or perturbed by the seed (controller.experiments.runner.PERTURBED)
WORLDS = ("fixed", "perturbed")


class SweepError(ValueError):
    """A bad grid: one line naming what is wrong."""


def parse_seeds(text: str) -> list[int]:
    """``0-19``, ``3,5,8`` or a mix (``0-4,9``)."""
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.strip().partition("-")
        try:
            first, last = int(a), int(b or a)
        except ValueError:
            raise SweepError(f"seeds: want A-B, A,B,C or a mix, got {text!r}") from None
        if last < first:
            raise SweepError(f"seeds: {part.strip()!r} runs backwards (want A-B with A <= B)")
        out.extend(range(first, last + 1))
    return out


FAULTS = "faults."  # the prefix of an override that sets a fault of the world, not a planner setting


def planner_settings(preset: str | None, sets: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """``KEY=VALUE`` overrides as pairs for ``RunOptions.overrides``, checked against the preset (the dcf2
    settings without one): SweepError naming the bad item (``controller.planner.overrides``). The
    ``faults.*`` ones are the world's (``fault_table``), not the planner's."""
    try:
        pairs = tuple(p for p in (parse_set(text) for text in sets) if not p[0].startswith(FAULTS))
        resolve(preset or "dcf2", dict(pairs))
    except SettingsError as e:
        raise SweepError(f"--set {e}" if e.key != "preset" else str(e)) from None
    return pairs


def fault_table(sets: Sequence[str]) -> dict[str, Any]:
    """The ``faults.KEY=VALUE`` overrides as a ``[faults]`` table: each value read as a TOML value
    (``faults.link_delay_ms=100``, ``faults.sonar_dead=[0,7]``, ``faults.link_stall=[2,1]``); SweepError naming a
    value that is not one."""
    table: dict[str, Any] = {}
    for text in sets:
        key, _, value = text.partition("=")
        key = key.strip()
        if not key.startswith(FAULTS):
            continue
        try:
            table[key.removeprefix(FAULTS)] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise SweepError(f"--set {key}: {value.strip()!r} is not a value of a [faults] table "
                             "(a number, [a, b] or {3 = 0.5})") from None
    return table


def with_fault_overrides(scenario: Scenario, sets: Sequence[str]) -> Scenario:
    """The scenario with the cell's ``faults.*`` overrides on its ``[faults]`` table, checked (SweepError)."""
    from controller.experiments.runner import ScenarioError, with_faults  # the emulator's, through the runner

    table = fault_table(sets)
    if not table:
        return scenario
    try:
        return with_faults(scenario, table)
    except ScenarioError as e:
        raise SweepError(f"--set faults.{e.key.removeprefix('faults.')}: {e.reason}") from None


@dataclass(frozen=True, slots=True)
class Cell:
    """One run of the grid."""

    scenario: str  # the scenario's name
    path: str  # its file
    planner: str
    preset: str | None
    overrides: tuple[str, ...]
    seed: int
    world: str = "fixed"  # a key of WORLDS

    @property
    def key(self) -> tuple[str, ...]:
        return (self.scenario, self.planner, self.preset or "", " ".join(self.overrides), self.world,
                str(self.seed))


@dataclass(frozen=True, slots=True)
class Grid:
    """Scenario files × planners × presets × override sets × worlds × seeds."""

    scenarios: tuple[Path, ...]
    planners: tuple[str, ...] = ("dcf2",)
    presets: tuple[str | None, ...] = (None,)
    overrides: tuple[tuple[str, ...], ...] = ((),)
    seeds: tuple[int, ...] = tuple(range(20))
    worlds: tuple[str, ...] = ("fixed",)

    def cells(self) -> list[Cell]:
        """Every cell, in grid order (scenario, planner, preset, overrides, world, seed); checks the settings."""
        from controller.experiments.runner import load_scenario  # the runner and numba load when cells are made

        for planner in self.planners:
            try:
                planner_factory(planner)
            except ValueError as e:
                raise SweepError(f"planner: {e}") from None
        for preset in self.presets:
            for sets in self.overrides:
                planner_settings(preset, sets)
        if not self.seeds:
            raise SweepError("seeds: the grid has none")
        for world in self.worlds:
            if world not in WORLDS:
                raise SweepError(f"world: {world!r} is not one of {', '.join(WORLDS)}")
        out = []
        for path in self.scenarios:
            scenario = load_scenario(path)
            name = scenario.name
            for sets in self.overrides:
                with_fault_overrides(scenario, sets)
            out += [Cell(name, str(path), pl, pr, ov, s, w) for pl in self.planners for pr in self.presets
                    for ov in self.overrides for w in self.worlds for s in self.seeds]
        return out


def load_grid(path: Path) -> dict[str, Any]:
    """A grid file's ``[sweep]`` table as keyword arguments of ``Grid`` (paths relative to the file):
    ``scenarios`` (files or folders), ``planners``, ``presets``, ``seeds`` ("0-19" or a list),
    ``overrides`` (a list of lists of "KEY=VALUE"), ``worlds`` ("fixed", "perturbed")."""
    try:
        table = tomllib.loads(path.read_text()).get("sweep")
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise SweepError(f"{path}: {e}") from None
    if not isinstance(table, dict):
        raise SweepError(f"{path}: no [sweep] table")
    unknown = set(table) - {"scenarios", "planners", "presets", "seeds", "overrides", "worlds"}
    if unknown:
        raise SweepError(f"{path}: [sweep] has unknown keys {sorted(unknown)}")
    out: dict[str, Any] = {}
    if "scenarios" in table:
        out["scenarios"] = scenario_files([path.parent / s for s in table["scenarios"]])
    for key in ("planners", "presets", "worlds"):
        if key in table:
            out[key] = tuple(table[key])
    if "seeds" in table:
        seeds = table["seeds"]
        out["seeds"] = tuple(parse_seeds(seeds) if isinstance(seeds, str) else [int(s) for s in seeds])
    if "overrides" in table:
        out["overrides"] = tuple(tuple(str(x) for x in sets) for sets in table["overrides"])
    return out


def as_text(v: object) -> str:
    """A value as ``runs.csv`` writes it: empty for None, true/false, floats to 6 decimals."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(round(v, 6))
    return str(v)


def run_cell(cell: Cell) -> list[dict[str, str]]:
    """Run one cell on virtual time (in a worker process); one row per robot, every value a string."""
    from controller.experiments.runner import PERTURBED, RunOptions, load_scenario, run_blocking

    scenario = with_fault_overrides(load_scenario(Path(cell.path)), cell.overrides)
    opts = RunOptions(planner=cell.planner, seed=cell.seed, progress=False, virtual_time=True, preset=cell.preset,
                      overrides=planner_settings(cell.preset, cell.overrides),
                      perturbation=PERTURBED if cell.world == "perturbed" else None)
    metrics, rec = run_blocking(scenario, opts)
    robots = {r.name for r in scenario.robots}
    movers = {m.name for m in scenario.movers}
    rows = []
    for r in metrics.robots:
        kinds = sorted({"robot" if c.other in robots else "mover" if c.other in movers else "static"
                        for c in rec.contacts if c.robot == r.name})
        values = dict(zip(KEY, cell.key, strict=True))
        values.update(robot=r.name, success=as_text(metrics.success), reached=as_text(r.reached),
                      time_to_goal_s=as_text(r.time_to_goal_s), path_length_m=as_text(r.path_length_m),
                      straight_line_m=as_text(r.straight_line_m), min_clearance_m=as_text(r.min_clearance_m),
                      min_robot_separation_m=as_text(r.min_robot_separation_m), collisions=as_text(r.collisions),
                      contacts="+".join(kinds), turning_rad_per_m=as_text(r.turning_rad_per_m),
                      jerk_rms_mps3=as_text(r.jerk_rms_mps3), stopped_s=as_text(r.stopped_s),
                      sim_time_s=as_text(metrics.sim_time_s))
        rows.append(values)
    return rows


def read_table(path: Path) -> list[dict[str, str]]:
    """The rows of a ``runs.csv`` (none when it does not exist); SweepError when its columns differ."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise SweepError(f"{path}: not a sweep table (columns {reader.fieldnames})")
        return list(reader)


def cell_key(row: dict[str, str]) -> tuple[str, ...]:
    return tuple(row[k] for k in KEY)


#: how often a pool worker checks that the sweep that started it is still there
PARENT_POLL_S = 0.5


def _exit_with_parent(parent: int) -> None:
    """A pool worker's initializer: a daemon thread ends the worker once its parent ``parent`` is gone (the
    worker is then re-parented, so ``os.getppid`` changes), whatever cell it is running."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


@contextlib.contextmanager
def _local_pool(jobs: int) -> Iterator[Executor]:
    """``jobs`` spawned workers that die with this process; on an exception the running cells are abandoned:
    the workers are terminated rather than waited for."""
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        workers = list(getattr(pool, "_processes", {}).values())  # the pool has no public terminate before 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for w in workers:
            w.terminate()
        raise
    pool.shutdown(wait=True)


@contextlib.contextmanager
def executor(jobs: int, dask: str | None) -> Iterator[Executor]:
    """A process pool of ``jobs`` workers, or a Dask cluster's executor (``local:N`` or a scheduler address)."""
    if dask is None:
        with _local_pool(jobs) as pool:
            yield pool
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("--dask needs the 'distributed' package: pip install 'dcf2[dask]'") from None
    with contextlib.ExitStack() as stack:
        if dask.startswith("local:"):
            logging.getLogger("distributed").setLevel(logging.ERROR)  # the in-process scheduler's chatter
            try:
                n = int(dask.removeprefix("local:"))
            except ValueError:
                raise SweepError(f"--dask local:N wants a number of workers, got {dask!r}") from None
            cluster = stack.enter_context(LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))  # type: ignore[no-untyped-call]
        else:
            client = stack.enter_context(Client(dask, timeout=30))  # type: ignore[no-untyped-call]
        yield client.get_executor(pure=False)


def _pending(grid: Grid, table: list[dict[str, str]]) -> tuple[list[Cell], list[Cell]]:
    cells = grid.cells()
    done = {cell_key(r) for r in table}
    return cells, [c for c in cells if c.key not in done]


def run_sweep(grid: Grid, out: Path, *, jobs: int = 2, dask: str | None = None, progress: bool = True
              ) -> tuple[list[dict[str, str]], int]:
    """Run every cell not yet in ``out/runs.csv``; returns the whole table in grid order and how many cells
    were run now."""
    from tqdm import tqdm

    from controller.experiments.sweep_stats import write_summary

    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "runs.csv"
    table = read_table(csv_path)
    cells, todo = _pending(grid, table)
    with csv_path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if not table:
            writer.writeheader()
        if todo:
            with executor(jobs, dask) as ex, tqdm(total=len(todo), unit="run", disable=not progress,
                                                 desc=f"sweep ({len(cells) - len(todo)} done before)") as bar:
                futures: list[Future[list[dict[str, str]]]] = [ex.submit(run_cell, c) for c in todo]
                for fut in as_completed(futures):
                    rows = fut.result()
                    writer.writerows(rows)
                    f.flush()
                    table += rows
                    bar.update(1)
    order = {c.key: i for i, c in enumerate(cells)}
    table.sort(key=lambda r: order.get(cell_key(r), len(order)))  # stable: robots keep their order
    write_table(csv_path, table)
    write_summary(out, table)
    return table, len(todo)


def write_table(csv_path: Path, table: list[dict[str, str]]) -> None:
    """``runs.csv`` (rewritten whole), and ``runs.parquet`` beside it where pyarrow is installed."""
    tmp = csv_path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(table)
    tmp.replace(csv_path)
    try:
        from pyarrow import csv as pa_csv
        from pyarrow import parquet
    except ImportError:
        return
    parquet.write_table(pa_csv.read_csv(csv_path), csv_path.with_suffix(".parquet"))
