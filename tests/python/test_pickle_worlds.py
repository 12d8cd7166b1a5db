"""A Simulator in any world (limits, plant terms, a drifting current, noise, waypoints) and
with either controller pickles and deep-copies with its whole state, random streams included:
the copy continues bit for bit as the original would. A saved simulator that was altered is
refused with HandposError naming the value; one saved in another format is refused as such.

WORLDS is the list to extend when the world gains a part (a navigation filter, actuator
dynamics): one line each."""

from __future__ import annotations

import copy
import math
import pickle
import re
import struct
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

import handpos
from handpos import Controller, IlosController, Line, Simulator, Vessel, World

CURRENT = (-0.05, 0.16)
PSI0 = math.radians(45)
START = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
LIMITS = {"thrust_n": [0.0, 10.0], "rudder_rad": [-math.radians(25), math.radians(25)]}
DRIFT = {"time_constant_s": 60.0, "speed_sigma_m_s": 0.03, "direction_sigma_rad": math.radians(10), "seed": 3}
NOISE = {"position_m": 0.5, "heading_rad": math.radians(0.5), "speed_m_s": 0.02, "yaw_rate_rad_s": 0.003,
         "seed": 5}
PATH = {"points_m": [[0.0, 0.0], [40.0, 0.0], [40.0, 30.0], [0.0, 30.0]], "speeds_m_s": [1.0, 0.8, 1.2],
        "switch_distance_m": 5.0}
GAINS = dict(kp=[0.5, 0.5], kv=[10.0, 10.0], ki=[0.007, 0.007])


def hand_position(mode: str = "tracking") -> Controller:
    return Controller(Vessel.lauv(), Line(speed_m_s=1.0), 1.0, mode=mode, **GAINS)


def ilos() -> IlosController:
    return IlosController(Vessel.lauv(), Line([0.0, 0.0], 0.3, 1.0))


# name -> (world parts, controller, sampling)
WORLDS: dict[str, tuple[dict[str, Any], Callable[[], Any], str]] = {
    "paper": ({}, hand_position, "hold"),
    "paper, continuous": ({}, lambda: hand_position("path_following"), "continuous"),
    "limits with anti-windup": ({"limits": LIMITS}, hand_position, "hold"),
    "limits, continuous": ({"limits": LIMITS}, hand_position, "continuous"),
    "plant terms": ({"quadratic_damping": [-2.4, -80.0, -9.1], "rudder_lift": "speed_squared"}, hand_position,
                    "hold"),
    "Gauss-Markov drift": ({"current_drift": DRIFT}, hand_position, "hold"),
    "navigation noise": ({"noise": NOISE}, lambda: hand_position("path_following"), "hold"),
    "waypoints, tracking": ({"waypoints": PATH}, hand_position, "hold"),
    "waypoints, path following": ({"waypoints": PATH}, lambda: hand_position("path_following"), "hold"),
    "navigation filter": ({"noise": NOISE, "navigation": {"filter": "kalman"}}, hand_position, "hold"),
    "actuator dynamics": ({"limits": LIMITS, "actuator_dynamics": {
        "thrust_rate_n_s": 5.0, "rudder_rate_rad_s": math.radians(30), "thrust_time_constant_s": 0.5,
        "rudder_time_constant_s": 0.1, "initial_f": [0.0, 0.0]}}, hand_position, "hold"),
    "shaped for getting under way": ({"limits": LIMITS, "waypoints": PATH}, lambda: Controller(
        Vessel.lauv(), Line(speed_m_s=1.0), 1.0, steerage_speed_m_s=0.5, wait_distance_m=5.0, **GAINS),
        "hold"),
    "everything": ({"limits": LIMITS, "current_drift": DRIFT, "noise": NOISE, "waypoints": PATH,
                    "quadratic_damping": [-2.4, -80.0, -9.1]}, lambda: hand_position("path_following"), "hold"),
    "ILOS in drift and noise": ({"current_drift": DRIFT, "noise": NOISE}, ilos, "hold"),
}


def simulator(name: str) -> Simulator:
    parts, make_controller, sampling = WORLDS[name]
    return Simulator(Vessel.lauv(), make_controller(), World(CURRENT, **parts), START, 0.01, sampling=sampling)


def assert_same_runs(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        # Bit for bit: the bytes of the arrays, so that -0.0 and 0.0, or two NaNs, are told apart.
        assert np.asarray(a[key]).tobytes() == np.asarray(b[key]).tobytes(), key


CLONES = {"pickle": lambda s: pickle.loads(pickle.dumps(s)), "deepcopy": copy.deepcopy}


@pytest.mark.parametrize("clone", CLONES.values(), ids=CLONES.keys())
@pytest.mark.parametrize("name", WORLDS)
def test_a_copy_continues_bit_for_bit_in_every_world(name: str, clone: Callable[[Simulator], Simulator]) -> None:
    sim = simulator(name)
    sim.run(20.0)
    twin = clone(sim)
    assert twin.steps == sim.steps and twin.t_s == sim.t_s
    assert twin.world == sim.world
    assert_same_runs(sim.run(30.0), twin.run(30.0))
    assert np.array_equal(twin.current_m_s, sim.current_m_s)
    # The two are independent: running one leaves the other where it was.
    steps = twin.steps
    sim.run(1.0)
    assert twin.steps == steps


def test_a_copy_at_step_0_runs_as_a_fresh_simulator_in_every_world() -> None:
    for name in WORLDS:
        assert_same_runs(simulator(name).run(10.0), pickle.loads(pickle.dumps(simulator(name))).run(10.0))


@pytest.mark.parametrize("mode", ["tracking", "path_following"])
def test_a_simulator_pickled_in_the_middle_of_a_waypoint_flight_switches_legs_as_the_original(mode: str) -> None:
    sim = Simulator(Vessel.lauv(), hand_position(mode), World(CURRENT, waypoints=PATH), START, 0.01)
    while sim.run(1.0)["leg"][-1] == 0:
        assert sim.t_s < 200.0, "the first leg ends"
    assert sim.run(5.0)["leg"][-1] == 1, "pickled on the second leg, some way along it"
    twin = pickle.loads(pickle.dumps(sim))
    rest, rest_twin = sim.run(300.0), twin.run(300.0)
    assert_same_runs(rest, rest_twin)
    assert rest["leg"][-1] == 2, "the last leg reached after the pickle"


def test_pickles_travel_to_a_process_pool() -> None:
    # What a sweep's workers do: the simulator pickled to another process and run there.
    from concurrent.futures import ProcessPoolExecutor

    sim = simulator("everything")
    sim.run(5.0)
    with ProcessPoolExecutor(max_workers=1) as pool:
        remote = pool.submit(run_for, sim, 10.0).result()
    assert_same_runs(sim.run(10.0), remote)


def run_for(sim: Simulator, duration_s: float) -> dict[str, np.ndarray]:
    return sim.run(duration_s)


def saved(sim: Simulator) -> tuple[Callable[..., Simulator], bytes, World]:
    restore, (data, world) = sim.__reduce__()
    assert isinstance(data, bytes)
    return restore, data, world


def f64(x: float) -> bytes:
    return b"\xfb" + struct.pack(">d", x)


def test_an_altered_pickle_is_refused_naming_the_value() -> None:
    sim = simulator("everything")
    sim.run(1.01)  # t = 101 dt, not a float that CBOR writes shorter than in 8 bytes
    restore, data, world = saved(sim)
    restore(data, world).run(0.1)  # unaltered, it restores
    # The payload is CBOR: a field is its name (a text of length n, head byte 0x60 + n), then
    # its value; an f64 is 0xfb and 8 bytes big-endian.
    dt = b"\x64dt_s" + f64(0.01)
    assert data.count(dt) == 1
    # The first heading after the key "sample": that of the sample's true state.
    heading = data.index(b"\x6bheading_rad\xfb", data.index(b"\x66sample"))
    cases = {
        "dt (s)": data.replace(dt, b"\x64dt_s" + f64(-0.01)),
        "sample time t (s)": data.replace(b"\x63t_s" + f64(sim.t_s), b"\x63t_s" + f64(sim.t_s + 1e-9)),
        "sample state": data[:heading + 12] + f64(math.nan) + data[heading + 21:],
        "not a saved Simulator": data[: len(data) // 2],
    }
    for named, bad in cases.items():
        assert bad != data, named
        with pytest.raises(handpos.HandposError, match=re.escape(named)):
            restore(bad, world)
    with pytest.raises(handpos.HandposError, match="not a saved Simulator"):
        restore(b"", world)
    with pytest.raises(TypeError):
        restore(data, "not a world")


def test_a_pickle_of_another_format_is_refused_as_such() -> None:
    restore, data, world = saved(simulator("paper"))
    header = b"\x66format\x01"
    assert data.startswith(b"\xa2" + header)  # a map of two: format, simulator
    with pytest.raises(handpos.HandposError, match="pickle format 2; this handpos reads format 1"):
        restore(data.replace(header, b"\x66format\x02", 1), world)


def test_a_paper_world_pickle_of_the_earlier_format_still_loads() -> None:
    # Made by the handpos before this format (Simulator._from_parts), of the case study after
    # 1 s: it continues as a new case study does from there.
    old = pickle.loads((Path(__file__).parent / "data" / "simulator-paper-format0.pickle").read_bytes())
    fresh = Simulator(Vessel.lauv(), Controller(Vessel.lauv(), Line(start_m=(0.0, 0.0), course_rad=0.0,
                                                                     speed_m_s=1.0), 1.0, **GAINS),
                      CURRENT, START, 0.01)
    fresh.run(1.0)
    assert old.steps == fresh.steps == 100
    assert_same_runs(old.run(5.0), fresh.run(5.0))
