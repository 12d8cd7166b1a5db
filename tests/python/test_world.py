"""The simulator's world from Python: actuator limits with anti-windup, a plant beyond the model,
a drifting current, navigation noise and a waypoint path; recorded as the CSV columns say."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Controller, Line, Result, Simulator, Vessel, World

CURRENT = (-0.05, 0.16)
PSI0 = math.radians(45)
START = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
LIMITS = {"thrust_n": [0.0, 10.0], "rudder_rad": [-math.radians(25), math.radians(25)]}


def controller(mode: Any = "tracking", line: Line | None = None) -> Controller:
    return Controller(Vessel.lauv(), line or Line(speed_m_s=1.0), 1.0, kp=[0.5, 0.5],
                      kv=[10, 10], ki=[0.007, 0.007], mode=mode)


def simulator(**parts: Any) -> Simulator:
    return Simulator(Vessel.lauv(), controller(), World(CURRENT, **parts), START, 0.01)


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
    world = World(CURRENT, waypoints={"points_m": points, "speeds_m_s": 1.0})
    sim = Simulator(Vessel.lauv(), controller(), world, [-1.0, 0.0, 0.0, 1.0, 0.0, 0.0], 0.01)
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
        Simulator(Vessel.lauv(), controller(), World(CURRENT, noise={"position_m": 1.0}), START,
                  0.01, sampling="continuous")


def test_a_simulator_beyond_the_paper_world_pickles() -> None:
    # Every world kind, continuing bit for bit: tests/python/test_pickle_worlds.py.
    import pickle

    sim = simulator(limits=LIMITS)
    assert pickle.loads(pickle.dumps(sim)).world == sim.world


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


# ------------------------------------------------------------------------------ World, the value
# A world with every part, as a scenario file gives it (degrees, the file's keys) and, below, as
# a World built by hand from the same values in SI units.
WORLD_TOML = """
name = "every-part"
[vessel]
preset = "lauv"
[controller]
mode = "tracking"
hand_distance = 1.0
kv = [10.0, 10.0]
kp = [0.5, 0.5]
ki = [0.007, 0.007]
[trajectory]
kind = "waypoints"
points = [[0.0, 0.0], [60.0, 0.0], [60.0, 30.0]]
speed = 1.0
[current]
kind = "gauss_markov"
velocity = [-0.05, 0.16]
time_constant_s = 60.0
speed_sigma_m_s = 0.03
direction_sigma_deg = 10.0
seed = 7
[actuators]
thrust = [0.0, 10.0]
rudder_deg = [-25.0, 25.0]
anti_windup = true
[plant]
quadratic_damping = [-2.4, -80.0, -9.1]
rudder_lift = "speed_squared"
[noise]
position_m = 0.1
heading_deg = 0.1
speed_m_s = 0.005
yaw_rate_deg_s = 0.05
seed = 2
[initial]
position = [-1.0, 0.0]
heading_deg = 0.0
velocity = [1.0, 0.0, 0.0]
[simulation]
dt = 0.01
duration = 90.0
sampling = "hold"
"""

EVERY_PART: dict[str, Any] = {
    "current_drift": {"time_constant_s": 60.0, "speed_sigma_m_s": 0.03,
                      "direction_sigma_rad": math.radians(10.0), "seed": 7},
    "limits": {"thrust_n": [0.0, 10.0], "rudder_rad": [math.radians(-25.0), math.radians(25.0)]},
    "anti_windup": True,
    "noise": {"position_m": 0.1, "heading_rad": math.radians(0.1), "speed_m_s": 0.005,
              "yaw_rate_rad_s": math.radians(0.05), "seed": 2},
    "quadratic_damping": [-2.4, -80.0, -9.1],
    "rudder_lift": "speed_squared",
    "waypoints": {"points_m": [[0.0, 0.0], [60.0, 0.0], [60.0, 30.0]], "speeds_m_s": 1.0},
}


def every_part_world(**changes: Any) -> World:
    return World(CURRENT, **{**EVERY_PART, **changes})


def test_one_world_flown_by_two_simulators_gives_the_scenario_files_run() -> None:
    """A World built once and flown by two simulators: both runs equal, bit for bit, the run of
    the scenario file holding the same world (the file's tables read, converted and built by
    the scenario), and every part of the world is at work in it."""
    scenario = handpos.Scenario.from_toml_str(WORLD_TOML)
    _, _, from_file = scenario.build()
    reference = from_file.run(90.0)
    world = every_part_world()
    line = Line(speed_m_s=1.0)  # the first leg, as the scenario gives the controller
    start = [-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    a, b = (Simulator(Vessel.lauv(), controller(line=line), world, start, 0.01) for _ in range(2))
    first = a.run(90.0)
    second = b.run(90.0)  # after a ran: a's run took nothing from the World they share
    assert list(first) == list(reference)
    for key in reference:
        np.testing.assert_array_equal(first[key], reference[key], err_msg=key)
        np.testing.assert_array_equal(second[key], reference[key], err_msg=key)
    assert a.world == b.world == world == scenario.world() == from_file.world
    # Each part acts: commands beyond the limits are clamped, the current drifts about its
    # mean, the controller sees noisy positions, the path switches legs.
    assert (first["thrust_cmd"] > 10.0).any()
    assert first["thrust"].max() <= 10.0 and first["thrust"].min() >= 0.0
    assert np.ptp(first["current_x"]) > 0.005
    assert not np.array_equal(first["hx_meas"], first["hx"])
    assert first["leg"][-1] == 1.0
    # ... and the plant's terms beyond the model change the run.
    linear = Simulator(Vessel.lauv(), controller(line=line),
                       every_part_world(quadratic_damping=None, rudder_lift="constant"), start,
                       0.01).run(90.0)
    assert not np.array_equal(linear["x"], first["x"])


def test_a_bad_part_of_a_world_is_refused_by_its_name() -> None:
    cases: list[tuple[dict[str, Any], str]] = [
        ({"limits": {"thrust_n": [0.0, 10.0]}}, r'limits: missing key "rudder_rad"'),
        ({"limits": [0.0, 10.0]}, "limits must be a dict"),
        ({"anti_windup": 1}, "anti_windup must be True or False"),
        ({"noise": {"position": 1.0}}, r'noise: unknown key "position"'),
        ({"noise": {"seed": 1.5}}, r'noise\["seed"\]'),
        ({"current_drift": {"speed_sigma_m_s": 0.1}}, r'current_drift: missing key "time_constant_s"'),
        ({"quadratic_damping": [0.0, -1.0]}, "quadratic_damping"),
        ({"rudder_lift": "linear"}, "rudder_lift"),
        ({"waypoints": {"points_m": [[0, 0], [1, 0]]}}, r'waypoints: missing key "speeds_m_s"'),
        ({"waypoints": {"points_m": [[0, 0], [1, "x"]], "speeds_m_s": 1.0}},
         r'waypoints\["points_m"\]\[1\]'),
    ]
    for parts, needle in cases:
        with pytest.raises(handpos.ConfigError, match=needle):
            World(CURRENT, **parts)
    with pytest.raises(handpos.ConfigError, match=r"current_m_s\[0\]"):
        World(("a", 0.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        World(CURRENT, limit=LIMITS)  # type: ignore[call-arg]  # no such part
    # Neither a World nor a current: the Simulator names its world argument.
    for bad in (5, "ab", (0.1, "x")):
        with pytest.raises(handpos.ConfigError, match=r"world\b.*handpos\.World or the current"):
            Simulator(Vessel.lauv(), controller(), bad, START, 0.01)  # type: ignore[arg-type]


def test_a_world_compares_pickles_and_reads_back_its_parts() -> None:
    import copy
    import pickle

    world = every_part_world()
    for twin in (pickle.loads(pickle.dumps(world)), copy.deepcopy(world), copy.copy(world),
                 eval(repr(world), {"World": World})):
        assert twin == world and twin is not world or twin is world
        assert repr(twin) == repr(world)
    assert world != every_part_world(noise=None)
    assert world != every_part_world(anti_windup=False)
    assert world != World(CURRENT) and World(CURRENT) == World(list(CURRENT))
    # The parts read back with every key filled in (the defaults included).
    assert world.current_m_s == CURRENT
    assert world.limits == EVERY_PART["limits"]
    assert world.anti_windup is True and World(CURRENT, limits=LIMITS).anti_windup is True
    assert World(CURRENT).anti_windup is False
    assert world.noise == EVERY_PART["noise"] and world.current_drift == EVERY_PART["current_drift"]
    assert world.quadratic_damping == (-2.4, -80.0, -9.1) and world.rudder_lift == "speed_squared"
    # One speed for every leg reads back as that speed on each leg, and compares so.
    assert world.waypoints == {**EVERY_PART["waypoints"], "speeds_m_s": [1.0, 1.0], "t0_s": 0.0,
                               "switch_distance_m": 0.0}
    per_leg = {**EVERY_PART["waypoints"], "speeds_m_s": [1.0, 1.0]}
    assert every_part_world(waypoints=per_leg) == world
    assert World(CURRENT, noise={"position_m": 0.5}).noise == {
        "position_m": 0.5, "heading_rad": 0.0, "speed_m_s": 0.0, "yaw_rate_rad_s": 0.0, "seed": 0}
    paper = World(CURRENT)
    assert (paper.current_drift, paper.limits, paper.noise, paper.quadratic_damping,
            paper.waypoints, paper.rudder_lift) == (None, None, None, None, None, "constant")
    assert repr(paper) == "World((-0.05, 0.16))"
    with pytest.raises(AttributeError):
        paper.limits = LIMITS  # type: ignore[misc]  # immutable
    with pytest.raises(TypeError):
        hash(paper)  # compares by value, as a dict does: no hash


def test_a_plain_current_is_the_papers_world() -> None:
    """``Simulator(vessel, ctrl, (V_x, V_y), state, dt)`` flies the paper's world: the run of
    ``World((V_x, V_y))``, with the constant current throughout and the commands applied."""
    plain = Simulator(Vessel.lauv(), controller(), CURRENT, START, 0.01)
    assert plain.world == World(CURRENT)
    by_world = Simulator(Vessel.lauv(), controller(), World(CURRENT), START, 0.01)
    a, b = plain.run(30.0), by_world.run(30.0)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert (a["current_x"] == CURRENT[0]).all() and (a["current_y"] == CURRENT[1]).all()
    np.testing.assert_array_equal(a["thrust"], a["thrust_cmd"])
    np.testing.assert_array_equal(plain.current_m_s, CURRENT)


def test_a_sweep_builds_one_world_per_distinct_world_and_the_runs_are_their_own(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A chunk of 12 runs over 2 currents builds 2 Worlds, and each row is the row of its run
    built alone (its own World, from its own scenario)."""
    from handpos import _sweep_run, sweeps

    spec = sweeps.load_sweep({
        "base": "paper", "seed": 3, "samples": 2, "duration_s": 20.0,
        "vary": {"initial.heading_deg": {"grid": [0.0, 270.0, 3]},
                 "current.velocity[1]": {"values": [0.0, 0.16]}}})
    built: list[World] = []
    world_of = handpos.Scenario.world

    def counted(self: handpos.Scenario) -> World:
        built.append(world_of(self))
        return built[-1]

    monkeypatch.setattr(handpos.Scenario, "world", counted)
    values = {"run": np.arange(spec.runs, dtype=np.int64), **spec.values()}
    rows = _sweep_run.run_chunk(_sweep_run.chunk_payload(spec, range(12), values, workers=1))
    assert len(rows["run"]) == 12 and len(built) == 2
    assert {w.current_m_s for w in built} == {(-0.05, 0.0), (-0.05, 0.16)}
    monkeypatch.undo()
    alone = handpos._handpos.run_batch([spec.scenario(r).build()[2] for r in range(12)],
                                       spec.duration_s, workers=1)
    for key, column in alone.items():
        if np.asarray(column).dtype.kind == "f":
            assert np.array_equal(np.asarray(column), rows[key], equal_nan=True), key
    assert np.array_equal(np.asarray(alone["converged"]), rows["converged"])
