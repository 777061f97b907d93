"""bench/compare_crowds.py: the crowd grid and its document."""

from __future__ import annotations

from pathlib import Path

from bench.compare_crowds import SCENES, crowd_grids, write_crowd_doc
from controller.experiments.sweep import COLUMNS


def _row(planner: str, seed: int, robot: str, time_s: float | None, contact: str = "", clean: bool = True
         ) -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "")
    reached = time_s is not None
    row.update(scenario="eight-robot-circle", planner=planner, preset=planner if planner != "orca" else
               "perfect-state", overrides="robot.sensors=sonar" if planner != "orca" else "", world="perturbed",
               seed=str(seed), robot=robot, success="true" if clean else "false",
               reached="true" if reached else "false", time_to_goal_s="" if time_s is None else str(time_s),
               path_length_m="3.3", straight_line_m="3.0", min_clearance_m="", collisions="1" if contact else "0",
               contacts=contact, turning_rad_per_m="1.0", jerk_rms_mps3="0.2", stopped_s="2.0",
               sim_time_s="60.0")
    return row


def test_every_scene_runs_both_planners_on_the_sonar_and_every_seed() -> None:
    seeds = tuple(range(80, 90))
    grids = crowd_grids(SCENES, seeds)
    assert len(grids) == 2 * len(SCENES) == 16
    assert all(g.overrides == (("robot.sensors=sonar",),) and g.worlds == ("perturbed",) for g in grids)
    big = [g for g in grids if g.scenarios[0].stem == "circle-swap-32"]
    assert {g.planners[0] for g in big} == {"dcf2", "mppi"}
    assert all(g.seeds == seeds for g in grids)
    assert all(p.exists() for p in SCENES)


def test_the_document_counts_clean_runs_and_runs_home(tmp_path: Path) -> None:
    # dcf2: seed 0 a contact between robots, seed 1 a robot timed out; mppi clean and 10 s faster; ORCA clean
    table = [_row("dcf2", s, r, None if (s, r) == (1, "r2") else 50.0, "robot" if s == 0 else "",
                  s > 1) for s in range(4) for r in ("r1", "r2")]
    table += [_row("mppi", s, r, 40.0) for s in range(4) for r in ("r1", "r2")]
    table += [_row("orca", s, r, 30.0) for s in range(4) for r in ("r1", "r2")]
    doc = tmp_path / "comparison-crowds.md"
    totals = write_crowd_doc(doc, table, "0-3", "python bench/compare.py --crowds --seeds 0-3")
    assert totals == {"dcf2, sonar": [2, 4], "mppi, sonar": [4, 4], "ORCA (perfect state, holonomic)": [4, 4]}
    text = doc.read_text()
    assert "| eight-robot-circle | dcf2, sonar | 4 | 2 | 3 | 1 |" in text
    assert "| eight-robot-circle | mppi, sonar | 4 | 4 | 4 | 0 |" in text
    assert "| eight-robot-circle | mppi, sonar | 4/4 | 0 (0 / 0 / 0) | 40.00 | 1.10 | 1.00 | 0.20 | 2.00 | – |" in text
    paired = text.split("## dcf2 against each other planner")[1]
    # 7 robot pairs (r2 of seed 1 did not arrive with dcf2), dcf2 10 s slower in each
    assert "| mppi, sonar | eight-robot-circle | -50.0 pp (" in paired and "| 7 | +10.00 (+10.00 – +10.00) |" in paired
