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
    report = Scenario.paper().check()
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
