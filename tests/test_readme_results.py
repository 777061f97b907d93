"""``python -m controller.experiments.readme`` writes README.md's results section from the demo's and the seed
sweep's files."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from controller.experiments.metrics import RobotMetrics, RunMetrics
from controller.experiments.readme import BEGIN, END, main
from controller.experiments.sweep import COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def _write_run(results: Path, planner: str, scenario: str, success: bool) -> None:
    r = RobotMetrics("r1", success, 10.0 if success else None, 3.0, 2.0, 0.2, None, 0 if success else 1, 0.4, 0.9, 0)
    out = results / planner / scenario
    out.mkdir(parents=True)
    (out / "metrics.json").write_text(RunMetrics(scenario, planner, 0, success, 12.0, [r], planner).to_json())


def _fixture(tmp_path: Path) -> tuple[Path, Path, Path]:
    results = tmp_path / "results"
    for planner, ok in (("dvsf2", False), ("dcf2", True)):
        for scenario in ("paper-fig2a", "paper-fig5"):
            _write_run(results, planner, scenario, ok)
    seeds = results / "seeds"
    seeds.mkdir()
    # controller sweep's runs.csv: one row per robot per run (fig5 has two robots; seed 3 ends in a contact)
    with (seeds / "runs.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for s in range(5):
            for robot in ("r1", "r2"):
                w.writerow({"scenario": "paper-fig5", "planner": "dcf2", "preset": "", "overrides": "", "seed": s,
                            "robot": robot, "success": "false" if s == 3 else "true", "reached": "true",
                            "contacts": "mover" if s == 3 and robot == "r1" else ""})
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n## Results\n\n{BEGIN}\nold text\n{END}\n\n## After\n")
    return results, seeds, readme


def test_section_written_between_the_markers(tmp_path: Path) -> None:
    results, seeds, readme = _fixture(tmp_path)
    args = ["--results", str(results), "--seeds", str(seeds), "--readme", str(readme)]
    assert main(args) == 0
    text = readme.read_text()
    assert text.startswith("# title\n\n## Results\n\n" + BEGIN) and text.endswith(END + "\n\n## After\n")
    assert "old text" not in text
    section = text[text.index(BEGIN):text.index(END)]
    assert "2 of 4 runs succeeded" in section
    rows = [ln for ln in section.splitlines() if ln.startswith("| paper-")]
    assert [ln.split(" | ")[:2] for ln in rows[:4]] == [["| paper-fig2a", "dcf2"], ["| paper-fig5", "dcf2"],
                                                        ["| paper-fig2a", "dvsf2"], ["| paper-fig5", "dvsf2"]]
    assert "| paper-fig5 | dcf2 | 0-4 | 5 | 4 (80.0 %) | 1 | 0 |" in section
    assert "| **all** | dcf2 | | 5 | 4 (80.0 %) | 1 | 0 |" in section
    for table in section.split("\n\n"):
        cells = {ln.count("|") for ln in table.splitlines() if ln.startswith("|")}
        assert len(cells) <= 1, table  # every row of a table has the header's cell count
    assert main([*args, "--check"]) == 0
    readme.write_text(text.replace("4 (80.0 %)", "5 (100.0 %)"))
    assert main([*args, "--check"]) == 1


def test_no_results_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--results", str(tmp_path / "none"), "--readme", str(tmp_path / "README.md")]) == 2
    assert "run make demo first" in capsys.readouterr().err


def test_the_readme_has_the_markers_and_a_generated_section() -> None:
    text = (ROOT / "README.md").read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1 and text.index(BEGIN) < text.index(END)
    section = text[text.index(BEGIN):text.index(END)]
    assert "written by `python -m controller.experiments.readme`" in section
    assert "| scenario | planner | robot | success |" in section
    for table in section.split("\n\n"):
        cells = {ln.count("|") for ln in table.splitlines() if ln.startswith("|")}
        assert len(cells) <= 1, table
