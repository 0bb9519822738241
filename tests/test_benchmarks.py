"""The benchmarks' shared check of a parallel speed-up (benchmarks/speedup.py, issue 23 point 8)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _speedup_module():
    spec = importlib.util.spec_from_file_location("speedup", BENCHMARKS / "speedup.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_speed_up_above_the_cores_is_refused(monkeypatch) -> None:
    speedup = _speedup_module()
    monkeypatch.setattr("bem.batch.free_cores", lambda: 2)
    assert speedup.ceiling() == 2 and speedup.ceiling(workers=1) == 1 and speedup.ceiling(workers=8) == 2
    speedup.check_speedup("benchmarks/sweep.py", [1.2, 1.95], workers=2)  # possible: passes
    with pytest.raises(SystemExit, match=r"5\.90x above the 2 core\(s\).*refused"):
        speedup.check_speedup("benchmarks/sweep.py", [1.8, 5.9], workers=2)  # the stalled baseline
    with pytest.raises(SystemExit, match="nan"):
        speedup.check_speedup("benchmarks/sweep.py", [float("nan")])


def test_every_benchmark_that_reports_a_speed_up_checks_it() -> None:
    for script in BENCHMARKS.glob("*.py"):
        text = script.read_text()
        if "speed-up" in text and script.name != "speedup.py":
            assert "check_speedup(" in text, f"{script.name} reports a speed-up it does not check"
