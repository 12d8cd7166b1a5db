"""The navigation filter from Python: ``World(navigation=...)``, the ``[navigation]`` table,
their defaults, round trips and refusals, and what the filter does to a noisy run."""

from __future__ import annotations

import copy
import math
import pickle
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Controller, Line, Simulator, Vessel, World

CURRENT = (-0.05, 0.16)
PSI0 = math.radians(45)
START = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
NOISE = {"position_m": 0.1, "heading_rad": 0.002, "speed_m_s": 0.005, "yaw_rate_rad_s": 0.001,
         "seed": 2}


def controller() -> Controller:
    return Controller(Vessel.lauv(), Line(speed_m_s=1.0), 1.0, kp=[0.5, 0.5], kv=[10, 10],
                      ki=[0.007, 0.007])


def test_the_world_fills_in_the_settings_and_pickles_with_them() -> None:
    world = World(CURRENT, noise=NOISE, navigation={"filter": "kalman"})
    nav = world.navigation
    assert nav is not None and nav["filter"] == "kalman"
    # The measurement sigmas default to the noise's.
    assert (nav["position_sigma_m"], nav["heading_sigma_rad"], nav["speed_sigma_m_s"],
            nav["yaw_rate_sigma_rad_s"]) == (0.1, 0.002, 0.005, 0.001)
    for twin in (pickle.loads(pickle.dumps(world)), copy.deepcopy(world),
                 eval(repr(world), {"World": World})):
        assert twin == world and twin.navigation == nav
    assert world != World(CURRENT, noise=NOISE)
    assert World(CURRENT, noise=NOISE, navigation={"filter": "none"}) == World(CURRENT, noise=NOISE)
    assert World(CURRENT).navigation is None
    given = World(CURRENT, navigation={**nav, "position_sigma_m": 0.3})
    assert given.navigation == {**nav, "position_sigma_m": 0.3}


def test_bad_navigation_settings_are_refused_by_name() -> None:
    cases: list[tuple[dict[str, Any], str]] = [
        ({"filter": "ukf"}, r'navigation\["filter"\] must be "none" or "kalman"'),
        ({"filter": 1}, r'navigation\["filter"\]'),
        ({"filter": "kalman", "speed_walk": 1.0}, r'navigation: unknown key "speed_walk"'),
        ({"filter": "none", "position_sigma_m": 1.0}, "settings given with filter"),
        ({"filter": "kalman", "speed_walk_m_s_per_sqrt_s": -1.0}, "speed walk"),
        ({"filter": "kalman", "position_sigma_m": 0.0}, "position sigma"),
        ({"filter": "kalman", "current_walk_m_s_per_sqrt_s": "x"},
         r'navigation\["current_walk_m_s_per_sqrt_s"\]'),
    ]
    for nav, needle in cases:
        with pytest.raises(handpos.ConfigError, match=needle):
            World(CURRENT, noise=NOISE, navigation=nav)
    # Without noise there is no sigma to default to: the missing one is named.
    with pytest.raises(handpos.ConfigError, match=r'missing key "position_sigma_m"'):
        World(CURRENT, navigation={"filter": "kalman"})
    # The filter runs at sampling instants (exact sensors here, so that noise is not refused
    # first).
    sigmas = {"position_sigma_m": 0.1, "heading_sigma_rad": 0.01, "speed_sigma_m_s": 0.01,
              "yaw_rate_sigma_rad_s": 0.01}
    world = World(CURRENT, navigation={"filter": "kalman", **sigmas})
    with pytest.raises(handpos.HandposError, match="navigation filter with continuous"):
        Simulator(Vessel.lauv(), controller(), world, START, 0.01, sampling="continuous")


def test_the_filter_smooths_the_commands_of_a_noisy_run() -> None:
    """White noise on the speed drives the thrust through kv = 10 every step; the filter's
    speed estimate moves by about q_u sqrt(dt) a step instead (module doc), so the step-to-step
    thrust change must shrink by far more than the factor 2 asked here, and the true error at
    the end must stay as small."""
    def run(**parts: Any) -> tuple[float, float]:
        sim = Simulator(Vessel.lauv(), controller(), World(CURRENT, noise=NOISE, **parts), START,
                        0.01)
        out = sim.run(300.0)
        error = float(np.hypot(out["along_track_error"][-1], out["cross_track_error"][-1]))
        return float(np.sqrt(np.mean(np.diff(out["thrust"]) ** 2))), error

    raw, raw_error = run()
    filtered, filtered_error = run(navigation={"filter": "kalman"})
    assert filtered < 0.5 * raw, (filtered, raw)
    assert filtered_error < max(2 * raw_error, 0.1), (filtered_error, raw_error)


def test_the_scenario_table_round_trips_and_reaches_the_world() -> None:
    data = handpos.Scenario.shipped("paper").to_dict()
    data["noise"] = {"position_m": 0.1, "heading_deg": 0.1, "speed_m_s": 0.005,
                     "yaw_rate_deg_s": 0.05, "seed": 2}
    data["navigation"] = {"filter": "kalman", "speed_walk_m_s_per_sqrt_s": 0.004,
                          "heading_sigma_deg": 0.2}
    scenario = handpos.Scenario.from_dict(data)
    assert handpos.Scenario.from_dict(scenario.to_dict()) == scenario
    nav = scenario.world().navigation
    assert nav is not None
    assert nav["speed_walk_m_s_per_sqrt_s"] == 0.004
    assert nav["heading_sigma_rad"] == pytest.approx(math.radians(0.2))
    assert nav["yaw_rate_sigma_rad_s"] == pytest.approx(math.radians(0.05))  # the noise's
    assert nav["position_sigma_m"] == 0.1
    # "none" (the default) writes no table and builds no filter.
    plain = handpos.Scenario.shipped("paper")
    assert "navigation" not in plain.to_dict() and plain.world().navigation is None
    for bad, key in (({"filter": "ekf"}, "filter"), ({"position_sigma_m": -1.0}, "position_sigma_m"),
                     ({"speed_walk": 1.0}, "speed_walk")):
        with pytest.raises(handpos.ScenarioError, match=r"\[navigation\]") as err:
            handpos.Scenario.from_dict({**data, "navigation": bad})
        assert key in str(err.value)
    # A filter and no noise to default the sigmas to: named in the table's words.
    quiet = {k: v for k, v in data.items() if k != "noise"}
    with pytest.raises(handpos.ScenarioError, match=r"navigation.*position_sigma_m"):
        handpos.Scenario.from_dict(quiet).world()
