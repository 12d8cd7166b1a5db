"""Getting under way from any start (issue 18, part 2): the outer loop's demand shaped for a
vehicle whose thrust is forward only and whose fins need speed (``steerage_speed``,
``approach_speed``), and a tracking reference that waits (``wait_distance``), from the
scenario file, the Controller and the run's record."""

from __future__ import annotations

import copy
import math
import pickle
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Scenario

#: The LAUV with its real actuators at 10 Hz, in the paper's current (issue 18's setting).
REAL_ACTUATORS: dict[str, dict[str, Any]] = {
    "actuators": {"thrust": [0.0, 10.0], "rudder_deg": [-25.0, 25.0], "anti_windup": True},
    "plant": {"quadratic_damping": [-2.4, -80.0, -9.1], "rudder_lift": "speed_squared"},
    "simulation": {"dt": 0.1, "duration": 900.0},
}


def scenario(**tables: dict[str, Any]) -> Scenario:
    data = Scenario.paper().to_dict()
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    return Scenario.from_dict(data)


def facing_away(mode: str, **controller: Any) -> Scenario:
    """60 m east of the line (north from the origin), facing south: the reference moves
    away from the bow, and eq. (12) asks for thrust astern."""
    return scenario(**REAL_ACTUATORS, controller={"mode": mode, **controller},
                    initial={"hand_position": [0.0, 60.0], "heading_deg": 180.0})


def controller(**kwargs: Any) -> handpos.Controller:
    line = handpos.Line((0.0, 0.0), 0.0, 1.0)
    return handpos.Controller(handpos.Vessel.lauv(), line, 1.0, (0.5, 0.5), (10.0, 10.0), (0.007, 0.007),
                              **kwargs)


@pytest.mark.parametrize("mode", ["tracking", "path_following"])
def test_a_start_facing_away_converges_with_shaping_and_not_without(mode: str) -> None:
    keys = {"steerage_speed": 0.5, **({"wait_distance": 10.0} if mode == "tracking" else {})}
    shaped = facing_away(mode, **keys).run()
    paper = facing_away(mode).run()
    assert shaped.converged, shaped.summary.get("verdict")
    assert not paper.converged
    # The paper's law asks for thrust astern and gets 0 N: the vehicle never gets under way
    # towards the line (it stays tens of metres off it); the shaped one ends on it.
    assert abs(float(paper["cross_track_error"][-1])) > 10.0
    assert abs(float(shaped["cross_track_error"][-1])) < 0.05
    delay = shaped["schedule_delay"]
    assert np.all(np.diff(delay) >= 0.0) and delay[0] == 0.0
    if mode == "tracking":
        # The reference waited, and the summary reports where the run ended against the schedule.
        assert delay[-1] > 0.0
        assert shaped.summary["schedule_delay_s"] == pytest.approx(float(delay[-1]))
        # The along-track error is measured to the waiting reference: the line's point at t
        # less the delay (u_d = 1 m/s along north from the origin).
        ref_x = shaped["ref_x"]
        np.testing.assert_allclose(ref_x, shaped["t"] - delay, atol=1e-6)
    else:
        assert np.all(delay == 0.0)


def test_the_papers_run_records_no_delay_and_prints_what_it_printed() -> None:
    result = scenario(simulation={"duration": 20.0}).run()
    assert np.all(result["schedule_delay"] == 0.0)
    assert result.summary["schedule_delay_s"] == 0.0


def test_check_reports_the_shaping_inactive_at_the_steady_state_and_fails_by_name() -> None:
    ok = facing_away("tracking", steerage_speed=0.5, wait_distance=10.0).check()
    names = {c["name"]: c for c in ok["conditions"]}
    # At the steady state the correction is the current, |V| = 0.1676 m/s, and h moves along
    # the heading at U_d = |(u_d - V_x, V_y)| = 1.0624 m/s.
    assert names["approach_speed_above_current"]["holds"]
    assert names["approach_speed_above_current"]["bound"] == pytest.approx(math.hypot(0.05, 0.16))
    assert names["steerage_below_steady_speed"]["bound"] == pytest.approx(math.hypot(1.05, 0.16))
    bad = facing_away("tracking", steerage_speed=1.2, approach_speed=0.1).check()
    failed = {c["name"] for c in bad["conditions"] if not c["holds"]}
    assert {"approach_speed_above_current", "steerage_below_steady_speed"} <= failed


@pytest.mark.parametrize(("table", "needle"), [
    ({"approach_speed": 1.0}, "steerage_speed"),
    ({"wait_distance": 5.0}, "steerage_speed"),
    ({"steerage_speed": -0.5}, "steerage_speed"),
    ({"steerage_speed": 0.5, "wait_distance": 0.0}, "wait_distance"),
])
def test_bad_shaping_keys_are_refused_by_name(table: dict[str, Any], needle: str) -> None:
    with pytest.raises(handpos.ConfigError, match=needle):
        scenario(controller=table)


def test_wait_distance_is_for_tracking_and_the_keys_are_not_ilos_keys() -> None:
    with pytest.raises(handpos.ConfigError, match="wait_distance"):
        scenario(controller={"mode": "path_following", "steerage_speed": 0.5, "wait_distance": 5.0})
    data = Scenario.paper().to_dict()
    data["controller"] = {"mode": "ilos", "steerage_speed": 0.5}
    with pytest.raises(handpos.ConfigError, match="steerage_speed"):
        Scenario.from_dict(data)


def test_the_keys_round_trip_through_the_scenario_and_reach_the_controller() -> None:
    s = scenario(controller={"steerage_speed": 0.4, "approach_speed": 0.8, "wait_distance": 12.0})
    again = Scenario.from_dict(s.to_dict())
    assert again.to_dict()["controller"] == s.to_dict()["controller"]
    _, ctl, sim = s.build()
    assert ctl.approach == sim.controller.approach == {"steerage_speed_m_s": 0.4, "approach_speed_m_s": 0.8,
                                       "wait_distance_m": 12.0}
    assert Scenario.paper().build()[1].approach is None


def test_controller_keywords_and_their_errors() -> None:
    c = controller(steerage_speed_m_s=0.5)
    # The approach speed defaults to the line's speed; no wait distance: never waits.
    assert c.approach == {"steerage_speed_m_s": 0.5, "approach_speed_m_s": 1.0, "wait_distance_m": None}
    with pytest.raises(handpos.ConfigError, match="wait_distance_m needs steerage_speed_m_s"):
        controller(wait_distance_m=3.0)
    with pytest.raises(handpos.HandposError, match="approach speed"):
        controller(steerage_speed_m_s=0.5, approach_speed_m_s=0.0)
    with pytest.raises(handpos.HandposError):
        controller(steerage_speed_m_s=float("nan"))


def test_a_controller_that_has_waited_pickles_and_continues_bit_for_bit() -> None:
    def waited() -> handpos.Controller:
        c = controller(steerage_speed_m_s=0.5, wait_distance_m=10.0)
        for k in range(50):  # 100 m off: the reference stops, the delay grows with the clock
            c.update(0.1 * k, [0.0, 100.0, 0.0, 0.0, 0.0, 0.0])
        return c

    assert waited().schedule_delay_s == pytest.approx(4.9)
    for copier in (lambda c: pickle.loads(pickle.dumps(c)), copy.deepcopy):
        original, clone = waited(), copier(waited())
        assert clone.schedule_delay_s == original.schedule_delay_s
        for k in range(50, 60):
            state = [0.0, 100.0 - 2.0 * (k - 49), 0.1, 0.5, 0.0, 0.01]
            a, b = original.update(0.1 * k, state), clone.update(0.1 * k, state)
            for key in ("f", "mu", "error_m", "integral_m_s"):
                np.testing.assert_array_equal(a[key], b[key])
            assert a["schedule_delay_s"] == b["schedule_delay_s"]


def test_a_sweeps_set_keys_reach_every_run_and_bad_ones_are_refused_by_name() -> None:
    from handpos.sweeps import SweepError, load_sweep

    spec = load_sweep({"base": "paper", "set": {"controller.mode": "path_following",
                                                "controller.steerage_speed": 0.5},
                       "vary": {"initial.heading_deg": {"values": [0.0, 90.0]}}})
    assert spec.base["controller"]["mode"] == "path_following"
    assert spec.base["controller"]["steerage_speed"] == 0.5
    assert spec.base_scenario.controller.steerage_speed_m_s == 0.5
    for bad, needle in [({"controller.wait_distance": 5.0}, "wait_distance"),
                        ({"controller": 1.0}, "table.key"),
                        ({"simulation.duration": 5.0}, "duration_s")]:
        with pytest.raises(SweepError, match=needle):
            load_sweep({"base": "paper", "set": {"controller.mode": "path_following",
                                                 "controller.steerage_speed": 0.5, **bad}})


def test_a_controllers_pickle_keeps_the_saturation_it_was_given() -> None:
    c = controller(steerage_speed_m_s=0.5)
    c.set_saturation(thrust="lower", rudder="upper")
    for clone in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
        assert clone.saturation == {"thrust": "lower", "rudder": "upper"}


def test_a_python_mission_takes_the_shaping_and_waits_on_its_legs() -> None:
    waypoints = {"points_m": [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]], "speeds_m_s": [1.0, 1.0]}
    args = (handpos.Vessel.lauv(), waypoints, 1.0, (0.5, 0.5), (10.0, 10.0), (0.007, 0.007))
    waiting = handpos.Mission(*args, steerage_speed_m_s=0.5, wait_distance_m=10.0)
    scheduled = handpos.Mission(*args)
    far = [0.0, 50.0, 0.0, 0.0, 0.0, 0.0]  # 50 m off the first leg, not moving
    for k in range(601):
        a, b = waiting.update(0.1 * k, far), scheduled.update(0.1 * k, far)
    # After 60 s the 40 m path's schedule is over; the waiting reference has not left its start.
    assert b["complete"] and b["leg"] == 1
    assert not a["complete"] and a["leg"] == 0
    assert a["schedule_delay_s"] == pytest.approx(60.0)
    with pytest.raises(handpos.ConfigError, match="wait_distance_m needs steerage_speed_m_s"):
        handpos.Mission(*args, wait_distance_m=10.0)
