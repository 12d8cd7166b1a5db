"""Results in the shapes people use: pandas, and one condition-report type everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from handpos import Result, Scenario
from handpos.result import to_json_safe


@pytest.fixture(scope="module")
def short_run() -> Result:
    data = Scenario.paper().to_dict()
    data["simulation"]["duration"] = 20.0
    return Scenario.from_dict(data).run()


def test_to_pandas_has_every_column_indexed_by_time(short_run: Result) -> None:
    pd = pytest.importorskip("pandas")
    frame = short_run.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert frame.index.name == "t"
    np.testing.assert_array_equal(frame.index.to_numpy(), short_run["t"])
    for key in short_run.keys():
        if key != "t":
            np.testing.assert_array_equal(frame[key].to_numpy(), short_run[key])
    assert frame.attrs["summary"]["name"] == "paper-case-study"


def test_the_summary_carries_the_report_check_returns(short_run: Result) -> None:
    data = Scenario.paper().to_dict()
    data["simulation"]["duration"] = 20.0
    report = Scenario.from_dict(data).check()
    assert short_run.report == to_json_safe(report)
    assert short_run.summary["report"]["conditions"][0].keys() == report["conditions"][0].keys()


def test_the_table_from_python_is_the_one_the_command_prints(tmp_path: object) -> None:
    from test_cli import run_cli

    completed = run_cli(["run", "--out", str(tmp_path), "--quiet"])
    assert completed.code == 0
    result = Scenario.paper().run()
    table = result.table()
    assert table.splitlines()[0].startswith("paper-case-study: 60000 steps of 0.01 s (t = 600 s)")
    assert "verdict: converged" in table.splitlines()[-1]
    loud = run_cli(["run", "--out", str(tmp_path)])
    assert table in loud.out


def test_a_result_from_a_simulator_is_the_result_of_the_scenario() -> None:
    """Result.from_simulator gives what Scenario.run gives for the same simulator: the same
    columns bit for bit, the same report, verdict and final values."""
    scenario = Scenario.paper()
    expected = scenario.run()
    _, _, simulator = scenario.build()
    got = Result.from_simulator(simulator, 600.0, name=scenario.name)
    assert list(got.keys()) == list(expected.keys())
    for key in expected.keys():
        np.testing.assert_array_equal(got[key], expected[key])
    assert got.summary == expected.summary
    # A simulator run on in a second piece judges that piece's own window.
    more = Result.from_simulator(simulator, 60.0)
    assert more["t"][0] == pytest.approx(600.01) and more.converged is True
    assert more.summary["steps"] == 6000


def test_a_result_from_a_diverging_simulator_keeps_the_partial_data() -> None:
    from handpos import Controller, Line, Simulator, Vessel

    ctrl = Controller(Vessel.lauv(), Line(speed_m_s=0.5), 1.0, kp=[0.5, 0.5], kv=[10, 10],
                      ki=[0.007, 0.007])
    sim = Simulator(Vessel.lauv(), ctrl, [-0.05, 0.16], [-10.707, 49.293, 0.785, 0, 0, 0], 0.2)
    result = Result.from_simulator(sim, 600.0)
    assert result.diverged and result.converged is False
    assert result.summary["divergence"]["step"] == 9
    assert len(result) == 9  # steps 0 ... 8, the last good one
