"""What the command says, for tools and for people (issue 17, section 4): ``check --json``,
units that look wrong, an output folder of another scenario, an empty file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from handpos import Scenario

from test_cli import assert_no_traceback, run_cli


def scenario_file(path: Path, name: str = "short", duration: float = 5.0,
                  **tables: dict[str, Any]) -> Path:
    """The paper's case, ``duration`` s long, with ``tables`` merged in."""
    data = Scenario.paper().to_dict()
    data["name"] = name
    data["simulation"]["duration"] = duration
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    path.write_text(Scenario.from_dict(data).to_toml_str(), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ check --json
@pytest.mark.parametrize("speed", [1.0, 0.5])  # (13) fails at 1 m/s, holds at 0.5
def test_check_json_is_the_report_of_summary_json(tmp_path: Path, speed: float) -> None:
    path = scenario_file(tmp_path / "s.toml", trajectory={"speed": speed})
    checked = run_cli(["check", "--json", str(path)])
    table = run_cli(["check", str(path)])
    assert checked.code == table.code == (1 if speed == 1.0 else 0)
    report = json.loads(checked.out)  # the whole of stdout is the JSON document
    ran = run_cli(["run", "--quiet", "--out", str(tmp_path / "out"), str(path)])
    assert ran.code == 0, ran.err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert report == summary["report"]
    assert report["ok"] is (speed == 0.5)
    names = [c["name"] for c in report["conditions"]]
    assert "eq13_speed" in names and all(name in table.out for name in names)


# ------------------------------------------------------------------------------ units
def test_degrees_that_look_like_radians_are_questioned(tmp_path: Path) -> None:
    path = scenario_file(tmp_path / "rad.toml", actuators={"rudder_deg": [-0.52, 0.52]})
    completed = run_cli(["check", str(path)])
    assert_no_traceback(completed)
    warnings = [line for line in completed.err.splitlines() if "look like radians" in line]
    assert len(warnings) == 1 and "[actuators] rudder_deg" in warnings[0], completed.err
    assert "29.79" in warnings[0]  # what they would be as radians, in degrees
    # A course of pi/2 "degrees".
    path = scenario_file(tmp_path / "course.toml", trajectory={"course_deg": 1.5708})
    completed = run_cli(["check", str(path)])
    assert "[trajectory] course_deg" in completed.err and "radians" in completed.err


@pytest.mark.parametrize("tables", [
    {"actuators": {"rudder_deg": [-30.0, 30.0]}},
    {"noise": {"heading_deg": 0.5}},  # a small angle, not near a radian constant
    {"trajectory": {"course_deg": 1.0}},  # a whole degree
    {"initial": {"heading_deg": 45.0}},
])
def test_plausible_degrees_are_not_questioned(tmp_path: Path, tables: dict[str, Any]) -> None:
    path = scenario_file(tmp_path / "deg.toml", **tables)
    completed = run_cli(["check", str(path)])
    assert "radians" not in completed.err, completed.err


# ------------------------------------------------------------------------------ --out
def test_out_holding_another_scenarios_run_is_not_overwritten(tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = scenario_file(tmp_path / "a.toml", name="alpha")
    second = scenario_file(tmp_path / "b.toml", name="beta")
    assert run_cli(["run", "--quiet", "--out", str(out), str(first)]).code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    refused = run_cli(["run", "--quiet", "--out", str(out), str(second)])
    assert refused.code == 1
    assert "'alpha'" in refused.err and "--force" in refused.err, refused.err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched
    # The same scenario again is a rerun: written over.
    assert run_cli(["run", "--quiet", "--out", str(out), str(first)]).code == 0
    forced = run_cli(["run", "--quiet", "--force", "--out", str(out), str(second)])
    assert forced.code == 0, forced.err
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["name"] == "beta"


def test_out_holding_a_summary_that_is_not_a_runs_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"quarter": 3}\n', encoding="utf-8")
    refused = run_cli(["run", "--quiet", "--out", str(out),
                       str(scenario_file(tmp_path / "a.toml"))])
    assert refused.code == 1 and "not the summary of a handpos run" in refused.err
    assert (out / "summary.json").read_text(encoding="utf-8") == '{"quarter": 3}\n'


# ------------------------------------------------------------------------------ empty file
@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
@pytest.mark.parametrize("command", ["run", "check", "compare"])
def test_an_empty_scenario_file_says_it_is_empty(tmp_path: Path, text: str, command: str) -> None:
    path = tmp_path / "empty.toml"
    path.write_text(text, encoding="utf-8")
    completed = run_cli([command, str(path)])
    assert completed.code == 2
    assert_no_traceback(completed)
    assert f"{path}: the file is empty" in completed.err, completed.err
