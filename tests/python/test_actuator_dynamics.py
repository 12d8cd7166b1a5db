"""Actuator dynamics from Python (issue 18, part 1): ``World(actuator_dynamics=...)`` and the
``[actuators]`` keys ``thrust_rate_n_s``, ``rudder_rate_deg_s``, ``thrust_time_constant_s``,
``rudder_time_constant_s``; bad values refused by name; trajectory.csv's applied inputs never
move faster than the rates."""

from __future__ import annotations

import copy
import math
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handpos import ConfigError, Controller, Line, Scenario, ScenarioError, Simulator, Vessel, World

CURRENT = (-0.05, 0.16)
PSI0 = math.radians(45)
START = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
LIMITS = {"thrust_n": [0.0, 10.0], "rudder_rad": [-math.radians(25), math.radians(25)]}
DYNAMICS = {"thrust_rate_n_s": 2.0, "rudder_rate_rad_s": math.radians(30),
            "thrust_time_constant_s": 0.3, "rudder_time_constant_s": 0.1}


def controller() -> Controller:
    return Controller(Vessel.lauv(), Line(speed_m_s=1.0), 1.0, kp=[0.5, 0.5], kv=[10, 10],
                      ki=[0.007, 0.007])


def test_the_world_keeps_its_dynamics_through_its_getter_pickling_and_copies() -> None:
    world = World(CURRENT, limits=LIMITS, actuator_dynamics={**DYNAMICS, "initial_f": [0.0, 0.0]})
    assert world.actuator_dynamics == {**DYNAMICS, "initial_f": [0.0, 0.0]}
    assert world.anti_windup
    for other in (pickle.loads(pickle.dumps(world)), copy.deepcopy(world), eval(repr(world))):
        assert other == world and other.actuator_dynamics == world.actuator_dynamics
    assert world != World(CURRENT, limits=LIMITS)
    # Keys left out are None; a table with no rate or lag is no dynamics, the paper's world.
    assert World(CURRENT, actuator_dynamics={"rudder_time_constant_s": 0.2}).actuator_dynamics == {
        "thrust_rate_n_s": None, "rudder_rate_rad_s": None, "thrust_time_constant_s": None,
        "rudder_time_constant_s": 0.2, "initial_f": None}
    assert World(CURRENT, actuator_dynamics={}) == World(CURRENT)
    assert World(CURRENT).actuator_dynamics is None


@pytest.mark.parametrize(("parts", "words"), [
    ({"thrust_rate_n_s": 0.0}, 'actuator_dynamics["thrust_rate_n_s"] must be finite and > 0, got 0.0'),
    ({"rudder_rate_rad_s": -1.0}, 'actuator_dynamics["rudder_rate_rad_s"] must be finite and > 0'),
    ({"thrust_time_constant_s": math.nan}, 'actuator_dynamics["thrust_time_constant_s"]'),
    ({"rudder_time_constant_s": math.inf}, 'actuator_dynamics["rudder_time_constant_s"]'),
    ({"rudder_rate": 1.0}, 'unknown key "rudder_rate"'),
    ({"rudder_rate_rad_s": 1.0, "initial_f": [0.0]}, "initial_f"),
])
def test_bad_dynamics_are_refused_by_name(parts: dict[str, Any], words: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(words)):
        World(CURRENT, actuator_dynamics=parts)


def test_the_simulator_refuses_a_start_past_the_stops_and_continuous_sampling() -> None:
    past = World(CURRENT, limits=LIMITS,
                 actuator_dynamics={"rudder_rate_rad_s": 1.0, "initial_f": [0.0, 1.0]})
    with pytest.raises(ValueError, match=re.escape("initial rudder (rad)")):
        Simulator(Vessel.lauv(), controller(), past, START, 0.01)
    lagged = World(CURRENT, actuator_dynamics={"thrust_time_constant_s": 0.3})
    with pytest.raises(ValueError, match="actuator dynamics with continuous sampling"):
        Simulator(Vessel.lauv(), controller(), lagged, START, 0.01, sampling="continuous")


def test_the_lag_s_samples_are_the_exponential() -> None:
    # No rate limit, the fin's command far past its stop from the start: the applied rudder is
    # the stop times 1 - exp(-t/T) (the lag of the clamped command from 0, exact at samples).
    tau = 0.5
    world = World(CURRENT, limits=LIMITS,
                  actuator_dynamics={"rudder_time_constant_s": tau, "initial_f": [0.0, 0.0]})
    data = Simulator(Vessel.lauv(), controller(), world, START, 0.01).run(0.3)
    stop = LIMITS["rudder_rad"][1]
    commanded_past = data["rudder_cmd"] > stop
    assert commanded_past.sum() > 10
    # Sample k is applied over the step after it: k + 1 steps of lag.
    t = data["t"][commanded_past] + 0.01
    np.testing.assert_allclose(data["rudder"][commanded_past], stop * (1 - np.exp(-t / tau)),
                               rtol=1e-12)


def scenario(**actuators: Any) -> Scenario:
    data = Scenario.paper().to_dict()
    data["simulation"].update({"duration": 120.0, "dt": 0.05})
    data["actuators"] = {"thrust": [0.0, 10.0], "rudder_deg": [-25.0, 25.0], **actuators}
    return Scenario.from_dict(data)


def test_the_csv_s_applied_inputs_never_move_faster_than_the_rates(tmp_path: Path) -> None:
    s = scenario(thrust_rate_n_s=1.0, rudder_rate_deg_s=20.0, rudder_time_constant_s=0.2)
    assert s.world().actuator_dynamics == {
        "thrust_rate_n_s": 1.0, "rudder_rate_rad_s": math.radians(20.0),
        "thrust_time_constant_s": None, "rudder_time_constant_s": 0.2, "initial_f": [0.0, 0.0]}
    # The scenario round-trips its keys.
    assert Scenario.from_toml_str(s.to_toml_str()).world() == s.world()
    s.run().write_csv(tmp_path / "trajectory.csv")
    csv = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    dt = 0.05
    thrust_rate = np.abs(np.diff(csv["thrust"])) / dt
    rudder_rate = np.degrees(np.abs(np.diff(csv["rudder"]))) / dt
    assert thrust_rate.max() <= 1.0 * (1 + 1e-9) and rudder_rate.max() <= 20.0 * (1 + 1e-9)
    # Both rates bind (the CSV's 17 significant digits hold the slope to 1e-9).
    assert thrust_rate.max() > 1.0 * (1 - 1e-9) and rudder_rate.max() > 20.0 * (1 - 1e-9)
    # A scenario's actuators start at rest (no thrust, fin centred) and move at the rates from
    # there: the first recorded input (applied over the first step) is one step from rest.
    run = s.run()
    assert abs(run["thrust"][0]) <= 1.0 * dt * (1 + 1e-9)
    assert math.degrees(abs(run["rudder"][0])) == pytest.approx(20.0 * dt)
    # A thrust range that excludes 0 starts at its nearest end.
    above = scenario(thrust=[2.0, 10.0], thrust_rate_n_s=1.0)
    assert above.world().actuator_dynamics["initial_f"] == [2.0, 0.0]
    # Without the rates the same run's inputs jump.
    free = scenario().run()
    assert np.abs(np.diff(free["thrust"])).max() / dt > 10.0


@pytest.mark.parametrize("key", ["thrust_rate_n_s", "rudder_rate_deg_s", "thrust_time_constant_s",
                                 "rudder_time_constant_s"])
@pytest.mark.parametrize("value", [0.0, -2.0, math.inf])
def test_bad_scenario_keys_are_refused_by_table_and_key(key: str, value: float) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario(**{key: value})
    assert (info.value.table, info.value.key) == ("actuators", key), str(info.value)
    assert f"[actuators] {key}" in str(info.value)


def test_continuous_sampling_with_rates_is_refused_under_actuators() -> None:
    data = scenario(rudder_rate_deg_s=20.0).to_dict()
    data["simulation"]["sampling"] = "continuous"
    with pytest.raises(ScenarioError, match=r"\[actuators\].*continuous sampling"):
        Scenario.from_dict(data).run()
