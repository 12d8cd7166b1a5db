"""Objects that travel: pickling and deepcopy of the four classes (a copy continues to the same
result as the original, bit for bit), exceptions that cross a process pool with their data,
a simulator read from another thread while it runs, and the new properties and constructors.

The independent reference of each round trip is the original object continued without
interruption: equality is exact (`np.array_equal`), not within a tolerance.
"""

from __future__ import annotations

import concurrent.futures
import copy
import inspect
import math
import pickle
import threading
import time

import numpy as np
import pytest

import handpos
from handpos import _handpos as native

PSI0 = math.radians(45.0)
CURRENT = [-0.05, 0.16]
GAINS = dict(kp=[0.5, 0.5], kv=[10.0, 10.0], ki=[0.007, 0.007])


def paper_objects(mode: str = "tracking", sampling: str = "hold", dt_s: float = 0.01):
    vessel = handpos.Vessel.lauv()
    line = handpos.Line(start_m=(0.0, 0.0), course_rad=0.0, speed_m_s=1.0)
    ctrl = handpos.Controller(vessel, line, 1.0, mode=mode, **GAINS)
    state = [-10 - math.cos(PSI0), 50 - math.sin(PSI0), PSI0, 0.0, 0.0, 0.0]
    sim = handpos.Simulator(vessel, ctrl, CURRENT, state, dt_s, sampling=sampling)
    return vessel, line, ctrl, sim


def assert_same_arrays(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def random_vessels(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    vessels = []
    while len(vessels) < n:
        m22, m33, m23 = rng.uniform(5, 50), rng.uniform(1, 10), rng.uniform(-1, 1)
        mass = [[rng.uniform(5, 50), 0, 0], [0, m22, m23], [0, m23, m33]]
        damping = [[rng.uniform(1, 5), 0, 0], [0, rng.uniform(5, 30), rng.uniform(-10, 10)],
                   [0, rng.uniform(-5, 5), rng.uniform(2, 10)]]
        actuation = [[1, 0], [0, rng.uniform(5, 30)], [0, rng.uniform(-10, -1)]]
        try:
            vessels.append(handpos.Vessel(mass, damping, actuation))
        except handpos.HandposError:
            continue
    return vessels


def assert_same_vessel(a: handpos.Vessel, b: handpos.Vessel) -> None:
    assert np.array_equal(a.mass, b.mass)
    assert np.array_equal(a.damping, b.damping)
    assert np.array_equal(a.actuation, b.actuation)
    assert a.coefficients == b.coefficients
    assert a.pivot_offset_m == b.pivot_offset_m


# ------------------------------------------------------------------------------- Vessel, Line
@pytest.mark.parametrize("clone", [lambda o: pickle.loads(pickle.dumps(o)), copy.deepcopy, copy.copy])
def test_vessel_round_trip_is_exact_for_the_lauv_and_random_vessels(clone):
    for vessel in [handpos.Vessel.lauv(), *random_vessels(40)]:
        restored = clone(vessel)
        assert restored is not vessel
        assert_same_vessel(restored, vessel)
        y, f = [1.0, -2.0, 0.3, 0.8, -0.1, 0.05], [3.0, 0.1]
        assert np.array_equal(restored.derivative(y, f, CURRENT), vessel.derivative(y, f, CURRENT))


def test_rebuilding_from_pivot_matrices_alone_is_not_exact_so_the_pickle_does_not_do_it():
    # Why Vessel pickles through _from_pivot_model: Vessel(..., frame="pivot") forgets the
    # pivot offset always, and for some vessels moves the model again by a rounding residual.
    vessels = random_vessels(40)
    rebuilt = [handpos.Vessel(v.mass, v.damping, v.actuation, frame="pivot") for v in vessels]
    assert all(abs(r.pivot_offset_m) < 1e-9 < abs(v.pivot_offset_m) for r, v in zip(rebuilt, vessels))
    assert any(r.coefficients != v.coefficients for r, v in zip(rebuilt, vessels))


def test_line_round_trip_is_exact():
    line = handpos.Line(start_m=(3.5, -1.25), course_rad=0.7, speed_m_s=0.8, t0_s=3600.0)
    for restored in (pickle.loads(pickle.dumps(line)), copy.deepcopy(line)):
        assert repr(restored) == repr(line)
        for t in (3600.0, 3700.123, 1e5):
            assert np.array_equal(restored.point(t), line.point(t))


# ---------------------------------------------------------------------------------- Controller
@pytest.mark.parametrize("mode", ["tracking", "path_following"])
@pytest.mark.parametrize("clone", [lambda o: pickle.loads(pickle.dumps(o)), copy.deepcopy])
def test_controller_copy_continues_bit_for_bit(mode, clone):
    _, _, _, sim = paper_objects(mode)
    ctrl = handpos.Controller(handpos.Vessel.lauv(), handpos.Line(course_rad=0.3), 1.0, mode=mode, **GAINS)
    ctrl.max_gap_s = 0.25
    states = []
    for _ in range(40):
        sim.step()
        states.append(sim.state)
    for k, s in enumerate(states[:20]):
        ctrl.update(0.01 * k, s)
    twin = clone(ctrl)
    assert twin is not ctrl
    assert twin.max_gap_s == 0.25
    assert np.array_equal(twin.integral_m_s, ctrl.integral_m_s)
    # The next update integrates from the last one's memory (trapezoid): equal bit for bit,
    # the gap rule included (0.3 s > max_gap_s at k = 30).
    for k, s in enumerate(states[20:], start=20):
        t = 0.01 * k + (0.3 if k >= 30 else 0.0)
        a, b = ctrl.update(t, s), twin.update(t, s)
        assert_same_arrays({k_: np.asarray(v) for k_, v in a.items() if v is not None},
                           {k_: np.asarray(v) for k_, v in b.items() if v is not None})
        assert a["gap_s"] == b["gap_s"]
        assert (a["gap_s"] is not None) == (k == 30)
    assert np.array_equal(twin.integral_m_s, ctrl.integral_m_s)
    assert abs(ctrl.integral_m_s[1]) > 0


def test_a_pickled_controller_without_memory_does_not_integrate_its_first_update():
    ctrl = paper_objects()[2]
    ctrl.set_integral_m_s([2.0, -3.0])
    twin = pickle.loads(pickle.dumps(ctrl))
    s = [1.0, 2.0, 0.1, 1.0, 0.0, 0.0]
    assert np.array_equal(twin.update(5.0, s)["integral_m_s"], [2.0, -3.0])
    assert np.array_equal(ctrl.update(5.0, s)["integral_m_s"], [2.0, -3.0])


def test_a_bad_controller_state_is_a_config_error_naming_it():
    ctrl = paper_objects()[2]
    cls, args, state = ctrl.__reduce__()
    for bad, named in [
        ({**state, "integral_m_s": [float("nan"), 0.0]}, "integral"),
        ({**state, "last_update": (1.0, [0.0])}, "last_update rate"),
        ({**state, "last_update": "x"}, "last_update"),
        ({k: v for k, v in state.items() if k != "max_gap_s"}, "max_gap_s"),
        ({**state, "max_gap_s": -1.0}, "gap"),
        ([1, 2], "dict"),
    ]:
        fresh = cls(*args)
        with pytest.raises(handpos.ConfigError, match=named):
            fresh.__setstate__(bad)
        assert np.array_equal(fresh.integral_m_s, [0.0, 0.0])


# ----------------------------------------------------------------------------------- Simulator
@pytest.mark.parametrize("sampling", ["hold", "continuous"])
def test_an_unpickled_simulator_continues_to_exactly_the_same_result(sampling):
    sim = paper_objects(sampling=sampling)[3]
    sim.run(300.0)
    twin = pickle.loads(pickle.dumps(sim))
    assert twin.steps == sim.steps == 30_000
    assert twin.t_s == sim.t_s
    assert np.array_equal(twin.state, sim.state)
    assert np.array_equal(twin.controller.integral_m_s, sim.controller.integral_m_s)
    assert_same_arrays(sim.run(300.0), twin.run(300.0))
    assert twin.steps == sim.steps == 60_000


def test_a_deepcopied_simulator_is_independent_and_continues_the_same():
    sim = paper_objects()[3]
    sim.run(5.0)
    twin = copy.deepcopy(sim)
    twin.run(1.0)                # the copy moves on: the original does not
    assert sim.steps == 500 and twin.steps == 600
    sim.run(1.0)
    assert np.array_equal(sim.state, twin.state)
    assert_same_arrays(sim.output and {k: np.asarray(v) for k, v in sim.output.items() if v is not None},
                       {k: np.asarray(v) for k, v in twin.output.items() if v is not None})


def test_a_simulator_pickled_at_step_0_runs_as_a_fresh_one():
    a, b = paper_objects()[3], paper_objects()[3]
    c = pickle.loads(pickle.dumps(b))
    assert_same_arrays(a.run(20.0), c.run(20.0))


def test_simulator_controller_is_a_copy_with_the_present_integral_states():
    _, _, ctrl, sim = paper_objects()
    sim.run(60.0)
    inner = sim.controller
    assert np.array_equal(ctrl.integral_m_s, [0.0, 0.0])          # the object passed in
    assert np.array_equal(inner.integral_m_s, sim.output["integral_m_s"])
    assert np.all(inner.integral_m_s != 0.0)
    inner.reset()                                                 # a copy: the run is unchanged
    assert np.array_equal(sim.controller.integral_m_s, sim.output["integral_m_s"])
    assert inner.max_gap_s == 1.0 and sim.controller.line.course_rad == 0.0


# --------------------------------------------------------------------------------- exceptions
def diverging_simulator() -> handpos.Simulator:
    data = handpos.Scenario.paper().to_dict()
    data["trajectory"]["speed"] = 0.5
    data["simulation"]["dt"] = 0.2
    return handpos.Scenario.from_dict(data).build()[2]


def diverge_in_worker() -> None:
    diverging_simulator().run(600.0)


def test_every_exception_class_is_importable_under_its_module_and_pickles_its_attributes():
    classes = [handpos.HandposError, handpos.ModelError, handpos.ConfigError,
               handpos.DivergenceError, handpos.SimulatorBusyError]
    for cls in classes:
        assert cls.__module__ == "handpos._handpos"
        assert getattr(native, cls.__name__) is cls
        err = cls("message with a value 3.5")
        err.extra = {"a": np.arange(3.0)}
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is cls and back.args == err.args
        assert np.array_equal(back.extra["a"], err.extra["a"])
    scen = handpos.ScenarioError("bad", source="x.toml", table="vessel", key="mass")
    back = pickle.loads(pickle.dumps(scen))
    assert (type(back), back.args, back.source, back.table, back.key) == (
        handpos.ScenarioError, ("bad",), "x.toml", "vessel", "mass")


def test_a_divergence_error_crosses_a_process_pool_with_its_partial_data():
    with pytest.raises(handpos.DivergenceError) as local:
        diverging_simulator().run(600.0)
    assert local.value.step == 9
    with concurrent.futures.ProcessPoolExecutor(max_workers=1) as pool:
        future = pool.submit(diverge_in_worker)
        with pytest.raises(handpos.DivergenceError) as remote:
            future.result(timeout=120)
    err = remote.value
    assert type(err) is handpos.DivergenceError
    assert err.args == local.value.args
    assert (err.step, err.t_s) == (local.value.step, local.value.t_s) == (9, 1.8)
    assert_same_arrays(err.partial, local.value.partial)
    assert len(err.partial["t"]) == 9


# ------------------------------------------------------------------------------------ threads
def test_reading_a_running_simulator_from_another_thread_raises_busy_not_runtime_error():
    sim = paper_objects()[3]
    reference = paper_objects()[3]
    errors: list[BaseException] = []

    def run() -> None:
        try:
            sim.run(1000.0, record_every=10**6)
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            errors.append(e)

    worker = threading.Thread(target=run)
    worker.start()
    busy = None
    deadline = time.monotonic() + 60.0
    while worker.is_alive() and time.monotonic() < deadline:
        try:
            sim.state
        except handpos.SimulatorBusyError as e:
            busy = e
            break
        time.sleep(0.001)
    for read in (lambda: sim.output, lambda: sim.t_s, lambda: sim.controller, lambda: pickle.dumps(sim)):
        if worker.is_alive():
            with pytest.raises(handpos.SimulatorBusyError):
                read()
    worker.join()
    assert not errors
    assert busy is not None, "the run ended before it was seen running"
    assert "another thread" in str(busy) and isinstance(busy, handpos.HandposError)
    # After the run, reading works and the run was not disturbed by the reads.
    reference.run(1000.0, record_every=10**6)
    assert sim.steps == reference.steps == 100_000
    assert np.array_equal(sim.state, reference.state)


# ------------------------------------------------------------------- properties, constructors
def test_controller_exposes_its_gains_line_and_a_repr():
    line = handpos.Line(start_m=(1.0, 2.0), course_rad=0.25, speed_m_s=0.5)
    ctrl = handpos.Controller(handpos.Vessel.lauv(), line, 1.5, kp=[0.5, 0.4], kv=[10, 9],
                              ki=[0.007, 0.006], mode="path_following")
    assert np.array_equal(ctrl.kp, [0.5, 0.4]) and ctrl.kp.dtype == np.float64
    assert np.array_equal(ctrl.kv, [10.0, 9.0])
    assert np.array_equal(ctrl.ki, [0.007, 0.006])
    ctrl.kp[0] = 99.0                                   # a new array each time
    assert ctrl.kp[0] == 0.5
    assert repr(ctrl.line) == repr(line)
    text = repr(ctrl)
    for part in ("mode='path_following'", "hand_distance_m=1.5", "kp=[0.5, 0.4]", "kv=[10.0, 9.0]",
                 "ki=[0.007, 0.006]", "course_rad=0.25"):
        assert part in text, part
    ctrl.set_line(handpos.Line(course_rad=1.0), 0.0)
    assert ctrl.line.course_rad == 1.0


@pytest.mark.parametrize("l", [1.0, 1.7])
def test_hand_position_initial_state_equals_the_hand_computed_pivot_state(l):
    vessel = handpos.Vessel.lauv()
    ctrl = handpos.Controller(vessel, handpos.Line(), l, **GAINS)
    velocity = (0.3, -0.02, 0.01)
    by_hand = [-10 - l * math.cos(PSI0), 50 - l * math.sin(PSI0), PSI0, *velocity]
    a = handpos.Simulator(vessel, ctrl, CURRENT, dt_s=0.01, hand_position_m=(-10, 50),
                          heading_rad=PSI0, velocity=velocity)
    b = handpos.Simulator(vessel, ctrl, CURRENT, by_hand, 0.01)
    assert np.array_equal(a.state, by_hand)
    assert np.allclose(a.output["hand_position_m"], [-10, 50], atol=1e-12, rtol=0)
    assert_same_arrays(a.run(10.0), b.run(10.0))
    c = handpos.Simulator(vessel, ctrl, CURRENT, dt_s=0.01, hand_position_m=(-10, 50), heading_rad=PSI0)
    assert np.array_equal(c.state[3:], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("kwargs, named", [
    (dict(initial_state=[0] * 6, hand_position_m=(0, 0), heading_rad=0.0), "not both"),
    (dict(initial_state=[0] * 6, heading_rad=0.0), "heading_rad"),
    (dict(initial_state=[0] * 6, velocity=(0, 0, 0)), "velocity"),
    (dict(initial_state=[0] * 6, heading_rad=0.0, velocity=(0, 0, 0)), "heading_rad and velocity"),
    (dict(hand_position_m=(0, 0)), "heading_rad"),
    (dict(heading_rad=0.0), "initial_state"),
    (dict(), "initial_state"),
    (dict(hand_position_m=(0, float("nan")), heading_rad=0.0), r"hand_position_m\[1\]"),
    (dict(hand_position_m=(0, 0), heading_rad=float("inf")), "heading_rad"),
    (dict(hand_position_m=(0, 0), heading_rad="north"), "heading_rad"),
    (dict(hand_position_m=(0, 0), heading_rad=0.0, velocity=(0, 0)), "velocity"),
])
def test_ambiguous_or_bad_initial_states_are_config_errors_naming_them(kwargs, named):
    vessel, _, ctrl, _ = paper_objects()
    with pytest.raises(handpos.ConfigError, match=named):
        handpos.Simulator(vessel, ctrl, CURRENT, dt_s=0.01, **kwargs)


def test_simulator_without_dt_is_a_config_error():
    vessel, _, ctrl, _ = paper_objects()
    with pytest.raises(handpos.ConfigError, match="dt_s"):
        handpos.Simulator(vessel, ctrl, CURRENT, [0.0] * 6)


@pytest.mark.parametrize("deg", [0.0, 30.0, -135.0, 720.5])
def test_course_deg_equals_course_rad_of_the_same_angle(deg):
    a = handpos.Line(start_m=(1, 2), course_deg=deg, speed_m_s=0.7)
    b = handpos.Line(start_m=(1, 2), course_rad=math.radians(deg), speed_m_s=0.7)
    assert a.course_rad == b.course_rad and a.course_deg == math.degrees(b.course_rad)
    assert np.array_equal(a.point(12.5), b.point(12.5))


def test_course_rad_and_course_deg_together_or_bad_are_refused():
    with pytest.raises(handpos.ConfigError, match="course_rad or course_deg, not both"):
        handpos.Line(course_rad=0.0, course_deg=0.0)
    with pytest.raises(handpos.ConfigError, match="course_deg"):
        handpos.Line(course_deg="east")
    with pytest.raises(handpos.ConfigError, match="course"):
        handpos.Line(course_deg=float("nan"))
    assert handpos.Line().course_rad == 0.0


@pytest.mark.parametrize("cls", [handpos.Vessel, handpos.Line, handpos.Controller, handpos.Simulator])
def test_every_public_method_and_property_has_a_docstring(cls):
    assert cls.__doc__ and len(cls.__doc__) > 60
    missing = []
    for name, member in inspect.getmembers(cls):
        if name.startswith("_") and name not in ("__reduce__", "__setstate__", "__repr__"):
            continue
        if name in ("__setstate__",) and not hasattr(member, "__doc__"):
            continue
        doc = (getattr(member, "__doc__", None) or "").strip()
        # pyo3 puts the text signature first; the doc proper follows it.
        body = doc.split("--\n", 1)[-1].strip() if "--\n" in doc else doc
        if len(body) < 15:
            missing.append(name)
    assert not missing, f"{cls.__name__}: no docstring on {missing}"
