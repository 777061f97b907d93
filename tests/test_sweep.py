"""``controller sweep``: planner settings from presets and overrides, the grid, the statistics, and the whole
sweep through the command line on a process pool and on a Dask LocalCluster (the same table, row for row),
resumed without re-running what is done."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.experiments.sweep import Grid, SweepError, load_grid, parse_seeds, planner_settings
from controller.experiments.sweep_stats import paired_difference, paired_metric, variant_of, wilson
from controller.planner import PRESETS

ROOT = Path(__file__).resolve().parents[1]
FIG2A = ROOT / "scenarios" / "paper-fig2a.toml"


def test_planner_settings_from_preset_and_sets() -> None:
    assert planner_settings(None, []) == ()
    pairs = planner_settings(None, ["evasion.enabled=false", "robot.v_max=0.3", "fixed_params=3,1.5,10,5,0.25"])
    assert pairs == (("evasion.enabled", "false"), ("robot.v_max", "0.3"), ("fixed_params", "3,1.5,10,5,0.25"))
    assert planner_settings("paper", ["bounds.lower=1,1,1,1,0.1"]) == (("bounds.lower", "1,1,1,1,0.1"),)


@pytest.mark.parametrize(("preset", "sets", "message"), [
    ("paperish", [], "preset: unknown preset 'paperish'"),
    (None, ["no_such_key=1"], "unknown planner setting"),
    (None, ["evasion"], "KEY=VALUE"),
    (None, ["evasion.enabled=maybe"], "--set evasion.enabled: expected true or false"),
    (None, ["robot.v_max=fast"], "--set robot.v_max"),
    (None, ["fixed_params=100,1,1,1,0.1"], "fixed_params must be five values inside the PSO bounds"),
])
def test_planner_settings_errors_name_the_item(preset: str | None, sets: list[str], message: str) -> None:
    with pytest.raises(SweepError, match=message):
        planner_settings(preset, sets)


def test_parse_seeds() -> None:
    assert parse_seeds("0-3,7, 9-10") == [0, 1, 2, 3, 7, 9, 10]
    with pytest.raises(SweepError, match="seeds"):
        parse_seeds("a-b")
    with pytest.raises(SweepError, match="runs backwards"):
        parse_seeds("19-10")
    with pytest.raises(SweepError, match="the grid has none"):
        Grid((FIG2A,), seeds=()).cells()


def test_grid_file_and_cells(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text(f'[sweep]\nscenarios = ["{FIG2A}"]\nplanners = ["dcf2", "dvsf2"]\nseeds = "3-4"\n'
                    'overrides = [[], ["evasion.enabled=false"]]\nworlds = ["fixed", "perturbed"]\n')
    cells = Grid(**load_grid(grid)).cells()
    assert len(cells) == 2 * 2 * 2 * 2
    assert cells[0].key == ("paper-fig2a", "dcf2", "", "", "fixed", "3")
    assert cells[-1].key == ("paper-fig2a", "dvsf2", "", "evasion.enabled=false", "perturbed", "4")
    with pytest.raises(SweepError, match="world: 'shaken'"):
        Grid((FIG2A,), worlds=("shaken",)).cells()
    grid.write_text("[sweep]\nplanets = []\n")
    with pytest.raises(SweepError, match="unknown keys"):
        load_grid(grid)
    with pytest.raises(SweepError, match="planner: unknown"):
        Grid((FIG2A,), planners=("dwa",)).cells()


def test_wilson_interval() -> None:
    r = wilson(8, 10)  # the textbook value: 0.490 - 0.943
    assert r.rate == 0.8 and r.low == pytest.approx(0.4902, abs=1e-3) and r.high == pytest.approx(0.9433, abs=1e-3)
    assert wilson(0, 20).low == 0.0 and wilson(20, 20).high == pytest.approx(1.0)


def test_paired_difference_is_seeded_and_paired() -> None:
    a = {i: i % 4 != 0 for i in range(40)}  # 30 of 40
    b = {i: i % 2 == 0 for i in range(40)}  # 20 of 40
    p1, p2 = paired_difference(a, b), paired_difference(a, b)
    assert p1 == p2 and p1 is not None
    assert p1.pairs == 40 and p1.mean == pytest.approx(0.25)
    assert p1.low < 0.25 < p1.high and p1.a_only == 20 and p1.b_only == 10
    same = paired_difference(a, a)
    assert same is not None and (same.mean, same.low, same.high) == (0.0, 0.0, 0.0)
    assert paired_difference({1: True}, {2: True}) is None


def _sweep(out: Path, planners: list[str], *where: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "controller", "sweep", str(FIG2A), "--planner", *planners, "--seeds", "7",
           "--out", str(out), "--quiet", *where]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=ROOT)


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "runs.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.timeout(300)
def test_sweep_on_a_pool_and_on_dask_give_one_table(tmp_path: Path) -> None:
    pool, dask = tmp_path / "pool", tmp_path / "dask"
    first = _sweep(pool, ["dvsf2"], "--jobs", "2")
    assert first.returncode == 0, first.stderr
    assert "1 runs (1 run now), 1 rows" in first.stdout
    before = _rows(pool)
    again = _sweep(pool, ["dcf2", "dvsf2"], "--jobs", "2")  # resumed: the dvsf2 cell is not run again
    assert again.returncode == 0, again.stderr
    assert "2 runs (1 run now), 2 rows" in again.stdout
    rows = _rows(pool)
    assert [(r["planner"], r["seed"]) for r in rows] == [("dcf2", "7"), ("dvsf2", "7")]  # grid order
    assert rows[1] == before[0]
    on_dask = _sweep(dask, ["dcf2", "dvsf2"], "--dask", "local:2")
    assert on_dask.returncode == 0, on_dask.stderr
    assert _rows(dask) == rows
    summary = (pool / "summary.md").read_text()
    assert "| paper-fig2a | dcf2 |" in summary and "Paired differences" in summary
    assert (pool / "summary.png").stat().st_size > 1000


def test_sweep_bad_grid_exits_2_with_one_line(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "controller", "sweep", str(FIG2A), "--preset", "nope", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2
    known = ", ".join(PRESETS)
    assert r.stderr.strip().splitlines() == [f"error: preset: unknown preset 'nope' (known: {known})"]


def test_paired_metric_counts_the_lower_values_and_tests_their_signs() -> None:
    a = {i: float(i) for i in range(30)}
    b = {i: i + (1.0 if i < 25 else -1.0) for i in range(30)}  # a lower in 25 pairs, higher in 5
    p = paired_metric(a, b)
    assert p is not None and p.pairs == 30 and p.mean == pytest.approx(-20 / 30)
    assert (p.a_lower, p.b_lower) == (25, 5) and p.low < p.mean < p.high < 0
    assert p.sign_p == pytest.approx(0.000325, rel=0.01)  # binomial(30, 1/2): P(<= 5 or >= 25)
    same = paired_metric(a, a)
    assert same is not None and (same.mean, same.sign_p, same.a_lower) == (0.0, 1.0, 0)
    assert paired_metric({1: 1.0}, {2: 1.0}) is None


def test_a_perturbed_world_is_part_of_the_variant() -> None:
    row = {"planner": "dvsf2", "preset": "", "overrides": "pso.particles=8", "world": "perturbed"}
    assert variant_of(row) == "dvsf2 pso.particles=8 world=perturbed"
    assert variant_of({**row, "world": "fixed"}) == "dvsf2 pso.particles=8"


def test_a_fault_is_a_factor_of_the_grid(tmp_path: Path) -> None:
    """``faults.KEY=VALUE`` overrides set the world's faults (``[faults]``), not the planner's settings: a cell
    whose motors stall for the whole run reaches nothing, the same cell without the fault reaches its goal."""
    from controller.experiments.sweep import fault_table, run_cell, with_fault_overrides
    from emulator.scenario import load_scenario

    assert planner_settings(None, ["faults.link_delay_ms=100", "evasion.enabled=false"]) == (
        ("evasion.enabled", "false"),)
    assert fault_table(["faults.link_delay_ms=100", "faults.sonar_dead=[0, 7]", "faults.sonar_stuck={3 = 0.5}",
                        "robot.v_max=0.3"]) == {"link_delay_ms": 100, "sonar_dead": [0, 7], "sonar_stuck": {"3": 0.5}}
    sc = with_fault_overrides(load_scenario(FIG2A), ["faults.link_delay_ms=100", "faults.link_jitter_ms=50"])
    assert (sc.faults.link_delay_s, sc.faults.link_jitter_s) == (0.1, 0.05)
    again = with_fault_overrides(sc, ["faults.link_jitter_ms=20"])  # on top of the scenario's own table
    assert (again.faults.link_delay_s, again.faults.link_jitter_s) == (0.1, 0.02)
    cells = Grid((FIG2A,), overrides=((), ("faults.motor_stall=[0, 1000]",)), seeds=(3,)).cells()
    free, stalled = (run_cell(c) for c in cells)
    assert free[0]["reached"] == "true" and free[0]["overrides"] == ""
    assert stalled[0]["reached"] == "false" and float(stalled[0]["path_length_m"]) < 0.01
    assert stalled[0]["overrides"] == "faults.motor_stall=[0, 1000]"


@pytest.mark.parametrize(("sets", "message"), [
    (["faults.link_delay_ms=-1"], "--set faults.link_delay_ms: "),
    (["faults.no_such_fault=1"], "--set faults.no_such_fault: unknown key"),
    (["faults.link_stall=[2"], "--set faults.link_stall: '\\[2' is not a value"),
    (["faults.sonar_dead=[99]"], "--set faults.sonar_dead: transducer 99 does not exist"),
])
def test_a_bad_fault_override_is_named_before_any_run(sets: list[str], message: str) -> None:
    with pytest.raises(SweepError, match=message):
        Grid((FIG2A,), overrides=(tuple(sets),), seeds=(0,)).cells()


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.add(int(stat.parent.name))
    return kids


def _alive(pids: set[int]) -> set[int]:
    return {p for p in pids if Path(f"/proc/{p}").exists() and "Z" not in Path(f"/proc/{p}/stat").read_text()
            .rsplit(")", 1)[1].split()[0]}


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.timeout(120)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_sweep_leaves_no_worker_behind(tmp_path: Path, sig: signal.Signals) -> None:
    cmd = [sys.executable, "-m", "controller", "sweep", str(FIG2A), "--planner", "dcf2", "--seeds", "0-39",
           "--jobs", "2", "--out", str(tmp_path), "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "runs.csv").exists() or len((tmp_path / "runs.csv").read_text().splitlines()) < 2:
            assert time.monotonic() < deadline and proc.poll() is None, "the sweep did not start"
            time.sleep(0.2)
        workers = _children(proc.pid)
        assert len(workers) >= 2  # the two workers (and the pool's resource tracker)
        proc.send_signal(sig)  # to the sweep alone, not to its process group
        proc.wait(timeout=30)
        deadline = time.monotonic() + 5
        while _alive(workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(workers), f"workers left running after {sig.name}"
    finally:
        proc.kill()
        proc.wait()
