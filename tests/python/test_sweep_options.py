"""Sweeps a user can steer (issue 17, 5): the convergence criterion from the sweep file and the
command line, vector values of a varied key, the metric a map shows, the maps' frame, a
summary.json without timings, and the resume store removed once a sweep completes."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import sweep_plots, sweeps
from handpos.cli import main

# The paper's case for 30 s (3000 steps a run), from 8 headings: a few milliseconds a sweep.
HEADINGS: dict[str, Any] = {
    "base": "paper", "seed": 3, "duration_s": 30.0,
    "vary": {"initial.heading_deg": {"grid": [0.0, 315.0, 8]}},
}
LOOSE = {"heading_tolerance_deg": 180.0, "yaw_rate_tolerance_deg_s": 1000.0}
"""Tolerances no run of 30 s fails: the position's alone decides."""


def _read_csv(path: Path) -> dict[str, list[str]]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return {name: [row[i] for row in rows[1:]] for i, name in enumerate(rows[0])}


def _by_definition(table: dict[str, np.ndarray], position_m: float, heading_deg: float,
                   yaw_rate_deg_s: float) -> np.ndarray:
    """The verdict as the criterion defines it, from the worst errors of each row's window."""
    return ((table["worst_position_error_m"] <= position_m)
            & (table["worst_heading_error_deg"] <= heading_deg)
            & (table["worst_yaw_rate_deg_s"] <= yaw_rate_deg_s)
            & ~table["diverged"].astype(bool))


# ------------------------------------------------------------------------------ criterion
def test_the_criterion_table_judges_the_runs_and_the_command_line_overrides_it(
        tmp_path: Path) -> None:
    default = handpos.sweep(HEADINGS)
    worst = default.table["worst_position_error_m"]
    assert not default.table["converged"].any()  # 30 s is too short for 0.1 m, 1 deg, 0.5 deg/s
    tolerance = float(np.median(worst))  # half the runs pass the position test
    chosen = handpos.sweep({**HEADINGS, "criterion": {"position_tolerance_m": tolerance,
                                                      **LOOSE}})
    expected = _by_definition(chosen.table, tolerance, 180.0, 1000.0)
    assert 0 < expected.sum() < len(expected)
    assert np.array_equal(chosen.table["converged"], expected)
    assert chosen.summary["spec"]["criterion"]["position_tolerance_m"] == tolerance
    # the same by keyword (the file's units and names)
    keyword = handpos.sweep(HEADINGS, position_tolerance_m=tolerance, **LOOSE)
    assert np.array_equal(keyword.table["converged"], expected)
    # the command line replaces the file's key, and keeps the file's others
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nseed = 3\nduration_s = 30.0\n[criterion]\n'
                          'position_tolerance_m = 1000.0\nheading_tolerance_deg = 180.0\n'
                          'yaw_rate_tolerance_deg_s = 1000.0\n[vary]\n'
                          '"initial.heading_deg" = { grid = [0.0, 315.0, 8] }\n')
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "file"), "--quiet"]) == 0
    every = _read_csv(tmp_path / "file" / "runs.csv")["converged"]
    assert every == ["true"] * 8
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "cli"), "--quiet",
                 "--position-tolerance-m", repr(tolerance)]) == 0
    shown = _read_csv(tmp_path / "cli" / "runs.csv")["converged"]
    assert shown == ["true" if e else "false" for e in expected]


def test_the_window_fraction_sets_the_samples_judged() -> None:
    # 30 s at dt = 0.01 s: every step is judged, and the window is t >= (1 - f) 30 s
    for fraction in (0.1, 0.5):
        result = handpos.sweep({**HEADINGS, "criterion": {"window_fraction": fraction}})
        expected = round(fraction * 3000) + 1
        assert np.all(np.abs(result.table["samples_judged"] - expected) <= 1), fraction


@pytest.mark.parametrize(("criterion", "words", "key"), [
    ({"position_tolerance": 1.0},
     "criterion.position_tolerance: unknown key (did you mean 'position_tolerance_m'?)",
     "criterion.position_tolerance"),
    ({"window_fraction": 1.5}, "criterion.window_fraction: ", "criterion.window_fraction"),
    ({"heading_tolerance_deg": 0.0}, "criterion.heading_tolerance_deg: ",
     "criterion.heading_tolerance_deg"),
    ({"yaw_rate_tolerance_deg_s": "fast"}, "criterion.yaw_rate_tolerance_deg_s: ",
     "criterion.yaw_rate_tolerance_deg_s"),
])
def test_a_bad_criterion_is_refused_by_its_key(criterion: dict[str, Any], words: str,
                                               key: str) -> None:
    with pytest.raises(handpos.SweepError) as caught:
        sweeps.load_sweep({**HEADINGS, "criterion": criterion})
    assert words in str(caught.value)
    assert caught.value.key == key


def test_a_bad_option_is_refused_by_its_name(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 5.0\n')
    for option, value, words in (("--position-tolerance-m", "-1", "must be a number > 0"),
                                 ("--window-fraction", "2", "must be a number in (0, 1]"),
                                 ("--metric", "fastest", "invalid choice: 'fastest'")):
        with pytest.raises(SystemExit) as caught:
            main(["sweep", str(sweep_file), option, value])
        assert caught.value.code == 2
        err = capsys.readouterr().err
        assert option in err and words in err, err
    with pytest.raises(handpos.SweepError, match="criterion.window_fraction"):
        handpos.sweep(HEADINGS, window_fraction=0.0)


# ------------------------------------------------------------------------------ vectors
def test_a_vector_key_varies_whole_with_a_float_column_per_entry(tmp_path: Path) -> None:
    spec = sweeps.load_sweep({"base": "paper", "duration_s": 10.0, "vary": {
        "controller.kv": {"values": [[2, 2], [5, 8]]},
        "initial.heading_deg": {"values": [0.0, 90.0]}}})
    assert spec.varied == ("controller.kv[0]", "controller.kv[1]", "initial.heading_deg")
    values = spec.values()
    assert values["controller.kv[0]"].tolist() == [2.0, 2.0, 5.0, 5.0]
    assert values["controller.kv[1]"].tolist() == [2.0, 2.0, 8.0, 8.0]
    assert spec.scenario(3).controller.kv == (5.0, 8.0)
    result = handpos.sweep(spec, out=tmp_path)
    table = _read_csv(tmp_path / "runs.csv")
    assert list(table)[:4] == ["run", "controller.kv[0]", "controller.kv[1]",
                               "initial.heading_deg"]
    assert [float(v) for v in table["controller.kv[1]"]] == [2.0, 2.0, 8.0, 8.0]
    assert result.summary["keys"]["controller.kv[1]"]["kind"] == "values"
    # each row is the batch engine's for the scenario written by hand
    data = handpos.Scenario.paper().to_dict()
    data["simulation"]["duration"] = 10.0
    data["controller"]["kv"] = [5.0, 8.0]
    data["initial"]["heading_deg"] = 90.0
    _, _, simulator = handpos.Scenario.from_dict(data).build()
    direct = handpos._handpos.run_batch([simulator], 10.0, workers=1)
    assert direct["final_cross_m"][0] == result.table["final_cross_m"][3]
    # a grid between two vectors, and a box of uniform draws
    grid = sweeps.load_sweep({"base": "paper", "vary": {
        "controller.kv": {"grid": [[2, 4], [6, 8], 3]}}}).values()
    assert grid["controller.kv[0]"].tolist() == [2.0, 4.0, 6.0]
    assert grid["controller.kv[1]"].tolist() == [4.0, 6.0, 8.0]
    box = sweeps.load_sweep({"base": "paper", "samples": 200, "vary": {
        "controller.kv": {"uniform": [[2, 3], [4, 9]]}}}).values()
    a, b = box["controller.kv[0]"], box["controller.kv[1]"]
    assert a.min() >= 2 and a.max() < 4 and b.min() >= 3 and b.max() < 9
    assert b.max() > 4  # each entry its own range
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.3  # drawn independently


@pytest.mark.parametrize(("vary", "words"), [
    ({"controller.kv": {"values": [[2, 2, 2]]}}, 'vary."controller.kv": has 2 entries, the values 3'),
    ({"controller.kv": {"values": [[2, 2], 3.0]}}, "or every one a vector of the same length"),
    ({"controller.kv": {"values": [[2, "x"]]}}, 'vary."controller.kv".values[0]: expected a '
     "finite number, or a vector"),
    ({"controller.kv": {"values": [[2, -1]]}},
     'vary."controller.kv" = [2.0, -1.0]: paper.toml: [controller] kv'),
    ({"controller.kv": {"uniform": [[2, 5], [4, 5]]}}, "lo < hi"),
    ({"initial.heading_deg": {"values": [[1, 2]]}}, "is a number, not a vector"),
    ({"controller.kv": {"values": [2.0]}}, "give vectors of 2 (values = [[...], [...]])"),
])
def test_bad_vector_values_are_refused_by_name(vary: dict[str, Any], words: str) -> None:
    with pytest.raises(handpos.SweepError) as caught:
        sweeps.load_sweep({"base": "paper", "vary": vary})
    assert words in str(caught.value)
    assert caught.value.key == next(iter(vary))


def test_the_resume_store_refuses_other_vector_values(tmp_path: Path) -> None:
    first = {"base": "paper", "duration_s": 5.0,
             "vary": {"controller.kv": {"values": [[2, 2], [5, 5]]}}}
    handpos.sweep(first, out=tmp_path, keep_cache=True)
    assert (tmp_path / sweeps.STATE_DIR).exists()
    other = {**first, "vary": {"controller.kv": {"values": [[2, 2], [5, 6]]}}}
    with pytest.raises(handpos.SweepError, match="holds the runs of another sweep"):
        handpos.sweep(other, out=tmp_path)
    assert len(handpos.sweep(first, out=tmp_path)) == 2  # the same sweep resumes (all done)


# ------------------------------------------------------------------------------ metrics, maps
def test_the_rms_error_is_that_of_the_single_runs_window() -> None:
    result = handpos.sweep({"base": "paper", "duration_s": 30.0,
                            "vary": {"initial.heading_deg": {"values": [45.0, 200.0]}}})
    for run in (0, 1):
        alone = result.scenario(run).run()
        t = alone["t"]
        window = t >= 30.0 - 0.1 * 30.0  # tracking: the length of [along, cross]
        error = np.hypot(alone["along_track_error"], alone["cross_track_error"])[window]
        assert result.table["rms_position_error_m"][run] == pytest.approx(
            math.sqrt(np.mean(error ** 2)), rel=1e-9)
        assert result.table["worst_position_error_m"][run] == pytest.approx(error.max(),
                                                                           rel=1e-9)


DISK: dict[str, Any] = {
    "base": "paper", "seed": 5, "samples": 30, "duration_s": 30.0,
    "vary": {"initial.hand_position": {"disk": {"centre": [0.0, 0.0], "radius": 50.0}}},
}


def _main_axes(figure: Any) -> Any:
    return figure.axes[0]


def test_the_region_map_shows_the_chosen_metric(tmp_path: Path) -> None:
    result = handpos.sweep({**DISK, "figures": {"metric": "rms_position_error_m"}})
    figure = sweep_plots.region_figure(result)
    assert len(figure.axes) == 2  # the map and its colour bar
    assert figure.axes[1].get_ylabel() == sweeps.METRICS["rms_position_error_m"]
    marks = _main_axes(figure).collections[0]
    assert np.array_equal(np.asarray(marks.get_array()), result.table["rms_position_error_m"])
    # the verdict (the default): green and red marks, no colour bar
    verdict = sweep_plots.region_figure(handpos.sweep(DISK))
    assert len(verdict.axes) == 1
    # a settling time that never came (NaN) is a cross, not a colour
    settle = handpos.sweep(DISK, metric="settling_time_s")
    never = ~np.isfinite(settle.table["settling_time_s"])
    ax = _main_axes(sweep_plots.region_figure(settle))
    assert len(np.asarray(ax.collections[0].get_array())) == int((~never).sum())
    # the command line's --metric, into the file's spec
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 5.0\n[figures]\nmetric = "converged"\n'
                          '[vary]\n"initial.heading_deg" = { values = [0.0, 90.0] }\n')
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "o"), "--quiet",
                 "--metric", "worst_position_error_m"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["spec"]["figures"]["metric"] == "worst_position_error_m"
    with pytest.raises(handpos.SweepError, match=r"figures.metric: .*'rms_position_error_m'"):
        sweeps.load_sweep({**DISK, "figures": {"metric": "rms"}})


def test_a_map_of_positions_is_north_up_east_right_at_equal_aspect() -> None:
    result = handpos.sweep(DISK)
    for draw in (sweep_plots.region_figure, sweep_plots.settling_figure):
        ax = _main_axes(draw(result))
        assert ax.get_xlabel().startswith("initial.hand_position[1]")  # east, to the right
        assert ax.get_ylabel().startswith("initial.hand_position[0]")  # north, up
        assert ax.get_aspect() == 1.0
    ok = result.table["converged"]
    marks = _main_axes(sweep_plots.region_figure(result)).collections
    drawn = np.concatenate([m.get_offsets() for m in marks if len(m.get_offsets())])
    expected = np.stack([result.table["initial.hand_position[1]"][ok],
                         result.table["initial.hand_position[0]"][ok]], axis=1)
    expected = np.concatenate([expected, np.stack([
        result.table["initial.hand_position[1]"][~ok],
        result.table["initial.hand_position[0]"][~ok]], axis=1)])
    assert np.array_equal(drawn, expected)
    # other keys keep their order and a free aspect
    other = handpos.sweep({"base": "paper", "duration_s": 5.0, "vary": {
        "trajectory.speed": {"values": [0.5, 1.0]}, "current.velocity[1]": {"values": [0.0, 0.2]}}})
    ax = _main_axes(sweep_plots.region_figure(other))
    assert ax.get_xlabel().startswith("trajectory.speed") and ax.get_aspect() == "auto"


# ------------------------------------------------------------------------------ what is kept
def test_summary_json_holds_no_timings_and_the_time_is_printed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 30.0\n[vary]\n'
                          '"initial.heading_deg" = { values = [0.0, 90.0, 180.0] }\n')
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "a"), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "time " in printed and "million vehicle-steps/s" in printed
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "b"), "--workers", "2",
                 "--quiet"]) == 0
    # what scripts/sweeps commits is the same, byte for byte, whatever the time it took
    for name in ("summary.json", "runs.csv", "region-of-attraction.png", "settling-time.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert not {"elapsed_s", "vehicle_steps_per_s", "runs_resumed"} & set(summary)


def test_the_command_removes_the_resume_store_unless_kept(tmp_path: Path) -> None:
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 5.0\n[vary]\n'
                          '"initial.heading_deg" = { values = [0.0, 90.0] }\n')
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert not (tmp_path / "a" / sweeps.STATE_DIR).exists()
    assert (tmp_path / "a" / "runs.csv").exists()
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "b"), "--quiet",
                 "--keep-cache"]) == 0
    assert list((tmp_path / "b" / sweeps.STATE_DIR).glob("chunk-*.npz"))
