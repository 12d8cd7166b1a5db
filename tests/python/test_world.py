"""The simulator's world from Python: actuator limits with anti-windup, a plant beyond the model,
a drifting current, navigation noise and a waypoint path; recorded as the CSV columns say."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Controller, Line, Result, Simulator, Vessel

CURRENT = (-0.05, 0.16)
PSI0 = math.radians(45)
START = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
LIMITS = {"thrust_n": [0.0, 10.0], "rudder_rad": [-math.radians(25), math.radians(25)]}


def controller(mode: Any = "tracking", line: Line | None = None) -> Controller:
    return Controller(Vessel.lauv(), line or Line(speed_m_s=1.0), 1.0, kp=[0.5, 0.5],
                      kv=[10, 10], ki=[0.007, 0.007], mode=mode)


def simulator(**world: Any) -> Simulator:
    return Simulator(Vessel.lauv(), controller(), CURRENT, START, 0.01, **world)


def test_applied_inputs_are_clamped_and_the_commands_recorded_beside_them() -> None:
    data = simulator(limits=LIMITS).run(600.0)
    lo, hi = LIMITS["rudder_rad"]
    np.testing.assert_array_equal(data["thrust"], np.clip(data["thrust_cmd"], 0.0, 10.0))
    np.testing.assert_array_equal(data["rudder"], np.clip(data["rudder_cmd"], lo, hi))
    assert (data["thrust_cmd"] > 10.0).any() and (data["thrust_cmd"] < 0.0).any()
    saturated = (data["thrust_sat"] != 0) | (data["rudder_sat"] != 0)
    beyond = ((data["thrust_cmd"] > 10) | (data["thrust_cmd"] < 0) | (np.abs(data["rudder_cmd"]) > hi))
    np.testing.assert_array_equal(saturated, beyond)
    # Without limits the applied inputs are the commands.
    free = simulator().run(10.0)
    np.testing.assert_array_equal(free["thrust"], free["thrust_cmd"])
    assert not free["thrust_sat"].any()


def test_the_same_seed_gives_the_same_run_and_another_seed_another() -> None:
    def run(seed: int) -> dict[str, Any]:
        return simulator(current_drift={"time_constant_s": 60.0, "speed_sigma_m_s": 0.03,
                                        "direction_sigma_rad": math.radians(10), "seed": seed},
                         noise={"position_m": 0.5, "heading_rad": math.radians(0.5), "seed": seed},
                         limits=LIMITS).run(60.0)
    a, b, c = run(3), run(3), run(4)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["current_x"], c["current_x"])
    assert not np.allclose(a["current_x"], CURRENT[0])  # it drifts


def test_a_waypoint_path_switches_legs_and_records_them() -> None:
    points = [[0.0, 0.0], [200.0, 0.0], [200.0, 40.0], [0.0, 40.0]]
    sim = Simulator(Vessel.lauv(), controller(), CURRENT, [-1.0, 0.0, 0.0, 1.0, 0.0, 0.0], 0.01,
                    waypoints={"points_m": points, "speeds_m_s": 1.0})
    data = sim.run(500.0)
    legs = data["leg"]
    assert set(np.unique(legs)) == {0.0, 1.0, 2.0}
    assert (np.diff(legs) >= 0).all()
    # Tracking switches by time: leg 1 starts when the reference passes (200, 0), at 200 s.
    first = data["t"][np.argmax(legs == 1)]
    assert first == pytest.approx(200.0, abs=0.011)


def test_bad_world_arguments_are_refused_by_name() -> None:
    cases: list[tuple[dict[str, Any], str]] = [
        ({"limits": {"thrust_n": [10.0, 0.0], "rudder_rad": [-0.4, 0.4]}}, "thrust limits"),
        ({"limits": {"thrust": [0.0, 10.0]}}, 'unknown key "thrust"'),
        ({"limits": {"thrust_n": [0.0, 10.0]}}, 'missing key "rudder_rad"'),
        ({"quadratic_damping": [2.4, -80.0, -9.1]}, "X_uu"),
        ({"rudder_lift": "quadratic"}, "rudder_lift"),
        ({"current_drift": {"time_constant_s": 0.0}}, "current time constant"),
        ({"current_drift": {"time_constant_s": 1.0, "seed": -1}}, "seed"),
        ({"noise": {"position_m": -1.0}}, "position noise sigma"),
        ({"noise": {"position": 1.0}}, 'unknown key "position"'),
        ({"waypoints": {"points_m": [[0, 0]], "speeds_m_s": 1.0}}, "waypoint"),
        ({"waypoints": {"points_m": [[0, 0], [1, 0]], "speeds_m_s": [1.0, 2.0]}}, "speed"),
    ]
    for kwargs, needle in cases:
        with pytest.raises(handpos.ConfigError, match=needle):
            simulator(**kwargs)
    with pytest.raises(handpos.ConfigError, match="continuous"):
        Simulator(Vessel.lauv(), controller(), CURRENT, START, 0.01, sampling="continuous",
                  noise={"position_m": 1.0})


def test_a_simulator_beyond_the_paper_world_says_it_cannot_be_pickled_yet() -> None:
    import pickle

    with pytest.raises(handpos.HandposError, match="cannot be pickled"):
        pickle.dumps(simulator(limits=LIMITS))
    pickle.dumps(simulator())  # the paper's world still pickles


def test_a_scaled_vessel_keeps_its_pivot_point() -> None:
    v = Vessel.lauv()
    s = v.scaled(1.2, 0.8)
    assert s.pivot_offset_m == v.pivot_offset_m
    np.testing.assert_allclose(s.mass, v.mass * 1.2, rtol=1e-15)
    np.testing.assert_allclose(s.damping, v.damping * 0.8, rtol=1e-15)
    with pytest.raises(handpos.ConfigError, match="mass scale"):
        v.scaled(0.0, 1.0)


def test_a_result_of_a_limited_run_converges_as_the_verdict_says() -> None:
    result = Result.from_simulator(simulator(limits=LIMITS), 600.0)
    assert result.converged is True
