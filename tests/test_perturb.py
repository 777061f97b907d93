"""emulator.perturb: a seed's jittered starts, sonar noise and odometry mode."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from emulator.odometry import OdomErrorMode
from emulator.perturb import PERTURBED, Perturbation, perturbed_scenario
from emulator.scenario import ScenarioError, check_placement, load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.mark.parametrize("name", ["paper-fig4a", "paper-fig5", "paper-fig6"])
def test_same_seed_same_starts_within_the_bounds(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    a = perturbed_scenario(sc, PERTURBED, 7)
    assert a == perturbed_scenario(sc, PERTURBED, 7)
    assert a.robots != perturbed_scenario(sc, PERTURBED, 8).robots
    for r0, r1 in zip(sc.robots, a.robots, strict=True):
        assert r0.start != r1.start and r0.goal == r1.goal
        assert abs(r1.start[0] - r0.start[0]) <= PERTURBED.start_xy_m
        assert abs(r1.start[1] - r0.start[1]) <= PERTURBED.start_xy_m
        assert abs(r1.start[2] - r0.start[2]) <= PERTURBED.start_heading_rad
    assert a.odom_error_mode is OdomErrorMode.RANDOM_INIT
    check_placement(a)


def test_no_perturbation_keeps_the_scenario() -> None:
    sc = load_scenario(SCENARIOS / "paper-fig5.toml")
    assert perturbed_scenario(sc, Perturbation(), 3) == sc


def _tight(gap: float) -> dict[str, object]:
    """A robot whose start is ``gap`` m clear of a wall on either side (a P3-DX's radius is 0.25 m)."""
    walls = [{"shape": "box", "center": [0.0, side * (0.25 + gap + 0.5)], "size": [8.0, 1.0]} for side in (1, -1)]
    return {"name": "tight", "time_limit_s": 10.0,
            "robots": [{"name": "r1", "start": [0.0, 0.0, 0.0], "goal": [3.0, 0.0]}], "obstacles": walls}


def test_a_start_that_would_overlap_is_drawn_again() -> None:
    sc = parse_scenario(_tight(0.02), Path("tight.toml"))  # 2 cm clear: some draws of +-3 cm overlap
    for seed in range(20):
        check_placement(perturbed_scenario(sc, PERTURBED, seed))


def test_no_free_start_is_a_scenario_error() -> None:
    sc = parse_scenario(_tight(0.0005), Path("tight.toml"))
    squeezed = Perturbation(start_xy_m=0.5, start_heading_rad=math.radians(1.0))
    with pytest.raises(ScenarioError, match="no free start"):
        perturbed_scenario(sc, squeezed, 0)


@pytest.mark.timeout(300)
def test_a_perturbed_world_gives_a_fixed_planner_one_run_per_seed() -> None:
    from controller.experiments.sweep import Cell, run_cell

    path = str(SCENARIOS / "paper-fig2a.toml")

    def rows(world: str, seed: int) -> list[dict[str, str]]:
        return run_cell(Cell("paper-fig2a", path, "dvsf2", None, (), seed, world))

    fixed = [{k: v for k, v in r.items() if k != "seed"} for r in rows("fixed", 1) + rows("fixed", 2)]
    assert fixed[0] == fixed[1]  # no random choice anywhere: every seed the same run
    a, b = rows("perturbed", 1), rows("perturbed", 2)
    assert a == rows("perturbed", 1)
    assert a[0]["path_length_m"] != b[0]["path_length_m"]
    assert a[0]["straight_line_m"] != fixed[0]["straight_line_m"]  # the start moved
