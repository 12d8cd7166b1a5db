"""The benchmark scripts' own logic (they run outside the test suite, on demand)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHES = Path(__file__).resolve().parents[2] / "benches"


@pytest.fixture(scope="module")
def cargo_bench():
    sys.path.insert(0, str(BENCHES))
    try:
        spec = importlib.util.spec_from_file_location("cargo_bench", BENCHES / "cargo_bench.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(BENCHES))


# Shaped as criterion 0.8 prints it: a short name on the line of its time, a long one on the
# line before; "change" lines and verdicts in between.
CRITERION_OUTPUT = """\
f64/controller_update   time:   [34.163 ns 34.310 ns 34.498 ns]
                        change: [-1.2% +0.3% +1.9%] (p = 0.71 > 0.05)
                        No change in performance detected.
f64/closed_loop_step/hold
                        time:   [89.912 ns 90.207 ns 90.545 ns]
Found 3 outliers among 100 measurements (3.00%)
  3 (3.00%) high mild
f64/rollout/no_record   time:   [5.1790 ms 5.1934 ms 5.2104 ms]
f32/closed_loop_step/continuous
                        time:   [1.1 µs 1.2 µs 1.3 µs]
"""


def test_criterion_report_is_parsed_to_nanoseconds(cargo_bench):
    got = cargo_bench.parse_criterion(CRITERION_OUTPUT)
    assert list(got) == ["f64/controller_update", "f64/closed_loop_step/hold", "f64/rollout/no_record",
                         "f32/closed_loop_step/continuous"]
    assert got["f64/controller_update"] == pytest.approx((34.163, 34.310, 34.498))
    assert got["f64/closed_loop_step/hold"] == pytest.approx((89.912, 90.207, 90.545))
    assert got["f64/rollout/no_record"] == pytest.approx((5.1790e6, 5.1934e6, 5.2104e6))
    assert got["f32/closed_loop_step/continuous"] == pytest.approx((1100.0, 1200.0, 1300.0))


def test_output_without_timings_parses_to_nothing(cargo_bench):
    assert cargo_bench.parse_criterion("Benchmarking f64/x: Warming up\nerror: no such bench\n") == {}


def test_a_benchmark_the_baseline_lacks_gets_no_ratio(cargo_bench):
    head = [{"a": (1.0, 10.0, 11.0), "new": (1.0, 5.0, 6.0)}, {"a": (1.0, 12.0, 13.0), "new": (1.0, 7.0, 8.0)}]
    base = [{"a": (1.0, 20.0, 21.0)}, {"a": (1.0, 22.0, 23.0)}]
    median, table = cargo_bench.summarize(["HEAD", "baseline"], [head, base])
    assert median == [{"a": 11.0, "new": 6.0}, {"a": 21.0}]
    assert table[2] == "| a | 11.0 ns [10.0 ns, 12.0 ns] | 21.0 ns [20.0 ns, 22.0 ns] | 0.52 |"
    assert table[3] == "| new | 6.0 ns [5.0 ns, 7.0 ns] | - | - |"
