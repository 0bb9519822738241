"""benchmarks/report.py: the speed page states its run and gives each figure as a ratio to its baseline."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import report  # noqa: E402


def test_page_states_the_run_and_each_ratio() -> None:
    rows = [("towed solve", "sphere, 320 elements", 0.5, "LU of a 960-square matrix", 0.25, 1.5),
            ("bem sweep", "8 points", 30.0, "the same points in one process", 45.0, 2.5)]
    text = report.page(rows, {"date": "2026-01-02", "load": (1.0, 0.5, 0.25), "commit": "abc1234567"})
    lines = text.splitlines()
    assert lines[0] == "# Speed"
    run = next(line for line in lines if line.startswith("| 2026-01-02 |"))
    assert "CPUs" in run and "GiB" in run and "1.00, 0.50, 0.25" in run and "`abc1234567`" in run
    table = [line for line in lines if line.startswith("| towed solve") or line.startswith("| bem sweep")]
    assert table[0].endswith("| 0.5 | LU of a 960-square matrix | 0.25 | 2.00 | 1.5 |")
    assert table[1].endswith("| 30 | the same points in one process | 45 | 0.67 | 2.5 |")

