"""``handpos compare`` and :func:`handpos.compare`: three controllers on one scenario."""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Scenario, ScenarioError, cli
from handpos.comparison import COLUMNS, CONTROLLERS, FILES, controllers, pivot_cross_track_error


def short_paper(duration: float = 150.0, **tables: dict[str, Any]) -> dict[str, Any]:
    data = Scenario.paper().to_dict()
    data["simulation"].update(dt=0.05, duration=duration)
    for table, values in tables.items():
        data[table] = values
    return data


def on_the_line() -> dict[str, Any]:
    """No current, the vessel on the line at the reference speed, heading along it, h at the
    reference point at t = 0: nothing is to be corrected."""
    course = 30.0
    return {
        "name": "on-the-line",
        "vessel": {"preset": "lauv"},
        "controller": {"mode": "tracking", "hand_distance": 1.0, "kp": [0.5, 0.5],
                       "kv": [10.0, 10.0], "ki": [0.007, 0.007]},
        "trajectory": {"kind": "line", "start": [10.0, -5.0], "course_deg": course, "speed": 1.0},
        "initial": {"hand_position": [10.0, -5.0], "heading_deg": course,
                    "velocity": [1.0, 0.0, 0.0]},
        "simulation": {"dt": 0.05, "duration": 60.0},
    }


def test_a_scenario_whose_answer_is_known_has_every_error_zero() -> None:
    comparison = handpos.compare(Scenario.from_dict(on_the_line()))
    assert [r["controller"] for r in comparison.rows] == list(CONTROLLERS)
    for name, cross in comparison.cross_track_errors().items():
        result = comparison.results[name]
        assert np.max(np.abs(cross)) < 1e-9, name
        assert np.max(np.abs(result["cross_track_error"])) < 1e-9, name
        assert np.max(np.abs(result["r"])) < 1e-9 and np.max(np.abs(result["v_r"])) < 1e-9
        assert np.max(np.abs(result["psi"] - math.radians(30.0))) < 1e-9, name
        if name == "tracking":
            assert np.max(np.abs(result["along_track_error"])) < 1e-9
    for row in comparison.rows:
        assert abs(row["final_cross_track_error_m"]) < 1e-9
        assert row["settling_time_s"] == 0.0
        assert row["rms_cross_track_error_after_settling_m"] < 1e-9
        assert abs(row["heading_error_deg"]) < 1e-9
        assert row["saturated_time_s"] == 0.0
        assert row["converged"] is True and row["diverged"] is False
        assert row["max_rudder_rate_deg_s"] < 1e-9
    tracking = comparison.row("tracking")
    assert abs(tracking["along_track_timing_error_s"]) < 1e-9
    assert comparison.row("ilos")["along_track_timing_error_s"] is None
    assert comparison.row("path_following")["final_along_track_error_m"] is None


def test_gains_come_from_compare_then_the_scenario_then_the_defaults() -> None:
    data = short_paper(compare={"path_following": {"kp": [0.2, 0.3]},
                                "ilos": {"lookahead": 6.0}})
    data["controller"]["hand_distance"] = 2.0
    flown = controllers(Scenario.from_dict(data))
    assert flown["tracking"].hand_distance_m == 2.0  # the scenario's own mode
    pf = flown["path_following"]
    assert (pf.hand_distance_m, pf.kp, pf.kv, pf.ki) == (1.0, (0.2, 0.3), (10.0, 10.0),
                                                         (0.007, 0.007))
    assert flown["ilos"] == handpos.scenario.IlosConfig(lookahead_m=6.0)
    assert Scenario.from_toml_str(Scenario.from_dict(data).to_toml_str()) == \
        Scenario.from_dict(data)


def test_every_controller_starts_from_the_same_pivot_point() -> None:
    """The paper starts h at (-10, 50) with l = 1: the pivot is 1 m behind, for all three,
    also where [compare] gives another l."""
    data = short_paper(duration=1.0, compare={"path_following": {"hand_distance": 3.0}})
    comparison = handpos.compare(Scenario.from_dict(data), figures=False)
    psi = math.radians(45.0)
    start = (-10.0 - math.cos(psi), 50.0 - math.sin(psi))
    for result in comparison.results.values():
        assert (result["x"][0], result["y"][0]) == pytest.approx(start, abs=1e-12)


def test_the_pivot_error_follows_the_active_leg() -> None:
    """On waypoints the pivot's cross-track error is to the leg each run had active: for
    ILOS, which steers the pivot, it is the error the run records."""
    data = short_paper(duration=200.0)
    data["trajectory"] = {"kind": "waypoints", "points": [[0.0, 0.0], [60.0, 0.0], [60.0, 60.0]],
                          "speed": 1.0}
    data["initial"] = {"position": [-5.0, 5.0], "heading_deg": 0.0}
    comparison = handpos.compare(Scenario.from_dict(data), figures=False)
    ilos = comparison.results["ilos"]
    assert ilos["leg"].max() == 1  # it turned the corner
    cross = pivot_cross_track_error(ilos, comparison.scenarios["ilos"])
    assert np.allclose(cross, ilos["cross_track_error"], atol=1e-9)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[handpos.Comparison, Path]:
    out = tmp_path_factory.mktemp("compare")
    data = short_paper(actuators={"thrust": [0.0, 10.0], "rudder_deg": [-25.0, 25.0]})
    return handpos.compare(Scenario.from_dict(data), out), out


def test_the_files_are_written_and_agree(written: tuple[handpos.Comparison, Path]) -> None:
    comparison, out = written
    assert sorted(p.name for p in comparison.paths) == sorted(FILES)
    with (out / "comparison.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == list(CONTROLLERS)
    assert list(rows[0]) == list(COLUMNS)
    data = json.loads((out / "comparison.json").read_text())
    assert data["rows"] == comparison.rows
    for csv_row, row in zip(rows, comparison.rows):
        for key in ("final_cross_track_error_m", "effort_tau_r2", "max_rudder_rate_deg_s"):
            assert float(csv_row[key]) == row[key]
    assert set(data["gains"]) == set(CONTROLLERS)
    table = comparison.table()
    assert "hand-position tracking" in table and "ILOS" in table
    assert "settling time" in table and "verdict" in table
    for row in comparison.rows:  # limited actuators: saturation counted, rates finite
        assert row["saturated_time_s"] >= 0.0
        assert math.isfinite(row["max_rudder_rate_deg_s"])
        assert row["effort_thrust_n_s"] > 0.0


def test_figures_and_the_animation_are_not_blank(written: tuple[handpos.Comparison, Path]) -> None:
    from PIL import Image

    _, out = written
    for name in ("compare-path.png", "compare-cross-track.png", "compare-inputs.png"):
        with Image.open(out / name) as image:
            pixels = np.asarray(image.convert("RGB"), dtype=np.float64)
        assert pixels.var() > 0.0, name
    frames = []
    with Image.open(out / "compare.gif") as gif:
        assert gif.n_frames > 1
        for i in (0, gif.n_frames - 1):
            gif.seek(i)
            frames.append(np.asarray(gif.convert("RGB"), dtype=np.float64))
    assert frames[0].var() > 0.0
    assert not np.array_equal(frames[0], frames[1])  # the vessels moved


@pytest.mark.parametrize(("compare", "where", "words"), [
    ({"tracking": {"kpp": [1.0, 1.0]}}, "[compare.tracking] kpp", "did you mean 'kp'"),
    ({"ilos": {"lookahed": 4.0}}, "[compare.ilos] lookahed", "did you mean 'lookahead'"),
    ({"ilos": {"kp": [1.0, 1.0]}}, "[compare.ilos] kp", "a key of [compare.tracking]"),
    ({"tracking": {"sigma": 0.5}}, "[compare.tracking] sigma", "a key of [compare.ilos]"),
    ({"trackin": {}}, "[compare] trackin", "did you mean 'tracking'"),
    ({"path_following": {"hand_distance": -1.0}}, "[compare.path_following] hand_distance",
     "must be > 0"),
    ({"tracking": 3}, "[compare] tracking", "expected a table"),
])
def test_bad_compare_keys_are_refused_by_name(compare: dict[str, Any], where: str,
                                              words: str) -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(short_paper(compare=compare), source="s.toml")
    assert str(info.value).startswith(f"s.toml: {where}: "), str(info.value)
    assert words in str(info.value)


def run_cli(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(args)
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
    return code, out.getvalue(), err.getvalue()


def test_the_command_writes_the_files_and_prints_the_table(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(Scenario.from_dict(short_paper(duration=40.0)).to_toml_str(), encoding="utf-8")
    code, out, err = run_cli(["compare", str(path), "--out", str(tmp_path / "out"), "--no-gif"])
    assert code == 0, err
    assert "Traceback" not in out + err
    assert "final pivot cross-track error [m]" in out and "wrote comparison.csv" in out
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert names == set(FILES) - {"compare.gif"}


def test_the_command_fails_as_run_does(tmp_path: Path) -> None:
    code, _, err = run_cli(["compare", "no-such-scenario"])
    assert code == 2 and "neither a scenario file nor a shipped scenario" in err
    bad = tmp_path / "bad.toml"
    data = short_paper(compare={"ilos": {"sigam": 0.5}})
    bad.write_text("\n".join(_toml_lines(data)), encoding="utf-8")
    code, _, err = run_cli(["compare", str(bad)])
    assert code == 2 and "[compare.ilos] sigam: unknown key" in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    path = tmp_path / "s.toml"
    path.write_text(Scenario.from_dict(short_paper(duration=1.0)).to_toml_str(), encoding="utf-8")
    code, _, err = run_cli(["compare", str(path), "--out", str(blocker)])
    assert code == 1 and "exists and is not a folder" in err


def _toml_lines(data: dict[str, Any]) -> list[str]:
    """A scenario dict as TOML without validating it first (to_toml_str needs a Scenario)."""
    data = copy.deepcopy(data)
    compare = data.pop("compare", {})
    scenario = Scenario.from_dict(data).to_toml_str().splitlines()
    for table, values in compare.items():
        scenario.append(f"[compare.{table}]")
        scenario.extend(f"{k} = {json.dumps(v)}" for k, v in values.items())
    return scenario


def test_ctrl_c_stops_the_comparison_at_once_and_writes_nothing(tmp_path: Path) -> None:
    # Ctrl-C during the first controller's run: compare raises at once, the other two are
    # never flown, and no file is written (a half-flown row would read as a result).
    seen: list[str] = []

    def progress(name: str, fraction: float) -> None:
        seen.append(name)
        if fraction > 0.2:
            raise KeyboardInterrupt

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt) as caught:
        handpos.compare(Scenario.from_dict(short_paper(600.0)), out=out, progress=progress)
    first = CONTROLLERS[0]
    assert set(seen) == {first}
    partial = caught.value.partial  # type: ignore[attr-defined]
    assert list(partial) == [first] and partial[first].interrupted
    assert not out.exists() or not any(out.iterdir())


def test_compare_records_every_step_whatever_the_scenarios_record_every() -> None:
    data = short_paper(60.0)
    data["simulation"]["record_every"] = 50
    comparison = handpos.compare(Scenario.from_dict(data))
    for result in comparison.results.values():
        t = np.asarray(result["t"])
        assert np.allclose(np.diff(t), data["simulation"]["dt"])


def test_a_run_that_enters_the_band_at_its_end_has_no_settling_time() -> None:
    """The rows' settling time is summary.json's rule on the pivot's error: a run that enters
    the 0.5 m band for good at t_in and ends 5 % of t_in later has been inside for less than
    its verdict's window (10 % of the run): null, n/a in the table; ended 50 % later, t_in."""
    flown = handpos.compare(Scenario.from_dict(short_paper(600.0)), figures=False)
    cross = flown.cross_track_errors()["tracking"]
    steps_in = int(np.flatnonzero(~(np.abs(cross) < 0.5))[-1]) + 1
    t_in = float(flown.results["tracking"]["t"][steps_in])
    assert 20.0 < t_in < 300.0
    for steps, settles in ((steps_in + steps_in // 20, False), (steps_in + steps_in // 2, True)):
        short = handpos.compare(Scenario.from_dict(short_paper(steps * 0.05)), figures=False)
        row = short.row("tracking")
        assert abs(short.cross_track_errors()["tracking"][-1]) < 0.5  # it ends inside
        if settles:
            assert row["settling_time_s"] == pytest.approx(t_in, abs=1e-9)
            assert row["rms_cross_track_error_after_settling_m"] is not None
        else:
            assert row["settling_time_s"] is None, (t_in, row)
            assert row["rms_cross_track_error_after_settling_m"] is None
            line = next(x for x in short.table().splitlines() if "settling time" in x)
            assert line.split("]")[-1].split()[0] == "n/a", line
