"""The mission keys of summary.json (issue 11) against numpy on the recorded columns of real
runs, and the figures that draw them: actuator limits, saturation, waypoints and legs."""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from handpos import plots
from handpos import scenario as scenario_module
from handpos.result import Result
from handpos.scenario import Scenario

PAPER_FILE = Path(scenario_module.__file__).parent / "scenarios" / "paper.toml"
WAYPOINT_POINTS = [[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]]


def paper_dict(duration_s: float = 120.0) -> dict[str, Any]:
    data = tomllib.loads(PAPER_FILE.read_text(encoding="utf-8"))
    data["simulation"]["duration"] = duration_s
    data["simulation"]["dt"] = 0.05
    return data


@pytest.fixture(scope="module")
def limited() -> Result:
    """The case study with the LAUV's limits: saturated in the approach."""
    data = paper_dict(600.0)
    data["actuators"] = {"thrust": [0, 10], "rudder_deg": [-25, 25]}
    return Scenario.from_dict(data).run()


@pytest.fixture(scope="module")
def waypoint_run() -> Result:
    data = paper_dict(300.0)
    data["trajectory"] = {"kind": "waypoints", "points": copy.deepcopy(WAYPOINT_POINTS),
                          "speed": 1.5}
    data["controller"]["mode"] = "path_following"
    return Scenario.from_dict(data).run()


# ------------------------------------------------------------------------------ summary values
def test_saturated_time_is_the_saturated_samples_times_dt(limited: Result) -> None:
    saturated = (limited["thrust_sat"] != 0) | (limited["rudder_sat"] != 0)
    assert saturated.any() and not saturated.all()  # the run must test something
    dt = float(np.median(np.diff(limited["t"])))
    assert dt == pytest.approx(0.05)
    assert limited.summary["saturated_time_s"] == pytest.approx(saturated.sum() * dt, rel=1e-12)
    # The sat flags say which limit: the applied input is at it.
    at_max = limited["thrust_sat"] > 0
    assert np.allclose(limited["thrust"][at_max], 10.0)
    assert np.all(np.abs(limited["rudder"][limited["rudder_sat"] != 0]) ==
                  pytest.approx(math.radians(25)))


def test_saturated_time_is_zero_without_limits() -> None:
    result = Scenario.from_dict(paper_dict(20.0)).run()
    assert result.summary["saturated_time_s"] == 0.0
    assert result.summary["actuators"] is None and result.summary["waypoints_m"] is None


def test_actuator_limits_are_in_the_summary(limited: Result) -> None:
    actuators = limited.summary["actuators"]
    assert actuators["thrust_n"] == [0.0, 10.0]
    assert actuators["rudder_rad"] == pytest.approx([-math.radians(25), math.radians(25)])


def test_current_estimate_error_is_the_final_estimate_minus_the_final_current(
        limited: Result) -> None:
    expected = [limited["current_x_est"][-1] - limited["current_x"][-1],
                limited["current_y_est"][-1] - limited["current_y"][-1]]
    assert limited.summary["current_estimate_error_m_s"] == pytest.approx(expected, rel=1e-12)
    assert np.mean(limited["current_y"]) == pytest.approx(0.16)  # constant current


def settling_by_loop(t: np.ndarray, *errors: np.ndarray) -> float | None:
    """The settling time by a plain backwards loop: the independent reference."""
    settled = None
    for i in range(len(t) - 1, -1, -1):
        if all(abs(float(e[i])) < 0.5 for e in errors):
            settled = float(t[i])
        else:
            break
    return settled


def test_settling_time_in_tracking(limited: Result) -> None:
    expected = settling_by_loop(limited["t"], limited["cross_track_error"],
                                limited["along_track_error"])
    assert expected is not None and expected > limited["t"][0]
    # On the step grid, without the float noise of k dt (dt = 0.05 s: two decimals).
    assert limited.summary["settling_time_s"] == pytest.approx(expected, abs=1e-9)
    assert limited.summary["settling_time_s"] == round(expected, 2)
    after = limited["t"] >= expected
    assert np.abs(limited["cross_track_error"][after]).max() < 0.5
    before = np.flatnonzero(~after)[-1]
    assert max(abs(limited["cross_track_error"][before]),
               abs(limited["along_track_error"][before])) >= 0.5


def test_a_settling_time_needs_the_verdicts_window_inside_the_band(limited: Result) -> None:
    """A run that enters the 0.5 m band for good at t_in and ends 5 % of t_in later has been
    inside for less than its verdict's window (10 % of the run): no settling time, "never" in
    the table. Ended 50 % later, it has been inside for longer: settled at t_in."""
    t_in = settling_by_loop(limited["t"], limited["cross_track_error"],
                            limited["along_track_error"])
    assert t_in is not None and 20.0 < t_in < 300.0
    steps_in = round(t_in / 0.05)
    for steps, settles in ((steps_in + steps_in // 20, False), (steps_in + steps_in // 2, True)):
        data = paper_dict(steps * 0.05)
        data["actuators"] = {"thrust": [0, 10], "rudder_deg": [-25, 25]}
        result = Scenario.from_dict(data).run()
        assert abs(result["cross_track_error"][-1]) < 0.5  # it ends inside the band
        assert result.summary["settling_window_s"] == pytest.approx(0.1 * steps * 0.05)
        if settles:
            assert result.summary["settling_time_s"] == pytest.approx(t_in, abs=1e-9)
        else:
            assert result.summary["settling_time_s"] is None, (t_in, result.summary)
            assert re.search(r"settling time .*\]\s+never$", result.table(), re.MULTILINE)


def test_times_are_whole_steps_without_float_noise() -> None:
    """0.1 * 7 is 0.7000000000000001 in floats, and a count of saturated samples times their
    median spacing carried the spacing's noise (121.76999999988925 s): the summary's times are
    the step grid's, rounded to the step's decimals."""
    data = paper_dict(0.7)
    data["simulation"]["dt"] = 0.1
    assert 0.1 * 7 != 0.7
    assert Scenario.from_dict(data).run().summary["final_time_s"] == 0.7
    data = paper_dict(120.0)
    data["simulation"]["dt"] = 0.02
    data["actuators"] = {"thrust": [0, 10], "rudder_deg": [-25, 25]}
    result = Scenario.from_dict(data).run()
    saturated = int(np.count_nonzero((result["thrust_sat"] != 0) | (result["rudder_sat"] != 0)))
    assert saturated > 100
    assert result.summary["saturated_time_s"] == round(saturated * 0.02, 2)
    every = Scenario.from_dict({**data, "simulation": {**data["simulation"], "record_every": 7}})
    value = every.run().summary["saturated_time_s"]
    assert value == round(value, 2) and value == pytest.approx(saturated * 0.02, abs=7 * 0.02 * 20)


def test_settling_time_is_null_when_the_run_ends_outside() -> None:
    result = Scenario.from_dict(paper_dict(10.0)).run()  # still approaching at 10 s
    assert abs(result["cross_track_error"][-1]) >= 0.5 or abs(result["along_track_error"][-1]) >= 0.5
    assert result.summary["settling_time_s"] is None


def test_legs_of_a_waypoint_run(waypoint_run: Result) -> None:
    summary = waypoint_run.summary
    assert summary["waypoints_m"] == WAYPOINT_POINTS
    legs = summary["legs"]
    assert [entry["leg"] for entry in legs] == [0, 1]
    leg, t, cross = waypoint_run["leg"], waypoint_run["t"], waypoint_run["cross_track_error"]
    assert set(np.unique(leg)) == {0.0, 1.0}  # both legs flown
    for entry in legs:
        on = leg == entry["leg"]
        assert entry["start_s"] == pytest.approx(t[on][0], abs=1e-9)
        assert entry["max_cross_track_error_m"] == np.abs(cross[on]).max()
        assert entry["final_cross_track_error_m"] == cross[on][-1]
    assert legs[1]["start_s"] > legs[0]["start_s"]


def test_a_line_has_one_leg_and_unreached_legs_are_null(limited: Result) -> None:
    (entry,) = limited.summary["legs"]
    assert entry["leg"] == 0 and entry["start_s"] == limited["t"][0]
    assert entry["max_cross_track_error_m"] == np.abs(limited["cross_track_error"]).max()
    # A short run on the waypoints never reaches the second leg.
    data = paper_dict(5.0)
    data["trajectory"] = {"kind": "waypoints", "points": WAYPOINT_POINTS, "speed": 1.5}
    short = Scenario.from_dict(data).run()
    assert (short["leg"] == 0).all()
    assert short.summary["legs"][1] == {"leg": 1, "start_s": None,
                                        "max_cross_track_error_m": None,
                                        "final_cross_track_error_m": None}


def test_mission_keys_are_written_and_printed(limited: Result, tmp_path: Path) -> None:
    limited.write(tmp_path, figures=False)
    written = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    for key in ("saturated_time_s", "legs", "current_estimate_error_m_s", "settling_time_s",
                "actuators", "waypoints_m"):
        assert written[key] == limited.summary[key]
    table = limited.table()
    assert "time at an actuator limit [s]" in table and "settling time" in table


# ------------------------------------------------------------------------------ figures
def lines(figure: Figure) -> list[Line2D]:
    return [line for ax in figure.axes for line in ax.get_lines()]


def spans(ax: Any) -> list[tuple[float, float]]:
    """The axvspans of ``ax`` as (start, end) in data coordinates."""
    found = []
    for patch in ax.patches:
        if isinstance(patch, (Polygon, Rectangle)) and patch.get_label() != "_nolegend_":
            xy = patch.get_xy() if isinstance(patch, Polygon) else None
            if xy is None:
                x0 = patch.get_x()
                found.append((x0, x0 + patch.get_width()))
            else:
                found.append((float(np.min(xy[:, 0])), float(np.max(xy[:, 0]))))
    return found


def test_inputs_figure_draws_limits_commands_and_saturation(limited: Result) -> None:
    figure = plots.inputs_figure(limited)
    axes = figure.axes  # 4 rows x 2 columns, row-major
    thrust_ax, rudder_ax = axes[4], axes[6]  # the transient, where the inputs saturate
    levels = {round(float(line.get_ydata()[0]), 9) for line in thrust_ax.get_lines()
              if line.get_linestyle() == "-."}
    assert levels == {0.0, 10.0}
    levels = {round(float(line.get_ydata()[0]), 9) for line in rudder_ax.get_lines()
              if line.get_linestyle() == "-."}
    assert levels == {-25.0, 25.0}
    assert any(line.get_label().startswith("commanded") for line in thrust_ax.get_lines())
    assert thrust_ax.get_ylim()[0] < 0.0 and thrust_ax.get_ylim()[1] > 10.0
    # The shaded spans cover the samples at a limit, and only those (to a sample).
    t = limited["t"]
    split = len(thrust_ax.get_lines()[0].get_xdata())
    shaded = spans(thrust_ax)
    assert shaded
    sat = limited["thrust_sat"][:split] != 0
    for i in np.flatnonzero(sat):
        assert any(a <= t[i] <= b for a, b in shaded), t[i]
    assert len(shaded) <= plots.MAX_SPANS
    png = plots.figure_png(figure)
    assert png.startswith(b"\x89PNG")


def test_no_limit_lines_or_spans_without_limits() -> None:
    result = Scenario.from_dict(paper_dict(20.0)).run()
    figure = plots.inputs_figure(result)
    assert not any(line.get_label() == "actuator limits" for line in lines(figure))
    assert not any(line.get_label().startswith("commanded") for line in lines(figure))
    assert all(not ax.patches for ax in figure.axes)


def test_saturation_intervals_merge_and_stay_few() -> None:
    t = np.arange(11.0)
    flags = np.array([0, 1, 1, 0, 0, 0, 1, 0, 0, 0, 1], dtype=bool)
    assert plots.saturation_intervals(t, flags) == [(1.0, 3.0), (6.0, 7.0), (10.0, 10.0)]
    # Chattering: every other sample of 100,000 is one stretch.
    t = np.arange(100_000) * 0.01
    chatter = np.arange(100_000) % 2 == 0
    assert plots.saturation_intervals(t, chatter) == [(0.0, t[-1])]
    # 100 bursts 10 s apart (more than 0.2 % of the run) are cut to 50, still covering each.
    flags = np.zeros(100_000, dtype=bool)
    flags[::1000] = True
    assert len(plots.saturation_intervals(t, flags)) == 100
    merged = plots.saturation_intervals(t, flags, max_spans=50)
    assert len(merged) == 50
    for i in np.flatnonzero(flags):
        assert any(a <= t[i] <= b for a, b in merged)


def test_path_figure_draws_the_waypoints_and_legs(waypoint_run: Result) -> None:
    figure = plots.path_figure(waypoint_run)
    for ax in figure.axes:
        markers = [line for line in ax.get_lines() if line.get_label() == "waypoints"]
        assert len(markers) == 1
        east, north = markers[0].get_data()
        assert list(zip(north, east)) == [tuple(p) for p in WAYPOINT_POINTS]
        assert any(line.get_label() == "legs" for line in ax.get_lines())


def test_path_figure_of_a_line_has_no_waypoints(limited: Result) -> None:
    figure = plots.path_figure(limited)
    assert not any(line.get_label() in ("waypoints", "legs") for line in lines(figure))
