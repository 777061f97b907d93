"""bench/compare_faults.py: the fault grid and its document."""

from __future__ import annotations

from pathlib import Path

from bench.compare import PAPER
from bench.compare_faults import FAULTS, PLANNERS, fault_grids, write_fault_doc
from controller.experiments.sweep import COLUMNS


def _row(scenario: str, sets: tuple[str, ...], seed: int, time_s: float | None, contact: str = "",
         clean: bool = True) -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "")
    row.update(scenario=scenario, planner="dcf2", preset="dcf2", overrides=" ".join(sets), world="perturbed",
               seed=str(seed), robot="r1", success="true" if clean else "false",
               reached="false" if time_s is None else "true", time_to_goal_s="" if time_s is None else str(time_s),
               path_length_m="3.3", straight_line_m="3.0", collisions="1" if contact else "0", contacts=contact,
               sim_time_s="60.0")
    return row


def test_every_planner_meets_every_fault_on_the_paper_scenarios() -> None:
    grids = fault_grids((80, 81))
    assert len(grids) == len(PLANNERS) == 3
    assert all(g.scenarios == PAPER and g.worlds == ("perturbed",) and g.seeds == (80, 81) for g in grids)
    assert all(g.overrides == tuple(sets for _label, sets in FAULTS) for g in grids)
    assert FAULTS[0] == ("none", ())
    assert {(g.planners, g.presets) for g in grids} == {(("dcf2",), ("dcf2",)), (("dcf2",), ("dvsf2",)),
                                                        (("mppi",), ("mppi",))}


def test_the_document_pairs_each_fault_with_the_runs_without(tmp_path: Path) -> None:
    delay = FAULTS[2][1]
    # two scenarios × four seeds; with the delay seed 0 of fig2a touches a mover, seed 1 of fig2b times out,
    # and every robot that arrives is 2 s slower
    table = [_row(sc, (), s, 10.0) for sc in ("paper-fig2a", "paper-fig2b") for s in range(4)]
    table += [_row(sc, delay, s, None if (sc, s) == ("paper-fig2b", 1) else 12.0,
                   "mover" if (sc, s) == ("paper-fig2a", 0) else "", (sc, s) not in {("paper-fig2a", 0),
                                                                                  ("paper-fig2b", 1)})
              for sc in ("paper-fig2a", "paper-fig2b") for s in range(4)]
    doc = tmp_path / "comparison-faults.md"
    totals = write_fault_doc(doc, table, "0-3", "python bench/compare.py --faults --seeds 0-3")
    assert totals["dcf2, none"] == [8, 8] and totals["dcf2, delay 100 ± 50 ms"] == [6, 8]
    assert totals["dvsf2, none"] == [0, 0]
    text = doc.read_text()
    assert "| dcf2 | none | 8/8 | 0 | 0 | 10.0 | – | – |" in text
    assert "| dcf2 | delay 100 ± 50 ms | 6/8 | 1 | 1 | 12.0 | -25.0 pp (" in text
    assert "| +2.00 (+2.00 – +2.00) |" in text  # 7 robots home in both runs, each 2 s slower
    assert "python bench/compare.py --faults --seeds 0-3" in text
