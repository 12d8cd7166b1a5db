"""Curved references in scenario files (issue 20): ``[trajectory] kind = "circle"``,
``kind = "spline"`` and ``kind = "waypoints"`` with ``turn_radius``, their errors by key, the
World they build (``World(path=...)``), and the paper's world flying a 30 m circle."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Scenario, ScenarioError
from handpos import _handpos as native
from handpos import cli
from handpos.scenario import CircleConfig, SplineConfig, WaypointsConfig, curve_of

PAPER_FILE = Path(handpos.__file__).parent / "scenarios" / "paper.toml"
CIRCLE: dict[str, Any] = {"kind": "circle", "centre": [0.0, 0.0], "radius": 30.0, "speed": 1.0,
                          "start_angle_deg": 90.0}
SPLINE: dict[str, Any] = {"kind": "spline", "points": [[0, 0], [40, 10], [80, -10], [120, 0]],
                          "speed": 1.0}
ROUNDED: dict[str, Any] = {"kind": "waypoints", "points": [[0, 0], [100, 0], [100, 60]],
                           "speed": 1.0, "turn_radius": 10.0}


def paper_dict() -> dict[str, Any]:
    return tomllib.loads(PAPER_FILE.read_text(encoding="utf-8"))


def with_trajectory(table: dict[str, Any], **changes: Any) -> dict[str, Any]:
    data = paper_dict()
    data["trajectory"] = {**copy.deepcopy(table), **changes}
    for key in [k for k, v in data["trajectory"].items() if v is None]:
        del data["trajectory"][key]
    return data


# ------------------------------------------------------------------------------ loading
def test_each_kind_loads_and_writes_itself_back() -> None:
    circle = Scenario.from_dict(with_trajectory(CIRCLE))
    assert circle.trajectory == CircleConfig(centre_m=(0.0, 0.0), radius_m=30.0, speed_m_s=1.0,
                                             clockwise=False, start_angle_deg=90.0)
    spline = Scenario.from_dict(with_trajectory(SPLINE))
    assert spline.trajectory == SplineConfig(
        points_m=((0.0, 0.0), (40.0, 10.0), (80.0, -10.0), (120.0, 0.0)), speed_m_s=1.0,
        catmull_rom="centripetal")
    rounded = Scenario.from_dict(with_trajectory(ROUNDED))
    assert isinstance(rounded.trajectory, WaypointsConfig)
    assert rounded.trajectory.turn_radius_m == 10.0
    assert rounded.trajectory.speeds_m_s == (1.0, 1.0)
    for s in (circle, spline, rounded):
        assert Scenario.from_dict(s.to_dict()) == s
        assert Scenario.from_toml_str(s.to_toml_str()) == s
    # Options given.
    cw = Scenario.from_dict(with_trajectory(CIRCLE, clockwise=True))
    assert cw.trajectory.clockwise and Scenario.from_toml_str(cw.to_toml_str()) == cw  # type: ignore[union-attr]
    chordal = Scenario.from_dict(with_trajectory(SPLINE, catmull_rom="chordal"))
    assert chordal.trajectory.catmull_rom == "chordal"  # type: ignore[union-attr]


def test_the_world_path_of_each_kind() -> None:
    """The World's path dict, as handpos_py's path.rs takes it: the circle's position angle
    in radians, the reference at the path's start at t0."""
    _, circle = Scenario.from_dict(with_trajectory(CIRCLE, clockwise=True))._world_parts()
    assert circle["path"] == {
        "path": {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": 30.0,
                 "start_angle_rad": math.pi / 2, "clockwise": True},
        "speed_m_s": 1.0, "s0_m": 0.0, "t0_s": 0.0}
    assert "waypoints" not in circle
    _, spline = Scenario.from_dict(with_trajectory(SPLINE, catmull_rom="uniform"))._world_parts()
    assert spline["path"]["path"] == {
        "kind": "spline", "points_m": [[0.0, 0.0], [40.0, 10.0], [80.0, -10.0], [120.0, 0.0]],
        "catmull_rom": "uniform"}
    _, rounded = Scenario.from_dict(with_trajectory(ROUNDED, t0=5.0))._world_parts()
    assert rounded["path"] == {
        "path": {"kind": "rounded", "points_m": [[0.0, 0.0], [100.0, 0.0], [100.0, 60.0]],
                 "turn_radius_m": 10.0},
        "speed_m_s": 1.0, "s0_m": 0.0, "t0_s": 5.0}
    assert "waypoints" not in rounded


def test_waypoints_without_turn_radius_build_the_world_as_before() -> None:
    """Sharp corners: the legs of World(waypoints=...), no path, exactly the arguments the
    scenario gave before turn_radius existed."""
    data = with_trajectory({**ROUNDED, "turn_radius": None})
    scenario = Scenario.from_dict(data)
    assert curve_of(scenario.trajectory) is None
    _, parts = scenario._world_parts()
    assert "path" not in parts
    assert parts["waypoints"] == {"points_m": [[0.0, 0.0], [100.0, 0.0], [100.0, 60.0]],
                                  "speeds_m_s": [1.0, 1.0], "t0_s": 0.0,
                                  "switch_distance_m": 0.0}
    assert "turn_radius" not in scenario.to_dict()["trajectory"]


def test_the_controller_starts_on_the_tangent_at_the_path_start() -> None:
    """The tangent of a counter-clockwise circle at position angle theta is theta - 90 deg
    (chi = theta - pi/2, path.rs), clockwise theta + 90 deg; a spline's first the first
    chord's."""
    ccw = Scenario.from_dict(with_trajectory(CIRCLE, start_angle_deg=30.0)).trajectory
    assert isinstance(ccw, CircleConfig)
    np.testing.assert_allclose(ccw.start_m, (30 * math.cos(math.radians(30)),
                                             30 * math.sin(math.radians(30))), atol=1e-12)
    # The start moving counter-clockwise: d/dtheta of c + R (cos, sin), reversed.
    tangent = (math.sin(math.radians(30)), -math.cos(math.radians(30)))
    assert math.isclose(ccw.course_rad, math.atan2(tangent[1], tangent[0]), abs_tol=1e-12)
    cw = Scenario.from_dict(with_trajectory(CIRCLE, start_angle_deg=30.0, clockwise=True))
    assert math.isclose(cw.trajectory.course_rad, math.radians(120.0))  # type: ignore[union-attr]
    spline = Scenario.from_dict(with_trajectory(SPLINE)).trajectory
    assert math.isclose(spline.course_rad, math.atan2(10, 40))  # type: ignore[union-attr]


# ------------------------------------------------------------------------------ errors by key
LOAD_ERRORS: list[tuple[str, dict[str, Any], str, str]] = [
    ("zero radius", with_trajectory(CIRCLE, radius=0), "radius", "must be > 0, got 0.0"),
    ("negative radius", with_trajectory(CIRCLE, radius=-1), "radius", "must be > 0, got -1.0"),
    ("missing centre", with_trajectory(CIRCLE, centre=None), "centre", "missing required key"),
    ("centre of 3", with_trajectory(CIRCLE, centre=[0, 0, 0]), "centre",
     "expected 2 numbers, got 3"),
    ("clockwise a number", with_trajectory(CIRCLE, clockwise=1), "clockwise",
     "expected a boolean (true or false), got number 1"),
    ("zero speed", with_trajectory(CIRCLE, speed=0), "speed", "must be > 0, got 0.0"),
    ("start angle in radians' name", with_trajectory(CIRCLE, start_angle_rad=1.0),
     "start_angle_rad", "unknown key (did you mean 'start_angle_deg'?)"),
    ("circle with points", with_trajectory(CIRCLE, points=[[0, 0], [1, 0]]), "points",
     "unknown key for kind = 'circle'"),
    ("spline of one point", with_trajectory(SPLINE, points=[[0, 0]]), "points",
     "expected at least 2 points, got 1"),
    ("spline repeated point", with_trajectory(SPLINE, points=[[0, 0], [5, 5], [5, 5]]),
     "points", "equals points[1] (consecutive points must be distinct)"),
    ("spline of 65 points", with_trajectory(SPLINE, points=[[i, 0] for i in range(65)]),
     "points", "at most 64 points on a curved path, got 65"),
    ("misspelt catmull_rom", with_trajectory(SPLINE, catmull_rom="centripetl"), "catmull_rom",
     "expected one of 'uniform', 'centripetal', 'chordal', got 'centripetl' (did you mean "
     "'centripetal'?)"),
    ("spline without speed", with_trajectory(SPLINE, speed=None), "speed",
     "missing required key"),
    ("turn radius zero", with_trajectory(ROUNDED, turn_radius=0), "turn_radius",
     "must be > 0, got 0.0"),
    ("turn radius negative", with_trajectory(ROUNDED, turn_radius=-1), "turn_radius",
     "must be > 0, got -1.0"),
    # 90 deg at points[1]: R tan(45 deg) = R must be <= half of the 60 m leg.
    ("turn radius too large", with_trajectory(ROUNDED, turn_radius=30.5), "turn_radius",
     "30.5 m does not fit at the corner points[1] (a turn of 90 deg): its arc's tangent length "
     "R tan(|turn|/2) = 30.5 m exceeds half the shorter adjacent leg (30 m)"),
    ("a reversal never fits", with_trajectory(ROUNDED, points=[[0, 0], [50, 0], [0, 0]],
                                              turn_radius=0.01), "turn_radius",
     "0.01 m does not fit at the corner points[1] (a turn of 180 deg)"),
    ("turn radius with per-leg speeds", with_trajectory(ROUNDED, speed=None, speeds=[1, 2]),
     "speeds", "cannot be combined with turn_radius (a path with rounded corners has one "
     "speed: give speed)"),
    ("turn radius with switch distance", with_trajectory(ROUNDED, switch_distance=2.0),
     "switch_distance", "cannot be combined with turn_radius"),
    ("turn radius not a number", with_trajectory(ROUNDED, turn_radius="10"), "turn_radius",
     "expected a number, got string '10'"),
]


@pytest.mark.parametrize(("data", "key", "problem"), [c[1:] for c in LOAD_ERRORS],
                         ids=[c[0] for c in LOAD_ERRORS])
def test_errors_name_the_key(data: dict[str, Any], key: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, source="s.toml")
    message = str(info.value)
    assert message.startswith(f"s.toml: [trajectory] {key}"), message
    assert problem in message, message
    assert (info.value.table, info.value.key) == ("trajectory", key)


def test_a_turn_radius_that_just_fits_loads() -> None:
    """R = 30 m at the 90 deg corner: R tan(45 deg) = 30 m, half the 60 m leg, fits."""
    Scenario.from_dict(with_trajectory(ROUNDED, turn_radius=30.0))


def test_the_kind_lists_the_new_kinds() -> None:
    with pytest.raises(ScenarioError, match="expected one of 'line', 'waypoints', 'circle', "
                                            "'spline', got 'ellipse'"):
        Scenario.from_dict(with_trajectory({"kind": "ellipse"}))


def test_a_native_path_error_names_the_key() -> None:
    """What only the core judges (here: a radius made invalid past the loader, in the
    dataclasses) reaches the user under the scenario's key."""
    s = Scenario.from_dict(with_trajectory(CIRCLE))
    bad = dataclasses.replace(s, trajectory=dataclasses.replace(s.trajectory, radius_m=-2.0))
    with pytest.raises(ScenarioError) as info:
        bad.world()
    assert str(info.value).startswith("<dict>: [trajectory] radius: "), str(info.value)
    assert info.value.key == "radius"
    rounded = Scenario.from_dict(with_trajectory(ROUNDED))
    bad = dataclasses.replace(rounded, trajectory=dataclasses.replace(rounded.trajectory,
                                                                       turn_radius_m=31.0))
    with pytest.raises(ScenarioError) as info:
        bad.world()
    assert str(info.value).startswith("<dict>: [trajectory] turn_radius: "), str(info.value)
    assert "index 1" in str(info.value)


# ------------------------------------------------------------------------------ World
def circle_world(**path: Any) -> native.World:
    return native.World((-0.05, 0.16), path={
        "path": {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": 30.0, **path},
        "speed_m_s": 1.0})


def test_world_takes_a_path_and_gives_it_back() -> None:
    w = circle_world()
    assert w.path == {"path": {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": 30.0,
                               "start_angle_rad": 0.0, "clockwise": False},
                      "speed_m_s": 1.0, "s0_m": 0.0, "t0_s": 0.0}
    assert native.World((-0.05, 0.16)).path is None
    assert w == circle_world() and w != circle_world(clockwise=True)
    assert w != native.World((-0.05, 0.16))
    assert pickle.loads(pickle.dumps(w)) == w
    assert copy.deepcopy(w).path == w.path
    assert "path=" in repr(w)


@pytest.mark.parametrize(("path", "words"), [
    ({"path": {"kind": "circle", "centre_m": [0, 0], "radius_m": 30}, "speed_m_s": 0.0},
     'path["speed_m_s"] must be finite and > 0, got 0.0'),
    ({"path": {"kind": "circle", "centre_m": [0, 0], "radius_m": 30}, "speed_m_s": 1.0,
      "s0_m": math.nan}, 'path["s0_m"] must be finite'),
    ({"path": {"kind": "circle", "centre_m": [0, 0], "radius_m": 30}, "speed": 1.0},
     'path: unknown key "speed"'),
    ({"speed_m_s": 1.0}, 'path: missing key "path"'),
    ({"path": {"kind": "circle", "centre_m": [0, 0], "radius_m": -1}, "speed_m_s": 1.0},
     'path["path"]["radius_m"] must be > 0'),
])
def test_world_refuses_a_bad_path_by_name(path: dict[str, Any], words: str) -> None:
    with pytest.raises(native.ConfigError) as info:
        native.World((0.0, 0.0), path=path)
    assert words in str(info.value), str(info.value)


def test_world_refuses_path_and_waypoints_together() -> None:
    with pytest.raises(native.ConfigError, match="path and waypoints cannot be combined"):
        native.World((0.0, 0.0), waypoints={"points_m": [[0, 0], [10, 0]], "speeds_m_s": 1.0},
                     path={"path": {"kind": "circle", "centre_m": [0, 0], "radius_m": 30},
                           "speed_m_s": 1.0})


def test_a_simulator_on_a_path_pickles_and_continues_bit_for_bit() -> None:
    scenario = Scenario.from_dict(with_trajectory(CIRCLE))
    _, _, simulator = scenario.build()
    assert simulator.world.path == scenario.world().path
    simulator.run(20.0)
    restored = pickle.loads(pickle.dumps(simulator))
    assert restored.world == simulator.world
    a, b = simulator.run(30.0), restored.run(30.0)
    for key in ("t", "x", "y", "psi", "hx", "hy", "ref_x", "ref_y"):
        np.testing.assert_array_equal(a[key], b[key])


def test_continuous_sampling_on_a_curve_is_refused_under_simulation() -> None:
    data = with_trajectory(CIRCLE)
    data["simulation"]["sampling"] = "continuous"
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data).build()
    assert info.value.table == "simulation", str(info.value)


# ------------------------------------------------------------------------------ flying a circle
R_M, U_M_S = 30.0, 1.0
THETA0 = math.radians(90.0)
DURATION_S = 1000.0


def circle_reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference on the counter-clockwise circle from its own equation: at position angle
    theta(t) = theta0 - u t / R about the centre, c + R (cos theta, sin theta)."""
    theta = THETA0 - U_M_S * t / R_M
    return R_M * np.cos(theta), R_M * np.sin(theta)


def circle_scenario() -> Scenario:
    data = with_trajectory(CIRCLE)
    data["simulation"]["duration"] = DURATION_S
    return Scenario.from_dict(data)


def check_settled_on_circle(t: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> None:
    end = t >= t[-1] - 50.0
    radius = np.hypot(hx[end], hy[end])
    assert np.max(np.abs(radius - R_M)) < 1e-3, np.max(np.abs(radius - R_M))
    ref_x, ref_y = circle_reference(t[end])
    assert np.max(np.hypot(hx[end] - ref_x, hy[end] - ref_y)) < 1e-3


@pytest.fixture(scope="module")
def circle_run() -> handpos.Result:
    return circle_scenario().run()


def test_the_paper_world_settles_on_a_30_m_circle(circle_run: handpos.Result) -> None:
    """Tracking a 30 m circle at 1 m/s in the paper's current with the paper's vessel and
    gains: h within 1e-3 m of the circle, and of the reference point on it, at the end (from
    the recorded h against the circle's own equation)."""
    r = circle_run
    assert not r.diverged
    check_settled_on_circle(r["t"], r["hx"], r["hy"])
    # The recorded reference is the circle's point too.
    ref_x, ref_y = circle_reference(r["t"])
    assert np.max(np.hypot(r["ref_x"] - ref_x, r["ref_y"] - ref_y)) < 1e-9
    assert r.summary["path"]["kind"] == "circle"


def test_the_heading_gains_one_turn_per_lap(circle_run: handpos.Result) -> None:
    """Counter-clockwise: the course falls by 2 pi per lap (u_d T / (2 pi R) laps). The
    recorded (unwrapped) psi over the last two laps falls by 4 pi, and from the start it has
    turned as the reference's course has, to within less than half a turn (no extra spins:
    the heading differs from the course by the start's 45 deg and the crab angle)."""
    t, psi = circle_run["t"], circle_run["psi"]
    lap_s = 2 * math.pi * R_M / U_M_S
    start = np.searchsorted(t, t[-1] - 2 * lap_s)
    turned = psi[-1] - psi[start]
    assert abs(turned - (-4 * math.pi)) < 0.05, turned
    course_turned = -U_M_S * (t[-1] - t[0]) / R_M
    assert abs((psi[-1] - psi[0]) - course_turned) < math.pi / 2
    # Every lap: the heading's turns, counted, equal the laps.
    laps = int((t[-1] - t[0]) // lap_s)
    marks = np.searchsorted(t, t[0] + lap_s * np.arange(laps + 1))
    per_lap = np.diff(psi[marks]) / (-2 * math.pi)
    np.testing.assert_allclose(per_lap[2:], 1.0, atol=0.02)


def test_handpos_run_flies_the_circle(tmp_path: Path) -> None:
    """The same from the command line: a circle scenario file, ``handpos run``, its
    trajectory.csv read back."""
    file = tmp_path / "circle.toml"
    file.write_text(circle_scenario().to_toml_str(), encoding="utf-8")
    out = tmp_path / "out"
    assert cli.main(["run", str(file), "--out", str(out), "--quiet"]) == 0
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    check_settled_on_circle(table["t"], table["hx"], table["hy"])


def test_the_path_figure_draws_the_circle(circle_run: handpos.Result) -> None:
    from handpos.plots import path_figure

    figure = path_figure(circle_run)
    ax = figure.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert "circle (R = 30 m)" in labels and "reference path" in labels
    drawn = ax.get_lines()[labels.index("circle (R = 30 m)")]
    east, north = (np.asarray(v, dtype=np.float64) for v in drawn.get_data())
    np.testing.assert_allclose(np.hypot(north, east), R_M, rtol=1e-12)
    assert ax.get_aspect() == 1.0


def test_compare_flies_the_three_controllers_on_a_circle() -> None:
    """handpos compare on a curved path: each controller flies the circle, and the table's
    pivot cross-track error is the pivot's distance to the circle from the circle's own
    equation: counter-clockwise, the normal to starboard of the travel points away from the
    centre, so the error is |p - c| - R."""
    from handpos.comparison import compare, pivot_cross_track_error

    data = with_trajectory(CIRCLE)
    data["simulation"] = {**data["simulation"], "dt": 0.05, "duration": 400.0}
    scenario = Scenario.from_dict(data, source="circle.toml")
    comparison = compare(scenario, figures=False)
    assert [r["controller"] for r in comparison.rows] == ["tracking", "path_following", "ilos"]
    for name, result in comparison.results.items():
        cross = pivot_cross_track_error(result, comparison.scenarios[name])
        expected = np.hypot(result["x"], result["y"]) - R_M
        np.testing.assert_allclose(cross, expected, atol=1e-9)
        row = comparison.row(name)
        assert row["final_cross_track_error_m"] == pytest.approx(float(expected[-1]), abs=1e-9)
        # Each run ends near the circle (the pivot inside h's circle on the turn, ILOS's own).
        assert abs(row["final_cross_track_error_m"]) < 1.0, (name, row)
    assert comparison.row("tracking")["along_track_timing_error_s"] is not None


def test_rounded_corners_cost_nothing_once_settled_where_sharp_ones_cost_a_metre() -> None:
    """lauv-survey-rounded against lauv-survey (same vessel, gains, limits, current, start):
    with the turn's acceleration fed forward and the limits not reached on a 10 m arc, h
    follows every turn after the start's transient (legs 3 on) to a millimetre, where every
    sharp corner overshoots by more than a metre."""
    sharp = Scenario.from_name("lauv-survey").run()
    rounded = Scenario.from_name("lauv-survey-rounded").run()
    assert sharp.converged and rounded.converged
    for leg in range(3, 11):
        on_sharp, on_rounded = sharp["leg"] == leg, rounded["leg"] == leg
        assert on_rounded.any() and on_sharp.any()
        assert np.abs(sharp["cross_track_error"][on_sharp]).max() > 1.0
        error = np.hypot(rounded["cross_track_error"][on_rounded], rounded["along_track_error"][on_rounded])
        assert error.max() < 1e-3, (leg, error.max())
    # The rounded run reaches a limit only at the start.
    saturated = (rounded["thrust_sat"] != 0) | (rounded["rudder_sat"] != 0)
    assert rounded["t"][saturated].max() < 10.0


def test_check_gives_the_turn_conditions_and_fails_a_turn_too_tight_by_name() -> None:
    """The shipped rounded survey passes every turn condition; a 1.2 m circle with the
    LAUV's limits fails turn_thrust (the surge row on that turn needs more than 80 % of the
    thrust range, helper cond's derivation) and the check fails."""
    report = Scenario.from_name("lauv-survey-rounded").check()
    turns = report["turns"]  # type: ignore[typeddict-item]
    assert turns and all(t["holds"] for t in turns)
    assert {t["name"] for t in turns} >= {"turn_yaw_rate", "turn_thrust", "turn_hand_distance", "turn_zero_dynamics"}
    data = with_trajectory(CIRCLE, radius=1.2, centre=[0.0, 0.0])
    data["actuators"] = {"thrust": [0.0, 10.0], "rudder_deg": [-25.0, 25.0], "anti_windup": True}
    report = Scenario.from_dict(data, source="tight.toml").check()
    failed = [c["name"] for c in report["conditions"] if not c["holds"]]
    assert "turn_thrust" in failed and not report["ok"]


def test_a_sweep_flies_the_rounded_survey_and_varies_its_turn_radius() -> None:
    """Sweeps take every reference kind: the rounded survey's turn radius and start heading
    varied, run on the batch engine, each row the batch engine's for that run's scenario."""
    from handpos import sweeps

    spec = sweeps.load_sweep({"base": "lauv-survey-rounded", "samples": 1, "duration_s": 400.0,
                              "vary": {"trajectory.turn_radius": {"values": [5.0, 15.0]},
                                       "initial.heading_deg": {"values": [0.0, 90.0]}}})
    result = handpos.sweep(spec, workers=1)
    assert result.complete and len(result) == 4
    radii = [spec.scenario(r).trajectory.turn_radius_m for r in range(4)]  # type: ignore[union-attr]
    assert sorted(radii) == [5.0, 5.0, 15.0, 15.0]
    simulators = [spec.scenario(r).build()[2] for r in range(4)]
    direct = handpos._handpos.run_batch(simulators, spec.duration_s, workers=1)
    np.testing.assert_array_equal(direct["final_cross_m"], result.table["final_cross_m"])
    # 400 s: past the start and two corners, every run back on the path.
    assert np.all(np.abs(result.table["final_cross_m"]) < 0.1)


def test_tune_refuses_a_curved_path_by_name() -> None:
    """handpos tune places each axis of a line's frame on its own, and a curved path needs one
    set of gains for both: refused with the key, exit 2, rather than tune the start's tangent."""
    from handpos.tuning import TuneError, tune

    with pytest.raises(TuneError) as info:
        tune(Scenario.from_name("lauv-survey-rounded"), verify=False)
    assert "[trajectory] kind = 'waypoints' with turn_radius" in str(info.value)
    assert "not tuned yet" in str(info.value)


def test_check_and_run_of_ilos_on_a_curve_in_the_centre_frame_at_10_hz(tmp_path: Path) -> None:
    """As a user flies it: the shipped USV (given about its centre, 10 Hz, thrust ahead only,
    rudder +-30 deg) with ILOS on a circle. check gives its report, saying that the turn
    conditions (derived for a hand position l > 0) are not ILOS's, instead of failing on l = 0;
    run flies it."""
    data = tomllib.loads((PAPER_FILE.parent / "usv.toml").read_text(encoding="utf-8"))
    data["controller"] = {"mode": "ilos"}
    data["trajectory"] = {"kind": "circle", "centre": [0.0, 0.0], "radius": 20.0, "speed": 1.0,
                          "clockwise": True}
    data["initial"] = {"position": [22.0, 0.0], "heading_deg": 90.0, "velocity": [0.0, 0.0, 0.0]}
    data["simulation"] = {**data["simulation"], "duration": 200.0}
    scenario = Scenario.from_dict(data, source="usv-ilos-circle.toml")
    report = scenario.check()
    assert report["turns"] == [] and "ILOS" in report["turns_note"]  # type: ignore[typeddict-item]
    result = scenario.run()
    assert len(result["t"]) == 2001 and not result.diverged
