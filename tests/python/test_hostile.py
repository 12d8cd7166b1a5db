"""Hostile input to the native API, and random runs.

Every call either succeeds, with results that are checked against what was passed in, or
raises a ``handpos.HandposError`` whose message names the argument (or the quantity derived
from it) that is wrong. Anything else escaping - TypeError, OverflowError, SystemError, or
PyO3's PanicException, which derives from BaseException - fails the test.

Each property test makes one argument hostile and keeps the others valid, so that the message
can be required to name that argument; one test makes every argument hostile at once.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence
from decimal import ROUND_HALF_UP, Decimal
from typing import Any, TypeVar

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import handpos
from handpos import Scenario

T = TypeVar("T")

LAUV_MASS = [[19.0, 0.0, 0.0], [0.0, 34.0, 0.0], [0.0, 0.0, 2.1]]
LAUV_DAMPING = [[2.4, 0.0, 0.0], [0.0, 23.0, -11.5], [0.0, 3.1, 9.7]]
LAUV_ACTUATION = [[1.0, 0.0], [0.0, 19.2], [0.0, -7.68]]
PAPER_STATE = [-10.707, 49.293, 0.785, 0.0, 0.0, 0.0]
PAPER_GAINS = {"kp": (0.5, 0.5), "kv": (10.0, 10.0), "ki": (0.007, 0.007)}
# Inputs of magnitude 0 or within [1/MODERATE, MODERATE] must give finite outputs; beyond
# that, finite inputs may overflow (l = 5e-324 makes 1/l infinite) and get an error instead.
MODERATE = 1e6

# Examples per property test: every call is a few microseconds, so hypothesis's own work
# dominates; HANDPOS_HOSTILE_EXAMPLES=20000 makes a longer search.
HOSTILE_EXAMPLES = int(os.environ.get("HANDPOS_HOSTILE_EXAMPLES", "300"))
HOSTILE = settings(max_examples=HOSTILE_EXAMPLES, deadline=None,
                   suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------------------ harness
def attempt(call: Callable[[], T]) -> T | handpos.HandposError:
    """The value of ``call()`` or the HandposError it raised; any other exception fails."""
    try:
        return call()
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # PanicException is a BaseException
        if isinstance(err, handpos.HandposError):
            return err
        raise AssertionError(f"escaped as {type(err).__module__}.{type(err).__name__}: {err}") from err


def assert_names(err: handpos.HandposError, needles: Sequence[str]) -> None:
    message = str(err)
    assert message, f"{type(err).__name__} without a message"
    assert any(n in message for n in needles), f"{message!r} names none of {list(needles)}"


def all_moderate(*values: Any) -> bool:
    """Every number in ``values`` (nested) is a finite float or int no larger than MODERATE;
    False for anything that is not a number."""
    def ok(v: Any) -> bool:
        if isinstance(v, (bool, np.bool_, str, bytes)) or v is None:
            return False
        if isinstance(v, (int, float, np.integer, np.floating)):
            x = abs(float(v))
            return x == 0.0 or 1.0 / MODERATE <= x <= MODERATE
        if isinstance(v, (list, tuple, np.ndarray)):
            return all(ok(x) for x in v)
        return False
    return all(ok(v) for v in values)


def finite_arrays(data: Mapping[str, Any], skip: Sequence[str] = ()) -> bool:
    # None is a value's absence (an output's gap_s when there was no gap), not a number.
    return all(np.isfinite(np.asarray(v, dtype=float)).all() for k, v in data.items()
               if k not in skip and v is not None)


# ------------------------------------------------------------------------------ strategies
special_floats = st.sampled_from([
    math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, -1e-300, 0.0, -0.0, 5e-324,
    1.7976931348623157e308, -1.0,
])
hostile_float = st.one_of(special_floats, st.floats())
hostile_scalar = st.one_of(
    hostile_float,
    st.none(), st.booleans(), st.integers(), st.integers(min_value=10**309),
    st.text(max_size=4), st.binary(max_size=4), st.complex_numbers(max_magnitude=10),
    st.just(np.float32(1.5)), st.just(np.int64(3)), st.just(np.bool_(True)),
    st.just(np.array(2.0)), st.just({"a": 1}), st.just({1.0, 2.0}),
)
hostile_dtypes: st.SearchStrategy[np.dtype[Any]] = st.sampled_from([
    np.dtype(t) for t in (np.float64, np.float32, np.int64, np.bool_, np.complex128, "U2")
])
hostile_array: st.SearchStrategy[np.ndarray[Any, Any]] = hnp.arrays(
    dtype=hostile_dtypes,
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
)
hostile_value = st.one_of(
    hostile_scalar,
    hostile_array,
    st.lists(hostile_scalar, max_size=7),
    st.lists(st.lists(hostile_float, max_size=4), max_size=4),  # ragged matrices
    st.tuples(hostile_float, hostile_float),
)


@st.composite
def perturbed(draw: st.DrawFn, base: Any, entry: st.SearchStrategy[Any] = hostile_float) -> Any:
    """``base`` (a vector or a matrix) with 1-3 entries replaced, as a list, tuple or array."""
    value = [list(row) if isinstance(row, list) else row for row in base]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(value) - 1))
        if isinstance(value[i], list):
            value[i][draw(st.integers(0, len(value[i]) - 1))] = draw(entry)
        else:
            value[i] = draw(entry)
    kind = draw(st.sampled_from(["list", "tuple", "array"]))
    if kind == "tuple":
        return tuple(tuple(r) if isinstance(r, list) else r for r in value)
    if kind == "array":
        try:
            return np.array(value)
        except (ValueError, TypeError, OverflowError):  # not rectangular or not numbers
            return value
    return value


def argument(base: Any, **extra: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """A hostile replacement for an argument whose valid value is ``base``."""
    options = [hostile_value, *extra.values()]
    if isinstance(base, (list, tuple)):
        options += [perturbed(base), perturbed(base, hostile_scalar)]
    return st.one_of(*options)


# ------------------------------------------------------------------------------ Vessel
VESSEL_ARGS = {"mass": LAUV_MASS, "damping": LAUV_DAMPING, "actuation": LAUV_ACTUATION,
               "frame": "centre"}
# A bad matrix may be reported by the derived quantity it breaks (Appendix I coefficients,
# the pivot point of Assumption 5, M^-1 B).
VESSEL_NEEDLES = {
    "mass": ("mass", "pivot", "rudder", "det", "X1", "X2", "Y1", "Y2", "tau_u", "tau_r"),
    "damping": ("damping", "X2", "Y2"),
    "actuation": ("actuation", "rudder", "thrust", "pivot", "tau_u", "tau_r"),
    "frame": ("frame", "pivot"),
}


def as_matrix(value: Any, shape: tuple[int, int]) -> np.ndarray | None:
    """``value`` as a float matrix of ``shape`` with moderate entries, else None."""
    if not all_moderate(value):
        return None
    try:
        matrix = np.array(value, dtype=float)
    except (ValueError, TypeError):
        return None
    return matrix if matrix.shape == shape else None


def check_vessel(v: Any, mass: Any, actuation: Any, frame: Any) -> None:
    """A vessel that was made has a usable model at its pivot point; where the inputs are
    moderate and M is well conditioned, the pivot point and the moved mass matrix are
    recomputed here from the inputs (numpy) and must agree."""
    m, d, b = v.mass, v.damping, v.actuation
    assert m.shape == (3, 3) and d.shape == (3, 3) and b.shape == (3, 2)
    assert np.isfinite(m).all() and np.isfinite(d).all() and np.isfinite(b).all()
    assert math.isfinite(v.pivot_offset_m)
    # Symmetric to the core's tolerance (1e-9 of the entries' scale; a structural zero given
    # as 1e-300 is accepted as zero and kept).
    assert np.allclose(m, m.T, rtol=1e-9, atol=1e-9 * np.abs(m).max())
    k = v.coefficients
    assert all(math.isfinite(x) for x in k.values())
    assert k["m11"] > 0 and k["det"] > 0
    m_in, b_in = as_matrix(mass, (3, 3)), as_matrix(actuation, (3, 2))
    if m_in is None or b_in is None or np.linalg.cond(m_in) > 1e8:
        return
    # Assumption 5: the rudder makes no sway acceleration at the pivot point x_p, where the
    # sway acceleration is (M^-1 B)[1][1] + x_p (M^-1 B)[2][1].
    g = np.linalg.solve(m_in, b_in)
    x_p = -g[1, 1] / g[2, 1]
    if frame == "pivot":
        assert v.pivot_offset_m == 0.0 and abs(x_p) <= 1e-6 * (1 + 1e-9)
        return
    assert v.pivot_offset_m == pytest.approx(x_p, rel=1e-8, abs=1e-12)
    t = np.eye(3)
    t[1, 2] = -x_p
    scale = np.abs(t.T @ m_in @ t).max()
    np.testing.assert_allclose(m, t.T @ m_in @ t, rtol=0, atol=1e-8 * scale)


@HOSTILE
@given(name=st.sampled_from(list(VESSEL_ARGS)), data=st.data())
def test_vessel_with_one_hostile_argument(name: str, data: st.DataObject) -> None:
    base = VESSEL_ARGS[name]
    hostile = data.draw(argument(base, names=st.sampled_from(["center", "pivot", "Centre", ""]))
                        if name == "frame" else argument(base), label=name)
    args = {**VESSEL_ARGS, name: hostile}
    result = attempt(lambda: handpos.Vessel(**args))
    if isinstance(result, handpos.HandposError):
        assert isinstance(result, (handpos.ModelError, handpos.ConfigError))
        assert_names(result, VESSEL_NEEDLES[name])
    else:
        check_vessel(result, args["mass"], args["actuation"], args["frame"])


@HOSTILE
@given(mass=argument(LAUV_MASS), damping=argument(LAUV_DAMPING),
       actuation=argument(LAUV_ACTUATION), frame=argument("centre"))
def test_vessel_with_every_argument_hostile(mass: Any, damping: Any, actuation: Any,
                                            frame: Any) -> None:
    result = attempt(lambda: handpos.Vessel(mass, damping, actuation, frame))
    if not isinstance(result, handpos.HandposError):
        check_vessel(result, mass, actuation, frame)


@HOSTILE
@given(method=st.sampled_from(["tau_from_f", "f_from_tau", "derivative"]), data=st.data())
def test_vessel_methods(method: str, data: st.DataObject) -> None:
    v = handpos.Vessel.lauv()
    args: dict[str, Any] = {"state": PAPER_STATE, "f": [1.0, 0.1], "current_m_s": [0.1, 0.2]}
    names = ["state", "f", "current_m_s"] if method == "derivative" else [
        "f" if method == "tau_from_f" else "tau"]
    args.setdefault("tau", [0.1, 0.01])
    name = data.draw(st.sampled_from(names), label="argument")
    args[name] = data.draw(argument(args[name]), label=name)
    call = getattr(v, method)
    result = attempt(lambda: call(*(args[n] for n in names)))
    if isinstance(result, handpos.HandposError):
        assert_names(result, [name])
    else:
        assert result.shape == ((6,) if method == "derivative" else (2,))
        if all_moderate(*(args[n] for n in names)):
            assert np.isfinite(result).all()


# ------------------------------------------------------------------------------ Line
LINE_NEEDLES = {"start_m": ("start_m", "line start"), "course_rad": ("course_rad", "course"),
                "speed_m_s": ("speed_m_s", "speed")}


@HOSTILE
@given(name=st.sampled_from(list(LINE_NEEDLES)), data=st.data())
def test_line_with_one_hostile_argument(name: str, data: st.DataObject) -> None:
    args: dict[str, Any] = {"start_m": (3.0, -4.0), "course_rad": 0.5, "speed_m_s": 1.5}
    args[name] = data.draw(argument(args[name]), label=name)
    result = attempt(lambda: handpos.Line(**args))
    if isinstance(result, handpos.HandposError):
        assert isinstance(result, handpos.ConfigError)
        assert_names(result, LINE_NEEDLES[name])
        return
    # What was made is what was asked for, and the line starts where it was told to.
    given_course = 0.0 if args["course_rad"] is None else args["course_rad"]  # None: not given
    assert result.course_rad == float(given_course)
    assert result.speed_m_s == float(args["speed_m_s"]) > 0
    start = np.asarray(result.start_m)
    given_start = (0.0, 0.0) if args["start_m"] is None else args["start_m"]  # the default
    assert list(start) == [float(x) for x in np.asarray(given_start, dtype=float)]
    assert (result.point(0.0) == start).all()


@HOSTILE
@given(t=argument(1.0))
def test_line_point(t: Any) -> None:
    line = handpos.Line((3.0, -4.0), 0.5, 1.5)
    result = attempt(lambda: line.point(t))
    if isinstance(result, handpos.HandposError):
        assert_names(result, ["t_s"])
    elif all_moderate(t):
        expected = np.array([3.0, -4.0]) + 1.5 * float(t) * np.array([math.cos(0.5), math.sin(0.5)])
        np.testing.assert_allclose(result, expected, rtol=1e-12, atol=1e-9)


# ------------------------------------------------------------------------------ Controller
CONTROLLER_NEEDLES = {
    "vessel": ("vessel",), "line": ("line",), "hand_distance_m": ("hand_distance_m", "hand distance"),
    "kp": ("kp",), "kv": ("kv",), "ki": ("ki",), "mode": ("mode",),
}


def controller_args() -> dict[str, Any]:
    return {"vessel": handpos.Vessel.lauv(), "line": handpos.Line((0.0, 0.0), 0.0, 1.0),
            "hand_distance_m": 1.0, **PAPER_GAINS, "mode": "tracking"}


def check_output(out: Mapping[str, Any], mode: str) -> None:
    assert np.isfinite(out["tau"]).all() and np.isfinite(out["f"]).all()
    skip = ["current_estimate_m_s"] if mode == "path_following" else []
    assert finite_arrays(out, skip), out


@HOSTILE
@given(name=st.sampled_from(list(CONTROLLER_NEEDLES)), data=st.data())
def test_controller_with_one_hostile_argument(name: str, data: st.DataObject) -> None:
    args = controller_args()
    base = args[name] if isinstance(args[name], (str, float, tuple)) else 0.0
    args[name] = data.draw(
        argument(base, modes=st.sampled_from(["path_following", "Tracking", "track", ""]))
        if name == "mode" else argument(base), label=name)
    result = attempt(lambda: handpos.Controller(**args))
    if isinstance(result, handpos.HandposError):
        assert isinstance(result, handpos.ConfigError)
        assert_names(result, CONTROLLER_NEEDLES[name])
        return
    assert result.hand_distance_m == float(args["hand_distance_m"]) > 0
    assert result.mode == args["mode"]
    out = attempt(lambda: result.update(0.0, PAPER_STATE))
    if isinstance(out, handpos.HandposError):
        # Finite but extreme gains or l can overflow the law; the error says so.
        assert not all_moderate(args["hand_distance_m"], args["kp"], args["kv"], args["ki"])
        assert_names(out, ["controller output"])
    else:
        assert np.isfinite(out["tau"]).all() and np.isfinite(out["f"]).all()
        if all_moderate(args["hand_distance_m"], args["kp"], args["kv"], args["ki"]):
            check_output(out, result.mode)


@HOSTILE
@given(mode=st.sampled_from(["tracking", "path_following"]),
       updates=st.lists(st.tuples(argument(0.0), argument(PAPER_STATE)), min_size=1, max_size=3))
def test_controller_update(mode: str, updates: list[tuple[Any, Any]]) -> None:
    args = {**controller_args(), "mode": mode}
    controller = handpos.Controller(**args)
    last_t: float | None = None
    for t, state in updates:
        result = attempt(lambda: controller.update(t, state))
        if isinstance(result, handpos.HandposError):
            assert isinstance(result, handpos.ConfigError)
            assert_names(result, ["t_s", "controller time", "state", "controller output",
                                  "earlier than the previous"])
            if "earlier than the previous" in str(result):
                assert last_t is not None and float(t) < last_t
            continue
        # A time before the previous update is always refused.
        assert last_t is None or float(t) >= last_t
        last_t = float(t)
        if all_moderate(t, state):
            check_output(result, mode)
        assert np.isfinite(controller.integral_m_s).all()


# ------------------------------------------------------------------------------ Simulator
SIMULATOR_NEEDLES = {
    "vessel": ("vessel",), "controller": ("controller",),
    "world": ("world", "current"),
    "initial_state": ("initial_state", "initial state"),
    "dt_s": ("dt_s", "dt (s)"), "sampling": ("sampling",), "t0_s": ("t0_s", "t0 (s)"),
}


def simulator_args() -> dict[str, Any]:
    return {"vessel": handpos.Vessel.lauv(), "controller": handpos.Controller(**controller_args()),
            "world": (-0.05, 0.16), "initial_state": PAPER_STATE, "dt_s": 0.05,
            "sampling": "hold", "t0_s": 0.0}


def steps_in(duration_s: float, dt_s: float) -> int:
    """duration / dt (as a float) rounded half away from zero, exactly (decimal arithmetic)."""
    return int(Decimal(duration_s / dt_s).to_integral_value(rounding=ROUND_HALF_UP))


def check_run(data: dict[str, Any], dt_s: float, t0_s: float, steps: int,
              record_every: int = 1) -> None:
    """A finished run: every key, equal lengths, the expected rows, times on the step grid."""
    # Exact navigation here: every key but the measured ones.
    assert list(data) == [k for k in handpos.RUN_KEYS if not k.endswith("_meas")]
    rows = 1 + steps // record_every + (1 if steps % record_every else 0)
    assert {len(v) for v in data.values()} == {rows}
    assert finite_arrays(data, ["current_x_est", "current_y_est"])
    assert data["t"][0] == t0_s
    assert data["t"][-1] == pytest.approx(t0_s + steps * dt_s, rel=1e-12, abs=1e-12)


def check_divergence(err: handpos.DivergenceError, steps_before: int) -> None:
    """The partial data of a divergence: finite, ending at the last good step."""
    assert isinstance(err.step, int) and err.step > steps_before
    assert "step" in str(err) and "t = " in str(err)
    lengths = {len(v) for v in err.partial.values()}
    assert len(lengths) == 1 and lengths.pop() >= 1
    assert finite_arrays(err.partial, ["current_x_est", "current_y_est"])
    assert err.partial["t"][-1] <= err.t_s


@HOSTILE
@given(name=st.sampled_from(list(SIMULATOR_NEEDLES)),
       sampling=st.sampled_from(["hold", "continuous"]), data=st.data())
def test_simulator_with_one_hostile_argument(name: str, sampling: str, data: st.DataObject) -> None:
    args = {**simulator_args(), "sampling": sampling}
    base = args[name] if isinstance(args[name], (str, float, tuple, list)) else 0.0
    args[name] = data.draw(argument(base), label=name)
    result = attempt(lambda: handpos.Simulator(**args))
    if isinstance(result, handpos.HandposError):
        assert isinstance(result, handpos.ConfigError)
        assert_names(result, SIMULATOR_NEEDLES[name])
        return
    assert list(result.state) == [float(x) for x in np.asarray(args["initial_state"], dtype=float)]
    assert result.t_s == float(args["t0_s"]) and result.steps == 0
    dt = result.dt_s
    steps = 20
    run = attempt(lambda: result.run(steps * dt))
    if isinstance(run, handpos.DivergenceError):
        check_divergence(run, 0)
    elif isinstance(run, handpos.HandposError):
        # Only a duration too short for the step can be refused here (t0 + 20 dt == t0 + 0).
        assert_names(run, ["duration"])
    else:
        check_run(run, dt, float(args["t0_s"]), steps_in(steps * dt, dt))


durations = st.one_of(
    special_floats, st.floats(min_value=-10.0, max_value=3.0), st.floats(max_value=-1e-3),
    st.sampled_from([0.5, 0.49, 0.51, 1.0]).map(lambda k: ("dt", k)),  # fractions of a step
    hostile_scalar.filter(lambda x: not isinstance(x, (int, float)) or isinstance(x, bool)),
)
record_everies = st.one_of(
    st.integers(1, 50), st.sampled_from([0, -1, 2**64, 2**70, 10**18]),
    st.sampled_from([1.5, 2.0, True, "2", None, np.int64(3), np.uint8(4)]),
)


@HOSTILE
@given(dt=st.floats(1e-3, 0.1), sampling=st.sampled_from(["hold", "continuous"]),
       duration=durations, record_every=record_everies)
def test_run_with_hostile_duration_and_record_every(dt: float, sampling: str, duration: Any,
                                                    record_every: Any) -> None:
    """Durations stay below a few thousand steps or far above the 9e15-step limit: a hostile
    duration is not a reason to simulate for hours."""
    if isinstance(duration, tuple):
        duration = duration[1] * dt
    sim = handpos.Simulator(**{**simulator_args(), "dt_s": dt, "sampling": sampling})
    result = attempt(lambda: sim.run(duration, record_every))
    if isinstance(result, handpos.HandposError):
        assert isinstance(result, handpos.ConfigError)
        assert_names(result, ["duration", "record_every"])
        assert sim.steps == 0  # a refused run does not step
        return
    steps = steps_in(float(duration), dt)
    assert sim.steps == steps >= 1
    check_run(result, dt, 0.0, steps, int(record_every))


@HOSTILE
@given(current=argument((-0.05, 0.16)), mode=st.sampled_from(["tracking", "path_following"]))
def test_check_conditions_with_hostile_current(current: Any, mode: str) -> None:
    controller = handpos.Controller(**{**controller_args(), "mode": mode})
    result = attempt(lambda: handpos.check_conditions(controller, current))
    if isinstance(result, handpos.HandposError):
        assert_names(result, ["current_m_s"])
        return
    paper = handpos.Controller(**controller_args()).check([0.0, 0.0])
    assert len(result["conditions"]) == len(paper["conditions"])
    assert result["ok"] == all(c["holds"] for c in result["conditions"])
    if all_moderate(current):
        assert all(math.isfinite(c["value"]) for c in result["conditions"])
        assert all(isinstance(v, float) and math.isfinite(v) for v in result["steady_state"].values())


# ------------------------------------------------------------------------------ minimal cases
# Inputs the property tests found escaping as TypeError/OverflowError (or accepted as numbers)
# before convert.rs checked every argument; each must now be a ConfigError naming it.
def _controller(**changes: Any) -> Any:
    return handpos.Controller(**{**controller_args(), **changes})


def _simulator(**changes: Any) -> Any:
    return handpos.Simulator(**{**simulator_args(), **changes})


MINIMAL_CASES: list[tuple[str, Callable[[], Any], str]] = [
    ("str course", lambda: handpos.Line((0, 0), "x", 1.0),  # type: ignore[arg-type]
     "course_rad must be a number, got str 'x'"),
    ("huge int speed", lambda: handpos.Line((0, 0), 0.0, 10**400), "speed_m_s must be a finite number"),
    ("None hand distance", lambda: _controller(hand_distance_m=None), "hand_distance_m must be a number"),
    ("None mode", lambda: _controller(mode=None), "mode must be one of 'tracking', 'path_following'"),
    ("None vessel", lambda: _controller(vessel=None), "vessel must be a handpos.Vessel, got NoneType"),
    ("bytes gains", lambda: _controller(kp=b"ab"), "kp must be a sequence of 2 numbers, got bytes"),
    ("bool gain", lambda: _controller(kv=(True, 10.0)), "kv[0] must be a number, got bool True"),
    ("complex matrix", lambda: handpos.Vessel(np.array(LAUV_MASS, dtype=complex), LAUV_DAMPING,
                                              LAUV_ACTUATION), "mass[0][0] must be a number, got complex"),
    ("int frame", lambda: handpos.Vessel(LAUV_MASS, LAUV_DAMPING, LAUV_ACTUATION, 3),  # type: ignore[arg-type]
     "frame must be one of"),
    ("str dt", lambda: _simulator(dt_s="0.01"), "dt_s must be a number, got str '0.01'"),
    ("None sampling", lambda: _simulator(sampling=None), "sampling must be one of 'hold', 'continuous'"),
    ("str time", lambda: _controller().update("0", PAPER_STATE), "t_s must be a number, got str '0'"),
    ("negative record_every", lambda: _simulator().run(1.0, -1), "record_every must be a whole number >= 1, got int -1"),
    ("float record_every", lambda: _simulator().run(1.0, 1.5), "record_every must be a whole number >= 1, got float 1.5"),
    ("NaN current in check", lambda: _controller().check((math.nan, 0.0)), "current_m_s[0] must be finite"),
    ("initial state outside the envelope", lambda: _simulator(initial_state=[1e300, 0, 0, 0, 0, 0]),
     "x (m) must be inside the envelope in the initial state"),
    ("huge duration", lambda: _simulator().run(1e300), "duration (s) must be fewer than 9e15 steps, got 1e300"),
    # Found by the property tests after that: finite inputs whose commands overflow, and a
    # start time at which time stands still.
    ("thrust overflows", lambda: _controller(hand_distance_m=1.7976931348623157e308).update(0.0, PAPER_STATE),
     "controller output thrust is -inf for finite inputs: the control law overflowed for t_s = 0.0"),
    ("time cannot advance", lambda: _simulator(t0_s=1.7976931348623157e308),
     "t0 (s) must be small enough that t0 + dt > t0"),
]


def test_a_pivot_point_far_outside_the_vessel_is_refused() -> None:
    """A rudder with a large sway force and little yaw moment put the pivot point 118 m ahead
    of a 1 m vehicle (3e7 m for b22 = 4e9): the model moved there lost its sway-yaw
    determinant to cancellation, and the vessel was accepted with a mass matrix that is not
    positive definite, or refused with a message that blamed the mass matrix."""
    with pytest.raises(handpos.ModelError, match=r"pivot point lies 118\.\d+ m ahead .* beyond 24\.8"):
        handpos.Vessel(LAUV_MASS, LAUV_DAMPING, [[1.0, 0.0], [0.0, 14717.0], [0.0, -7.68]])
    # Within the limit (8 m, 32 yaw radii of gyration) it is made, at the right place.
    v = handpos.Vessel(LAUV_MASS, LAUV_DAMPING, [[1.0, 0.0], [0.0, 1000.0], [0.0, -7.68]])
    g = np.linalg.solve(LAUV_MASS, [[1.0, 0.0], [0.0, 1000.0], [0.0, -7.68]])
    assert v.pivot_offset_m == pytest.approx(-g[1, 1] / g[2, 1], rel=1e-12)


@pytest.mark.parametrize(("make", "expected"), [c[1:] for c in MINIMAL_CASES],
                         ids=[c[0] for c in MINIMAL_CASES])
def test_minimal_bad_arguments_raise_config_error(make: Callable[[], Any], expected: str) -> None:
    with pytest.raises(handpos.ConfigError) as info:
        make()
    assert expected in str(info.value)


@pytest.mark.parametrize("ratio", [1.5, 2.5, 3.5, 2.4999999999999996])
def test_scenario_steps_round_like_the_native_run(ratio: float) -> None:
    """Python's round() takes 2.5 to 2, the native run (Rust f64::round) to 3; the scenario's
    step count, which sizes its chunks and its summary, must be the native one."""
    dt = 0.5
    config = dataclasses.replace(Scenario.paper().simulation, dt_s=dt, duration_s=ratio * dt)
    gentle = _controller(kp=(0.1, 0.1), kv=(1.0, 1.0), ki=(0.001, 0.001))  # stable at dt = 0.5
    sim = _simulator(controller=gentle, dt_s=dt)
    sim.run(ratio * dt)
    assert config.steps == sim.steps == steps_in(ratio * dt, dt)


def test_divergence_in_step_carries_step_time_and_the_last_good_sample() -> None:
    """step() raised a DivergenceError without the step, t and partial that run() gives."""
    sim = _simulator(controller=_controller(kv=(100.0, 100.0)), dt_s=0.05)  # 1 - kv dt = -4
    with pytest.raises(handpos.DivergenceError) as info:
        for _ in range(10_000):
            sim.step()
    err = info.value
    assert err.step == sim.steps + 1
    assert err.t_s == pytest.approx(err.step * 0.05, rel=1e-12)
    assert list(err.partial) == [k for k in handpos.RUN_KEYS if not k.endswith("_meas")]
    assert list(err.partial["t"]) == [sim.t_s]
    np.testing.assert_array_equal([err.partial[k][0] for k in ("x", "y", "psi", "u_r", "v_r", "r")],
                                  sim.state)


# ------------------------------------------------------------------------------ random runs
@st.composite
def valid_ish_scenarios(draw: st.DrawFn) -> Scenario:
    """Scenarios inside the loader's domain with gains, l, speeds, currents and dt drawn over
    ranges wide enough that many runs diverge (about half, with the default seed search)."""
    positive = st.floats(0.01, 50.0)
    data = Scenario.paper().to_dict()
    data["controller"] = {
        "mode": draw(st.sampled_from(["tracking", "path_following"])),
        "hand_distance": draw(st.floats(0.05, 20.0)),
        "kp": [draw(positive), draw(positive)],
        "kv": [draw(st.floats(0.01, 30.0)), draw(st.floats(0.01, 30.0))],
        "ki": [draw(st.floats(1e-4, 5.0)), draw(st.floats(1e-4, 5.0))],
    }
    data["trajectory"] = {"kind": "line", "start": [draw(st.floats(-100, 100)), 0.0],
                          "course_deg": draw(st.floats(-360, 360)),
                          "speed": draw(st.floats(0.05, 5.0))}
    data["current"] = {"velocity": [draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))]}
    data["initial"] = {"hand_position": [draw(st.floats(-100, 100)), draw(st.floats(-100, 100))],
                       "heading_deg": draw(st.floats(-180, 180)),
                       "velocity": [draw(st.floats(-2, 2)), draw(st.floats(-1, 1)),
                                    draw(st.floats(-0.5, 0.5))]}
    dt = draw(st.floats(0.005, 0.1))  # kv dt up to 3: the sampled loop is stable or not
    data["simulation"] = {"dt": dt, "duration": draw(st.floats(dt, 20.0)),
                          "sampling": draw(st.sampled_from(["hold", "continuous"]))}
    return Scenario.from_dict(data, source="generated")


@settings(max_examples=60, deadline=None)
@given(valid_ish_scenarios())
def test_random_scenarios_finish_or_diverge_with_finite_partial_data(s: Scenario) -> None:
    _, _, sim = s.build()
    steps = s.simulation.steps
    assert steps == steps_in(s.simulation.duration_s, s.simulation.dt_s)
    result = attempt(lambda: sim.run(s.simulation.duration_s))
    if isinstance(result, handpos.DivergenceError):
        event("diverged")  # --hypothesis-show-statistics shows how often each branch ran
        err = result
        check_divergence(err, 0)
        # Recorded every step from step 0 up to the last good one, which is the step before
        # the failed one.
        assert len(err.partial["t"]) == err.step
        assert err.step <= steps
        assert err.t_s == pytest.approx(err.step * s.simulation.dt_s, rel=1e-12)
        # The Python path keeps the same partial data and says what happened.
        r = s.run()
        assert r.diverged and r.error and r.summary["divergence"]["step"] == err.step
        assert len(r) == err.step
    else:
        event("finished")
        assert not isinstance(result, handpos.HandposError), result
        check_run(result, s.simulation.dt_s, 0.0, steps)


def test_less_than_one_step_is_refused() -> None:
    """A duration of half a step used to run one whole step; it is now refused, as dt >
    duration is in scenario files."""
    sim = _simulator(dt_s=0.5)
    with pytest.raises(handpos.ConfigError, match="at least one step dt long"):
        sim.run(0.25)
    assert sim.steps == 0


def test_pure_functions_refuse_non_finite_input_instead_of_returning_nan() -> None:
    vessel = handpos.Vessel.lauv()
    with pytest.raises(handpos.ConfigError, match=r"state\[2\] must be finite"):
        vessel.derivative([0, 0, math.nan, 0, 0, 0], [0, 0], [0, 0])
    with pytest.raises(handpos.ConfigError, match=r"f\[1\] must be finite"):
        vessel.tau_from_f([1.0, math.inf])
    with pytest.raises(handpos.ConfigError, match="t_s must be finite"):
        handpos.Line().point(math.nan)
