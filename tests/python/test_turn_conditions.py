"""The turn and curvature conditions of a curved path (``handpos._handpos.turn_conditions``,
issue 20), and the path dict they take, from Python.

The bounds are checked against a steady turn simulated here (RK4 of ``Vessel.derivative``,
the matrices of eq. 1, with the rudder held), not against the module's own numbers.
"""

import math

import numpy as np
import pytest

import handpos
from handpos import _handpos

RUDDER = 0.4363  # data/vessels/lauv.toml [limits], 25 deg
LIMITS = [-RUDDER, RUDDER]
SURVEY = [
    [0.0, 0.0], [200.0, 0.0], [200.0, 40.0], [0.0, 40.0], [0.0, 80.0], [200.0, 80.0],
    [200.0, 120.0], [0.0, 120.0], [0.0, 160.0], [200.0, 160.0], [200.0, 200.0], [0.0, 200.0],
]
KEYS = {"name", "piece", "piece_kind", "s_start_m", "length_m", "value", "bound", "relation",
        "holds", "description", "equation"}


def simulated_yaw_rate(vessel, speed, rudder):
    """The steady yaw rate with the rudder held and the surge held at `speed` by the thrust
    (the surge row's balance plus a proportional term), RK4 until r settles."""
    m, d, b = (np.asarray(x) for x in (vessel.mass, vessel.damping, vessel.actuation))
    y = np.array([0.0, 0.0, 0.0, speed, 0.0, 0.0])
    dt, last = 0.02, math.nan
    for step in range(50_000):
        u, v, r = y[3:]
        thrust = (d[0, 0] * u - (m[1, 1] * v + m[1, 2] * r) * r + 5.0 * m[0, 0] * (speed - u)) / b[0, 0]
        f = [thrust, rudder]
        k1 = np.asarray(vessel.derivative(y, f, [0.0, 0.0]))
        k2 = np.asarray(vessel.derivative(y + dt / 2 * k1, f, [0.0, 0.0]))
        k3 = np.asarray(vessel.derivative(y + dt / 2 * k2, f, [0.0, 0.0]))
        k4 = np.asarray(vessel.derivative(y + dt * k3, f, [0.0, 0.0]))
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if step > 100 and abs(y[5] - last) < 1e-13:
            return y[5]
        last = y[5]
    raise AssertionError("the turn did not settle")


@pytest.fixture(scope="module")
def lauv():
    return handpos.Vessel.lauv()


@pytest.fixture(scope="module")
def yaw_bound_m(lauv):
    """The smallest radius at 1 m/s with 20 % of the rudder held back, from the simulation."""
    return 1.0 / (0.8 * abs(simulated_yaw_rate(lauv, 1.0, RUDDER)))


def test_min_turn_radius_is_the_simulated_turn_with_the_margin(lauv, yaw_bound_m):
    assert _handpos.min_turn_radius_m(lauv, 1.0, RUDDER) == pytest.approx(yaw_bound_m, rel=1e-8)


def test_a_rounded_lawnmower_fails_only_its_corners_when_too_tight(lauv, yaw_bound_m):
    tight = {"kind": "rounded", "points_m": SURVEY, "turn_radius_m": 0.9 * yaw_bound_m}
    report = _handpos.turn_conditions(lauv, tight, 1.0, 1.0, rudder_limits_rad=LIMITS)
    assert report and all(set(c) == KEYS for c in report)
    assert all("turn" in c["name"] for c in report)
    failed = {(c["piece_kind"], c["name"]) for c in report if not c["holds"]}
    assert ("corner", "turn_yaw_rate") in failed
    assert all(kind == "corner" for kind, _ in failed)
    # Ten corners, eleven straights, four conditions each, in order along the path.
    assert len(report) == 4 * 21
    assert [c["s_start_m"] for c in report] == sorted(c["s_start_m"] for c in report)
    wide = dict(tight, turn_radius_m=10.0)
    assert all(c["holds"] for c in _handpos.turn_conditions(lauv, wide, 1.0, 1.0, rudder_limits_rad=LIMITS))


def test_ideal_actuators_hold_the_yaw_rate_on_any_circle(lauv, yaw_bound_m):
    circle = {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": 0.9 * yaw_bound_m, "clockwise": True}
    limited = _handpos.turn_conditions(lauv, circle, 1.0, 1.0, rudder_limits_rad=LIMITS)
    ideal = _handpos.turn_conditions(lauv, circle, 1.0, 1.0)
    yaw = lambda report: next(c for c in report if c["name"] == "turn_yaw_rate")
    assert not yaw(limited)["holds"]
    assert yaw(ideal)["holds"] and math.isinf(yaw(ideal)["bound"])
    assert yaw(limited)["value"] == pytest.approx(1.0 / (0.9 * yaw_bound_m))


def test_the_thrust_on_a_tight_turn_is_the_surge_row_s_balance(lauv):
    # A circle of 1.2 m at 1 m/s: the steady turn's u, v, r (from the condition's own
    # hand-distance bound |l - x_c|, x_c = X/Y) must make the surge row of Vessel.derivative
    # balance with the thrust the condition reports.
    circle = {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": 1.2, "clockwise": True}
    report = _handpos.turn_conditions(lauv, circle, 1.0, 1.0, rudder_limits_rad=LIMITS, thrust_limits_n=[0.0, 10.0])
    by_name = {c["name"]: c for c in report}
    x_c = 1.0 - by_name["turn_hand_distance"]["bound"]
    r = 1.0 / 1.2
    u = math.sqrt(1.0 - ((1.0 - x_c) / 1.2) ** 2)
    thrust = by_name["turn_thrust"]["value"]
    surge_rate = lauv.derivative([0, 0, 0, u, -x_c * r, r], [thrust, 0.0], [0.0, 0.0])[3]
    assert abs(surge_rate) < 1e-9
    assert thrust > 10.0 and not by_name["turn_thrust"]["holds"] and by_name["turn_thrust"]["bound"] == 8.0
    assert by_name["turn_yaw_rate"]["holds"] and by_name["turn_hand_distance"]["holds"]
    assert "no thrust limit" in _handpos.turn_conditions(lauv, circle, 1.0, 1.0)[1]["description"]


def test_the_smallest_turn_radius_passes_and_just_below_it_fails(lauv):
    limits = {"rudder_limits_rad": LIMITS, "thrust_limits_n": [0.0, 10.0]}
    radius = _handpos.smallest_turn_radius_m(lauv, 1.0, 1.0, **limits)
    assert 1.5 < radius < 2.0  # the thrust binds (the Rust test balances it against Vessel.derivative)
    for factor, holds in ((0.99, False), (1.01, True)):
        circle = {"kind": "circle", "centre_m": [0.0, 0.0], "radius_m": factor * radius}
        report = _handpos.turn_conditions(lauv, circle, 1.0, 1.0, **limits)
        assert all(c["holds"] for c in report) is holds
    assert _handpos.smallest_turn_radius_m(lauv, 1.0, 1.0) < radius


def test_path_following_reports_the_start_s_tube(lauv):
    arc = {"kind": "arc", "centre_m": [0.0, 0.0], "radius_m": 10.0, "start_angle_rad": 0.0,
           "sweep_rad": math.pi, "clockwise": True}
    for start, inside in (([0.0, 5.0], True), ([0.0, 25.0], False)):
        report = _handpos.turn_conditions(lauv, arc, 1.0, 1.0, start_position_m=start, mode="path_following")
        tube = report[-1]
        assert tube["name"] == "curvature_tube" and tube["holds"] is inside
        assert tube["value"] == pytest.approx(abs(math.hypot(*start) - 10.0))


@pytest.mark.parametrize(
    "path, words",
    [
        ({"kind": "circle", "centre_m": [0, 0], "radius_m": -1}, 'path["radius_m"] must be > 0, got -1'),
        ({"kind": "arc", "centre_m": [0, 0], "radius_m": 5}, 'missing key "sweep_rad"'),
        ({"kind": "segment", "start_m": [0, 0], "end_m": [1, 0], "radius_m": 3}, 'unknown key "radius_m"'),
        ({"kind": "ellipse"}, 'path["kind"] must be one of'),
        ({"radius_m": 3}, 'missing key "kind"'),
        ({"kind": "rounded", "points_m": "abc", "turn_radius_m": 3}, 'path["points_m"] must be a sequence'),
        ({"kind": "rounded", "points_m": [[0, 0], [1, math.nan]], "turn_radius_m": 3}, 'path["points_m"][1][1] must be finite'),
        ({"kind": "spline", "points_m": [[0, 0], [1, 0], [2, 1]], "catmull_rom": "cubic"}, 'path["catmull_rom"] must be one of'),
        ({"kind": "circle", "centre_m": [0, 0], "radius_m": 3, "clockwise": 1}, 'path["clockwise"] must be True or False'),
        ({"kind": "rounded", "points_m": [[0, 0], [10, 0], [10, 10]], "turn_radius_m": 8}, "corner"),
        ([1, 2], "path must be a dict"),
    ],
)
def test_a_bad_path_is_refused_by_name(lauv, path, words):
    with pytest.raises(handpos.HandposError) as e:
        _handpos.turn_conditions(lauv, path, 1.0, 1.0)
    assert words in str(e.value)


def test_bad_arguments_are_refused_by_name(lauv):
    circle = {"kind": "circle", "centre_m": [0, 0], "radius_m": 10}
    for kwargs, words in (
        ({"rudder_limits_rad": [0.4, -0.4]}, "rudder"),
        ({"rudder_limits_rad": [0.4]}, "rudder_limits_rad"),
        ({"thrust_limits_n": [10, 0]}, "thrust"),
        ({"start_position_m": [0, math.inf]}, "start_position_m"),
        ({"mode": "ilos"}, "mode"),
    ):
        with pytest.raises(handpos.HandposError, match=words):
            _handpos.turn_conditions(lauv, circle, 1.0, 1.0, **kwargs)
    with pytest.raises(handpos.HandposError, match="speed"):
        _handpos.turn_conditions(lauv, circle, 0.0, 1.0)
    with pytest.raises(handpos.HandposError, match="hand distance"):
        _handpos.turn_conditions(lauv, circle, 1.0, -1.0)
    with pytest.raises(handpos.HandposError, match="rudder limit"):
        _handpos.min_turn_radius_m(lauv, 1.0, 0.0)


def test_every_kind_of_path_dict_is_taken(lauv):
    for path in (
        {"kind": "segment", "start_m": [0, 0], "end_m": [100, 0]},
        {"kind": "arc", "centre_m": [0, 0], "radius_m": 20, "sweep_rad": 1.0},
        {"kind": "circle", "centre_m": [0, 0], "radius_m": 20, "start_angle_rad": 0.5, "clockwise": False},
        {"kind": "rounded", "points_m": SURVEY, "turn_radius_m": 10},
        {"kind": "spline", "points_m": [[0, 0], [50, 10], [100, -10], [150, 0]]},
        {"kind": "spline", "points_m": np.array([[0, 0], [50, 10], [100, -10]]), "catmull_rom": "chordal"},
    ):
        report = _handpos.turn_conditions(lauv, path, 1.0, 1.0, rudder_limits_rad=LIMITS)
        assert report and all(c["holds"] for c in report), (path, [c for c in report if not c["holds"]])
        kinds = {c["piece_kind"] for c in report}
        assert kinds <= {"straight", "arc", "corner", "spline"}
