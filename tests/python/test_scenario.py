"""Scenario files: loading, defaults, every class of bad input, round trips, chunked runs.

Pure Python: nothing here needs the native module.
"""

from __future__ import annotations

import copy
import json
import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpos import ConfigError, Result
from handpos import scenario as scenario_module
from handpos.scenario import (
    MAX_STEPS,
    ControllerConfig,
    CurrentConfig,
    InitialConfig,
    Scenario,
    ScenarioError,
    SimulationConfig,
    TrajectoryConfig,
    VesselConfig,
    run_recorded,
)

PAPER_FILE = Path(scenario_module.__file__).parent / "scenarios" / "paper.toml"
DELETE = object()

LAUV_CENTRE: dict[str, Any] = {
    "mass": [[19.0, 0.0, 0.0], [0.0, 34.0, 0.0], [0.0, 0.0, 2.1]],
    "damping": [[2.4, 0.0, 0.0], [0.0, 23.0, -11.5], [0.0, 3.1, 9.7]],
    "actuation": [[1.0, 0.0], [0.0, 19.2], [0.0, -7.68]],
}


def paper_dict() -> dict[str, Any]:
    return tomllib.loads(PAPER_FILE.read_text(encoding="utf-8"))


def changed(path: tuple[str, ...], value: object, base: dict[str, Any] | None = None) -> Any:
    """Copy of ``base`` (default: the paper dict) with ``path`` set to ``value`` or deleted."""
    data = copy.deepcopy(paper_dict() if base is None else base)
    target = data
    for key in path[:-1]:
        target = target.setdefault(key, {})
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


def matrix_dict() -> dict[str, Any]:
    data = paper_dict()
    data["vessel"] = copy.deepcopy(LAUV_CENTRE)
    return data


# ------------------------------------------------------------------------------ good files
def test_paper_scenario_matches_section_vii() -> None:
    s = Scenario.paper()
    assert s.name == "paper-case-study"
    assert s.source == "paper.toml"
    assert s.vessel == VesselConfig(preset="lauv")
    assert s.controller == ControllerConfig(
        mode="tracking", hand_distance_m=1.0, kp=(0.5, 0.5), kv=(10.0, 10.0), ki=(0.007, 0.007)
    )
    assert s.trajectory == TrajectoryConfig(
        kind="line", start_m=(0.0, 0.0), course_deg=0.0, speed_m_s=1.0
    )
    assert s.current == CurrentConfig(velocity_m_s=(-0.05, 0.16))
    assert s.initial == InitialConfig(
        hand_position_m=(-10.0, 50.0), heading_deg=45.0, velocity=(0.0, 0.0, 0.0)
    )
    assert s.simulation == SimulationConfig(dt_s=0.01, duration_s=600.0, sampling="hold")
    assert s.simulation.steps == 60_000


def test_packaged_file_and_paper_agree() -> None:
    assert Scenario.from_toml(PAPER_FILE) == Scenario.paper()
    assert Scenario.from_toml(str(PAPER_FILE)).source == str(PAPER_FILE)


def test_initial_pivot_point_from_hand_position() -> None:
    """p = h - l (cos psi, sin psi), Sec. III."""
    s = Scenario.paper()
    x, y, psi, u, v, r = s.initial.state(s.controller.hand_distance_m)
    assert psi == pytest.approx(math.pi / 4, abs=1e-15)
    assert (x, y) == pytest.approx((-10.0 - math.sqrt(0.5), 50.0 - math.sqrt(0.5)), abs=1e-12)
    assert (x + math.cos(psi), y + math.sin(psi)) == pytest.approx((-10.0, 50.0), abs=1e-12)
    assert (u, v, r) == (0.0, 0.0, 0.0)


def test_initial_pivot_position_is_used_as_given() -> None:
    data = changed(("initial", "hand_position"), DELETE)
    data["initial"]["position"] = [3, -4]
    s = Scenario.from_dict(data)
    assert s.initial.position_m == (3.0, -4.0)
    assert s.initial.state(2.0)[:2] == (3.0, -4.0)


def test_defaults_where_the_schema_marks_one() -> None:
    minimal = {
        "name": "minimal",
        "vessel": copy.deepcopy(LAUV_CENTRE),
        "controller": {"mode": "path_following", "hand_distance": 2, "kp": [1, 1],
                       "kv": [2, 2], "ki": [0.1, 0.1]},
        "trajectory": {"kind": "line", "speed": 0.5},
        "initial": {"hand_position": [0, 0], "heading_deg": 10},
        "simulation": {"dt": 0.1, "duration": 10},
    }
    s = Scenario.from_dict(minimal)
    assert s.vessel.frame == "centre"
    assert s.trajectory.start_m == (0.0, 0.0)
    assert s.trajectory.course_deg == 0.0
    assert s.current.velocity_m_s == (0.0, 0.0)
    assert s.initial.velocity == (0.0, 0.0, 0.0)
    assert s.simulation.sampling == "hold"
    # integers become floats
    assert isinstance(s.controller.hand_distance_m, float)
    assert all(isinstance(v, float) for v in s.controller.kp)


def test_matrices_and_frame() -> None:
    data = matrix_dict()
    data["vessel"]["frame"] = "pivot"
    s = Scenario.from_dict(data)
    assert s.vessel.preset is None
    assert s.vessel.frame == "pivot"
    assert s.vessel.mass == ((19.0, 0.0, 0.0), (0.0, 34.0, 0.0), (0.0, 0.0, 2.1))
    assert s.vessel.actuation == ((1.0, 0.0), (0.0, 19.2), (0.0, -7.68))


# ------------------------------------------------------------------------------ bad files
BAD_CASES: list[tuple[str, Callable[[], Any], str]] = [
    # unknown keys, with a suggestion
    ("unknown key", lambda: changed(("controller", "kpp"), [1, 1]),
     "paper.toml: [controller] kpp: unknown key (did you mean 'kp'?)"),
    ("unknown table", lambda: changed(("controler",), {}),
     "paper.toml: controler: unknown top-level key (did you mean 'controller'?)"),
    ("unknown key, no close match", lambda: changed(("simulation", "zzz"), 1),
     "paper.toml: [simulation] zzz: unknown key (known: dt, duration, sampling, record_every)"),
    # missing keys and tables
    ("missing key", lambda: changed(("controller", "kp"), DELETE),
     "paper.toml: [controller] kp: missing required key"),
    ("missing speed", lambda: changed(("trajectory", "speed"), DELETE),
     "paper.toml: [trajectory] speed: missing required key"),
    ("missing kind", lambda: changed(("trajectory", "kind"), DELETE),
     "paper.toml: [trajectory] kind: missing required key"),
    ("missing heading", lambda: changed(("initial", "heading_deg"), DELETE),
     "paper.toml: [initial] heading_deg: missing required key"),
    ("missing dt", lambda: changed(("simulation", "dt"), DELETE),
     "paper.toml: [simulation] dt: missing required key"),
    ("missing table", lambda: changed(("initial",), DELETE),
     "paper.toml: [initial]: missing required table"),
    ("missing name", lambda: changed(("name",), DELETE), "paper.toml: name: missing required key"),
    ("missing vessel", lambda: changed(("vessel", "preset"), DELETE),
     "paper.toml: [vessel]: give either preset or mass, damping and actuation"),
    ("missing matrix", lambda: changed(("vessel", "damping"), DELETE, matrix_dict()),
     "paper.toml: [vessel] damping: missing required key"),
    ("no initial position", lambda: changed(("initial", "hand_position"), DELETE),
     "paper.toml: [initial] hand_position: missing required key"),
    # wrong types (bool is not a number)
    ("bool number", lambda: changed(("controller", "hand_distance"), True),
     "paper.toml: [controller] hand_distance: expected a number, got boolean true"),
    ("string number", lambda: changed(("simulation", "dt"), "0.01"),
     "paper.toml: [simulation] dt: expected a number, got string '0.01'"),
    ("bool element", lambda: changed(("controller", "kp"), [0.5, False]),
     "paper.toml: [controller] kp[1]: expected a number, got boolean false"),
    ("scalar for vector", lambda: changed(("current", "velocity"), 0.1),
     "paper.toml: [current] velocity: expected an array of 2 numbers, got number 0.1"),
    ("table for vector", lambda: changed(("initial", "velocity"), {"u": 1}),
     "paper.toml: [initial] velocity: expected an array of 3 numbers, got table"),
    ("number for string", lambda: changed(("controller", "mode"), 1),
     "paper.toml: [controller] mode: expected one of 'tracking', 'path_following', 'ilos', got number 1"),
    ("number for name", lambda: changed(("name",), 3), "paper.toml: name: expected a string"),
    ("empty name", lambda: changed(("name",), "  "), "paper.toml: name: must not be empty"),
    ("not a table", lambda: changed(("vessel",), 3),
     "paper.toml: [vessel]: expected a table, got number 3"),
    # wrong shapes
    ("vector too long", lambda: changed(("controller", "kp"), [0.5, 0.5, 0.5]),
     "paper.toml: [controller] kp: expected 2 numbers, got 3"),
    ("vector too short", lambda: changed(("initial", "velocity"), [0, 0]),
     "paper.toml: [initial] velocity: expected 3 numbers, got 2"),
    ("matrix rows", lambda: changed(("vessel", "mass"), [[1, 0, 0], [0, 1, 0]], matrix_dict()),
     "paper.toml: [vessel] mass: expected a 3x3 matrix (3 arrays of 3 numbers), got 2 rows"),
    ("matrix row length", lambda: changed(("vessel", "actuation"), [[1, 0], [0, 1, 2], [0, 1]],
                                          matrix_dict()),
     "paper.toml: [vessel] actuation[1]: expected 2 numbers, got 3"),
    ("matrix element", lambda: changed(("vessel", "mass"), [[1, 0, 0], [0, 1, "x"], [0, 0, 1]],
                                       matrix_dict()),
     "paper.toml: [vessel] mass[1][2]: expected a number, got string 'x'"),
    ("matrix not array", lambda: changed(("vessel", "damping"), 2.0, matrix_dict()),
     "paper.toml: [vessel] damping: expected a 3x3 matrix"),
    # non-finite numbers
    ("nan", lambda: changed(("controller", "hand_distance"), math.nan),
     "paper.toml: [controller] hand_distance: must be finite, got nan"),
    ("inf element", lambda: changed(("current", "velocity"), [0.0, -math.inf]),
     "paper.toml: [current] velocity[1]: must be finite, got -inf"),
    ("huge int", lambda: changed(("initial", "heading_deg"), 10**400),
     "paper.toml: [initial] heading_deg: must be finite"),
    # exclusive alternatives
    ("preset and matrices", lambda: changed(("vessel", "mass"), LAUV_CENTRE["mass"]),
     "paper.toml: [vessel] preset: cannot be combined with mass"),
    ("frame with preset", lambda: changed(("vessel", "frame"), "pivot"),
     "paper.toml: [vessel] frame: applies to explicit matrices only"),
    ("hand_position and position", lambda: changed(("initial", "position"), [0, 0]),
     "paper.toml: [initial] position: cannot be combined with hand_position"),
    # domains
    ("zero dt", lambda: changed(("simulation", "dt"), 0),
     "paper.toml: [simulation] dt: must be > 0"),
    ("negative duration", lambda: changed(("simulation", "duration"), -1.0),
     "paper.toml: [simulation] duration: must be > 0, got -1.0"),
    ("zero hand distance", lambda: changed(("controller", "hand_distance"), 0.0),
     "paper.toml: [controller] hand_distance: must be > 0, got 0.0"),
    ("negative speed", lambda: changed(("trajectory", "speed"), -1),
     "paper.toml: [trajectory] speed: must be > 0, got -1.0"),
    ("zero gain", lambda: changed(("controller", "ki"), [0.007, 0.0]),
     "paper.toml: [controller] ki[1]: must be > 0, got 0.0"),
    ("negative gain", lambda: changed(("controller", "kv"), [-10, 10]),
     "paper.toml: [controller] kv[0]: must be > 0, got -10.0"),
    ("dt above duration", lambda: changed(("simulation", "dt"), 700.0),
     "paper.toml: [simulation] dt: must not exceed duration (700.0 > 600.0)"),
    ("too many steps", lambda: changed(("simulation", "dt"), 600.0 / (MAX_STEPS + 10)),
     "paper.toml: [simulation] duration: duration / dt ="),
    ("record_every zero", lambda: changed(("simulation", "record_every"), 0),
     "paper.toml: [simulation] record_every: must be a whole number >= 1, got 0"),
    ("record_every float", lambda: changed(("simulation", "record_every"), 2.0),
     "paper.toml: [simulation] record_every: expected a whole number >= 1, got number 2.0"),
    ("record_every bool", lambda: changed(("simulation", "record_every"), True),
     "paper.toml: [simulation] record_every: expected a whole number >= 1, got bool"),
    ("too many recorded samples", lambda: changed(
        ("simulation", "dt"), 600.0 / (7 * MAX_STEPS + 70),
        changed(("simulation", "record_every"), 7)),
     "paper.toml: [simulation] record_every: duration / dt / record_every ="),
    # enumerations
    ("bad mode", lambda: changed(("controller", "mode"), "trackin"),
     "paper.toml: [controller] mode: expected one of 'tracking', 'path_following', 'ilos', got 'trackin' "
     "(did you mean 'tracking'?)"),
    ("bad sampling", lambda: changed(("simulation", "sampling"), "zoh"),
     "paper.toml: [simulation] sampling: expected one of 'hold', 'continuous', got 'zoh'"),
    ("bad preset", lambda: changed(("vessel", "preset"), "lauv2"),
     "paper.toml: [vessel] preset: expected one of 'lauv', got 'lauv2' (did you mean 'lauv'?)"),
    ("bad frame", lambda: changed(("vessel", "frame"), "center", matrix_dict()),
     "paper.toml: [vessel] frame: expected one of 'centre', 'pivot', got 'center' "
     "(did you mean 'centre'?)"),
    ("bad kind", lambda: changed(("trajectory", "kind"), "ellipse"),
     "paper.toml: [trajectory] kind: expected one of 'line', 'waypoints', 'circle', 'spline', got 'ellipse'"),
    # not a dict at all, odd keys
    ("top level list", lambda: [1, 2], "paper.toml: expected a table at the top level"),
    ("non-string key", lambda: changed(("controller", 3), 1),  # type: ignore[arg-type]
     "paper.toml: [controller]: key 3: expected a string key"),
]


@pytest.mark.parametrize(("data", "expected"), [(c[1], c[2]) for c in BAD_CASES],
                         ids=[c[0] for c in BAD_CASES])
def test_bad_scenarios_raise_scenario_error(data: Callable[[], Any], expected: str) -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data(), source="paper.toml")
    assert str(info.value).startswith(expected)
    assert "ConfigError" in [cls.__name__ for cls in type(info.value).__mro__]
    assert isinstance(info.value, ValueError)
    assert info.value.source == "paper.toml"


def test_error_attributes_name_table_and_key() -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(changed(("controller", "kp"), [1, 2, 3]), source="s.toml")
    assert (info.value.source, info.value.table, info.value.key) == ("s.toml", "controller", "kp")


def test_invalid_toml_syntax_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[controller\nkp = [1, 2]\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken\.toml: invalid TOML: .*line 2"):
        Scenario.from_toml(path)


def test_toml_errors_come_from_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    text = PAPER_FILE.read_text(encoding="utf-8").replace("kp = [0.5, 0.5]", "kp = [0.5, 0.5, 1]")
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        Scenario.from_toml(path)
    assert str(info.value) == f"{path}: [controller] kp: expected 2 numbers, got 3"


def test_toml_nan_literal_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.toml"
    path.write_text(PAPER_FILE.read_text(encoding="utf-8").replace("dt = 0.01", "dt = nan"),
                    encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"nan\.toml: \[simulation\] dt: must be finite"):
        Scenario.from_toml(path)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"missing\.toml: cannot read"):
        Scenario.from_toml(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match=r": cannot read"):
        Scenario.from_toml(tmp_path)  # a folder
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ScenarioError, match=r"binary\.toml: not UTF-8 text"):
        Scenario.from_toml(binary)


# ------------------------------------------------------------------------------ round trips
def test_paper_round_trip() -> None:
    s = Scenario.paper()
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_toml_str(s.to_toml_str()) == s
    assert Scenario.from_dict(tomllib.loads(s.to_toml_str())) == s


def test_matrix_round_trip_through_a_file(tmp_path: Path) -> None:
    data = matrix_dict()
    data["initial"] = {"position": [1.5, -2.25], "heading_deg": -170.0, "velocity": [1, 0, 0.1]}
    data["name"] = 'quote " backslash \\ tab \t newline \n del \x7f é'
    s = Scenario.from_dict(data)
    path = tmp_path / "m.toml"
    path.write_text(s.to_toml_str(), encoding="utf-8")
    assert Scenario.from_toml(path) == s


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False)
vec2 = st.tuples(finite, finite)
pos2 = st.tuples(positive, positive)
vec3 = st.tuples(finite, finite, finite)

scenarios = st.builds(
    Scenario,
    name=st.text(min_size=1).filter(lambda s: bool(s.strip())),
    vessel=st.one_of(
        st.just(VesselConfig(preset="lauv")),
        st.builds(VesselConfig, mass=st.tuples(vec3, vec3, vec3),
                  damping=st.tuples(vec3, vec3, vec3), actuation=st.tuples(vec2, vec2, vec2),
                  frame=st.sampled_from(["centre", "pivot"])),
    ),
    controller=st.builds(ControllerConfig, mode=st.sampled_from(["tracking", "path_following"]),
                         hand_distance_m=positive, kp=pos2, kv=pos2, ki=pos2),
    trajectory=st.builds(TrajectoryConfig, kind=st.just("line"), start_m=vec2, course_deg=finite,
                         speed_m_s=positive),
    current=st.builds(CurrentConfig, velocity_m_s=vec2),
    initial=st.one_of(
        st.builds(InitialConfig, hand_position_m=vec2, heading_deg=finite, velocity=vec3),
        st.builds(InitialConfig, position_m=vec2, heading_deg=finite, velocity=vec3),
    ),
    simulation=st.builds(
        SimulationConfig,
        dt_s=st.floats(min_value=1e-3, max_value=1.0),  # at most 1e6 steps (< MAX_STEPS)
        duration_s=st.floats(min_value=1.0, max_value=1000.0),
        sampling=st.sampled_from(["hold", "continuous"]),
    ),
)


@settings(max_examples=100, deadline=None)
@given(scenarios)
def test_generated_scenarios_round_trip(s: Scenario) -> None:
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_toml_str(s.to_toml_str()) == s


# ------------------------------------------------------------------------------ hostile input
hostile_leaf = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=10**300),
    st.floats(), st.text(max_size=8), st.binary(max_size=4),
    st.sampled_from(["lauv", "tracking", "path_following", "line", "hold", "continuous",
                     "centre", "pivot"]),
)
hostile_value = st.recursive(
    hostile_leaf,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.tuples(children, children),
        st.dictionaries(st.one_of(st.text(max_size=12), st.integers(), st.sampled_from(
            ["name", "vessel", "preset", "mass", "kp", "dt", "velocity", "position"])),
            children, max_size=4),
    ),
    max_leaves=12,
)
PATHS = [
    (table, key) for table, keys in scenario_module._TABLE_KEYS.items() for key in keys
] + [(table,) for table in scenario_module._TOP_LEVEL]


@st.composite
def mutated_paper(draw: st.DrawFn) -> Any:
    data = paper_dict()
    if draw(st.booleans()):
        data["vessel"] = copy.deepcopy(LAUV_CENTRE)
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        path = draw(st.sampled_from(PATHS))
        value = DELETE if draw(st.integers(0, 5)) == 0 else draw(hostile_value)
        try:
            data = changed(path, value, data)
        except (KeyError, TypeError, AttributeError):
            pass  # the parent is no longer a table; keep what we have
    return data


@settings(max_examples=400, deadline=None)
@given(st.one_of(mutated_paper(), hostile_value))
def test_hostile_dicts_give_a_scenario_or_a_scenario_error(data: Any) -> None:
    try:
        s = Scenario.from_dict(data, source="hostile")
    except ScenarioError as err:
        assert str(err).startswith("hostile: ")
        return
    assert isinstance(s, Scenario)
    assert Scenario.from_toml_str(s.to_toml_str()) == s


# ------------------------------------------------------------------------------ [initial] at build
ENVELOPE = "must be inside the envelope in the initial state"


@pytest.mark.parametrize(("table_key", "value", "where", "part"), [
    ("hand_position", [2e7, 0.0], "[initial] hand_position[0]", "the pivot point's x (m) "),
    ("position", [0.0, -2e7], "[initial] position[1]", "y (m) "),
    ("heading_deg", 1e300, "[initial] heading_deg", "psi (rad) "),
    ("velocity", [0.0, 0.0, 1e4], "[initial] velocity[2]", "r (rad/s) "),
    ("velocity", [2e3, 0.0, 0.0], "[initial] velocity[0]", "u_r (m/s) "),
])
def test_initial_state_outside_the_envelope_is_an_initial_error(
    table_key: str, value: object, where: str, part: str
) -> None:
    """The loader accepts these finite numbers; the native Simulator refuses the state they
    make (|x|, |y| <= 1e7 m, |psi| <= 1e6 rad, |r| <= 1e3 rad/s, |u_r| <= 1e3 m/s). The error
    is reported under [initial] and the key, not under [simulation]."""
    data = changed(("initial", table_key), value)
    if table_key == "position":
        del data["initial"]["hand_position"]
    s = Scenario.from_dict(data, source="env.toml")  # the loader lets it through
    with pytest.raises(ScenarioError) as info:
        s.build()
    message = str(info.value)
    assert message.startswith(f"env.toml: {where}: {part}{ENVELOPE}"), message
    assert "[simulation]" not in message
    assert (info.value.table, info.value.key) == ("initial", where.split()[1].split("[")[0])
    assert isinstance(info.value.__cause__, ConfigError)  # chained to the native error


def test_initial_hand_position_far_away_names_the_pivot_point_it_makes() -> None:
    """h = 1e7 m is inside the envelope, but at heading 0 the pivot point is l = 1 m further
    out: the message says which point it checked, with its value."""
    s = Scenario.from_dict(changed(("initial",), {"hand_position": [-1e7, 0.0],
                                                  "heading_deg": 0.0}))
    with pytest.raises(ScenarioError, match=r"\[initial\] hand_position\[0\]: the pivot "
                                            r"point's x \(m\) .* got -10000001\.0"):
        s.build()


@pytest.mark.parametrize(("field", "value", "where"), [
    ("heading_deg", math.inf, "[initial] heading_deg: must be finite, got inf"),
    ("heading_deg", math.nan, "[initial] heading_deg: must be finite, got nan"),
    ("velocity", (0.0, math.nan, 0.0), "[initial] velocity[1]: must be finite, got nan"),
    ("hand_position_m", (1.0, -math.inf), "[initial] hand_position[1]: must be finite, got -inf"),
])
def test_non_finite_initial_values_that_skip_the_loader_name_their_key(
    field: str, value: object, where: str
) -> None:
    """The loader refuses them (first assert); a Scenario built from the dataclasses skips it,
    and build() used to raise a bare ValueError from cos(inf) or blame the pivot point."""
    key = {"hand_position_m": "hand_position"}.get(field, field)
    raw = value if not isinstance(value, tuple) else list(value)
    with pytest.raises(ScenarioError, match=f"\\[initial\\] {key}"):
        Scenario.from_dict(changed(("initial", key), raw))
    paper = Scenario.paper()
    s = dataclasses.replace(paper, initial=dataclasses.replace(paper.initial, **{field: value}))
    with pytest.raises(ScenarioError) as info:
        s.build()
    assert str(info.value) == f"paper.toml: {where}"
    assert info.value.table == "initial"


def test_pivot_point_that_overflows_names_the_hand_position() -> None:
    """h and l are finite, h - l (cos psi, sin psi) is not."""
    s = Scenario.from_dict(changed(("initial",), {"hand_position": [-1.7e308, 0.0],
                                                  "heading_deg": 0.0}))
    s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, hand_distance_m=1e308))
    with pytest.raises(ScenarioError, match=r"^<dict>: \[initial\] hand_position\[0\]: the "
                                            r"pivot point's x = .* is not finite: -inf$"):
        s.build()


def test_non_finite_current_that_skips_the_loader_is_a_current_error() -> None:
    paper = Scenario.paper()
    s = dataclasses.replace(paper, current=CurrentConfig(velocity_m_s=(0.0, math.nan)))
    with pytest.raises(ScenarioError, match=r"^paper.toml: \[current\] velocity: current y "):
        s.build()


# ------------------------------------------------------------------------------ chunked runs
KEYS = ("t", "x")


# ------------------------------------------------------------------------------ run_recorded
class FakeDivergence(Exception):
    def __init__(self, message: str, partial: dict[str, np.ndarray], step: int, t: float):
        super().__init__(message)
        self.partial, self.step, self.t_s = partial, step, t


class CountingSimulator:
    """Stand-in with the native ``run`` contract: the start sample (on the first call only),
    each step, ``progress`` every 10 steps; Ctrl-C and divergence carry ``partial``."""

    def __init__(self, dt_s: float, diverge_at: int | None = None,
                 interrupt_at: int | None = None) -> None:
        self.dt_s, self.n = dt_s, 0
        self.diverge_at, self.interrupt_at = diverge_at, interrupt_at
        self.record_every: int | None = None

    def _sample(self, steps: range) -> dict[str, np.ndarray]:
        t = np.array([k * self.dt_s for k in steps])
        return {"t": t, "x": np.sin(t)}

    def run(self, duration_s: float, record_every: int = 1,
            progress: Any = None) -> dict[str, np.ndarray]:
        self.record_every = record_every
        first = 0 if self.n == 0 else self.n + 1
        for _ in range(round(duration_s / self.dt_s)):
            if self.diverge_at is not None and self.n + 1 == self.diverge_at:
                raise FakeDivergence("diverged", self._sample(range(first, self.n + 1)),
                                     self.diverge_at, self.diverge_at * self.dt_s)
            if self.interrupt_at is not None and self.n == self.interrupt_at:
                err = KeyboardInterrupt()
                err.partial = self._sample(range(first, self.n + 1))  # type: ignore[attr-defined]
                raise err
            self.n += 1
            if progress is not None and self.n % 10 == 0:
                progress(self.n / round(duration_s / self.dt_s))
        return self._sample(range(first, self.n + 1))


def test_run_recorded_passes_record_every_and_progress() -> None:
    fractions: list[float] = []
    sim = CountingSimulator(0.01)
    outcome = run_recorded(sim, 10.03, record_every=7, progress=fractions.append)
    assert not outcome.interrupted and not outcome.diverged and outcome.error is None
    assert sim.record_every == 7
    np.testing.assert_array_equal(outcome.data["t"], np.arange(1004) * 0.01)
    assert fractions == sorted(fractions) and len(fractions) == 100


def test_ctrl_c_keeps_the_partial_data() -> None:
    outcome = run_recorded(CountingSimulator(1.0, interrupt_at=30), 100.0)
    assert outcome.interrupted and not outcome.diverged
    np.testing.assert_array_equal(outcome.data["t"], np.arange(31.0))
    assert outcome.error == "interrupted by the user at t = 30 s"


def test_ctrl_c_in_progress_propagates_as_an_interrupt() -> None:
    def progress(fraction: float) -> None:
        raise KeyboardInterrupt  # no partial: nothing to keep, and no crash

    outcome = run_recorded(CountingSimulator(1.0), 100.0, progress=progress)
    assert outcome.interrupted and outcome.data == {}
    assert outcome.error == "interrupted by the user at start"


def test_divergence_keeps_partial_data() -> None:
    sim = CountingSimulator(1.0, diverge_at=57)
    outcome = run_recorded(sim, 100.0, divergence_error=FakeDivergence)
    assert outcome.diverged and not outcome.interrupted
    assert outcome.error == "diverged"
    assert (outcome.divergence_step, outcome.divergence_t_s) == (57, 57.0)
    np.testing.assert_array_equal(outcome.data["t"], np.arange(57.0))  # up to the last good one


def test_other_errors_propagate() -> None:
    with pytest.raises(FakeDivergence):
        run_recorded(CountingSimulator(1.0, diverge_at=3), 100.0)


def test_dataclasses_are_frozen() -> None:
    s = Scenario.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "other"  # type: ignore[misc]


# ------------------------------------------------------------------------------ the new tables
WAYPOINTS: dict[str, Any] = {"kind": "waypoints", "points": [[0, 0], [100, 0], [100, 50]],
                             "speed": 1.5}
GAUSS_MARKOV: dict[str, Any] = {"kind": "gauss_markov", "velocity": [-0.05, 0.16],
                                "time_constant_s": 120, "speed_sigma_m_s": 0.02,
                                "direction_sigma_deg": 5}


def with_table(table: str, value: Any, base: dict[str, Any] | None = None) -> dict[str, Any]:
    data = copy.deepcopy(paper_dict() if base is None else base)
    data[table] = copy.deepcopy(value)
    return data


def waypoints(**keys: Any) -> dict[str, Any]:
    table = {**WAYPOINTS, **keys}
    return with_table("trajectory", {k: v for k, v in table.items() if v is not DELETE})


def gauss_markov(**keys: Any) -> dict[str, Any]:
    table = {**GAUSS_MARKOV, **keys}
    return with_table("current", {k: v for k, v in table.items() if v is not DELETE})


NEW_BAD_CASES: list[tuple[str, Callable[[], Any], str, tuple[str | None, str | None]]] = [
    # top level
    ("description not a string", lambda: changed(("description",), 3),
     "s.toml: description: expected a string, got number 3", (None, "description")),
    ("misspelt description", lambda: changed(("descripton",), "x"),
     "s.toml: descripton: unknown top-level key (did you mean 'description'?)",
     (None, "descripton")),
    ("misspelt new table", lambda: with_table("actuator", {}),
     "s.toml: actuator: unknown top-level key (did you mean 'actuators'?)", (None, "actuator")),
    # [trajectory] kind = "waypoints"
    ("misspelt kind", lambda: waypoints(kind="waypoint"),
     "s.toml: [trajectory] kind: expected one of 'line', 'waypoints', 'circle', 'spline', got 'waypoint' (did you "
     "mean 'waypoints'?)", ("trajectory", "kind")),
    ("kind not a string", lambda: waypoints(kind=[1]),
     "s.toml: [trajectory] kind: expected one of 'line', 'waypoints', 'circle', 'spline', got array of 1",
     ("trajectory", "kind")),
    ("misspelt points", lambda: waypoints(points=DELETE, pionts=[[0, 0], [1, 0]]),
     "s.toml: [trajectory] pionts: unknown key (did you mean 'points'?)",
     ("trajectory", "pionts")),
    ("a key of the other kind", lambda: waypoints(course_deg=3.0),
     "s.toml: [trajectory] course_deg: unknown key for kind = 'waypoints' (a key of kind = "
     "'line'", ("trajectory", "course_deg")),
    ("missing points", lambda: waypoints(points=DELETE),
     "s.toml: [trajectory] points: missing required key", ("trajectory", "points")),
    ("one point", lambda: waypoints(points=[[0, 0]]),
     "s.toml: [trajectory] points: expected at least 2 points, got 1", ("trajectory", "points")),
    ("point of 3", lambda: waypoints(points=[[0, 0], [1, 2, 3]]),
     "s.toml: [trajectory] points[1]: expected 2 numbers, got 3", ("trajectory", "points")),
    ("points not arrays", lambda: waypoints(points=[1, 2]),
     "s.toml: [trajectory] points[0]: expected an array of 2 numbers, got number 1",
     ("trajectory", "points")),
    ("point not finite", lambda: waypoints(points=[[0, 0], [math.inf, 0]]),
     "s.toml: [trajectory] points[1][0]: must be finite, got inf", ("trajectory", "points")),
    ("repeated point", lambda: waypoints(points=[[0, 0], [5, 5], [5, 5]]),
     "s.toml: [trajectory] points[2]: equals points[1] (consecutive points must be distinct)",
     ("trajectory", "points")),
    ("speed and speeds", lambda: waypoints(speeds=[1, 2]),
     "s.toml: [trajectory] speeds: cannot be combined with speed", ("trajectory", "speeds")),
    ("neither speed nor speeds", lambda: waypoints(speed=DELETE),
     "s.toml: [trajectory] speed: missing required key (or give speeds, one per leg)",
     ("trajectory", "speed")),
    ("speeds per leg", lambda: waypoints(speed=DELETE, speeds=[1, 2, 3]),
     "s.toml: [trajectory] speeds: expected 2 speeds (one per leg of the 3 points), got 3",
     ("trajectory", "speeds")),
    ("zero leg speed", lambda: waypoints(speed=DELETE, speeds=[1, 0]),
     "s.toml: [trajectory] speeds[1]: must be > 0, got 0.0", ("trajectory", "speeds")),
    ("bool speed", lambda: waypoints(speed=True),
     "s.toml: [trajectory] speed: expected a number, got boolean true", ("trajectory", "speed")),
    ("negative switch distance", lambda: waypoints(switch_distance=-1),
     "s.toml: [trajectory] switch_distance: must be >= 0, got -1.0",
     ("trajectory", "switch_distance")),
    ("t0 a string", lambda: waypoints(t0="0"),
     "s.toml: [trajectory] t0: expected a number, got string '0'", ("trajectory", "t0")),
    # [current]
    ("misspelt current kind", lambda: gauss_markov(kind="gauss-markov"),
     "s.toml: [current] kind: expected one of 'constant', 'gauss_markov', got 'gauss-markov' "
     "(did you mean 'gauss_markov'?)", ("current", "kind")),
    ("misspelt time constant", lambda: gauss_markov(time_constant_s=DELETE, time_constant=1),
     "s.toml: [current] time_constant: unknown key (did you mean 'time_constant_s'?)",
     ("current", "time_constant")),
    ("gauss-markov key in a constant current",
     lambda: changed(("current", "time_constant_s"), 1.0),
     "s.toml: [current] time_constant_s: unknown key for kind = 'constant' (a key of kind = "
     "'gauss_markov'", ("current", "time_constant_s")),
    ("missing time constant", lambda: gauss_markov(time_constant_s=DELETE),
     "s.toml: [current] time_constant_s: missing required key", ("current", "time_constant_s")),
    ("zero time constant", lambda: gauss_markov(time_constant_s=0),
     "s.toml: [current] time_constant_s: must be > 0, got 0.0", ("current", "time_constant_s")),
    ("negative speed sigma", lambda: gauss_markov(speed_sigma_m_s=-0.1),
     "s.toml: [current] speed_sigma_m_s: must be >= 0, got -0.1", ("current", "speed_sigma_m_s")),
    ("nan direction sigma", lambda: gauss_markov(direction_sigma_deg=math.nan),
     "s.toml: [current] direction_sigma_deg: must be finite, got nan",
     ("current", "direction_sigma_deg")),
    ("float seed", lambda: gauss_markov(seed=1.0),
     "s.toml: [current] seed: expected a whole number >= 0, got number 1.0", ("current", "seed")),
    ("negative seed", lambda: gauss_markov(seed=-1),
     "s.toml: [current] seed: must be a whole number >= 0, got -1", ("current", "seed")),
    ("bool seed", lambda: gauss_markov(seed=False),
     "s.toml: [current] seed: expected a whole number >= 0, got boolean false",
     ("current", "seed")),
    ("current not a table", lambda: with_table("current", [0.1, 0.2]),
     "s.toml: [current]: expected a table, got array of 2", ("current", None)),
    # [actuators]
    ("misspelt thrust", lambda: with_table("actuators", {"thrst": [0, 10]}),
     "s.toml: [actuators] thrst: unknown key (did you mean 'thrust'?)", ("actuators", "thrst")),
    ("misspelt rudder", lambda: with_table("actuators", {"rudder": [-30, 30]}),
     "s.toml: [actuators] rudder: unknown key (did you mean 'rudder_deg'?)",
     ("actuators", "rudder")),
    ("thrust min above max", lambda: with_table("actuators", {"thrust": [10, 0]}),
     "s.toml: [actuators] thrust: expected [min, max] with min < max, got [10.0, 0.0]",
     ("actuators", "thrust")),
    ("rudder min equal max", lambda: with_table("actuators", {"rudder_deg": [5, 5]}),
     "s.toml: [actuators] rudder_deg: expected [min, max] with min < max",
     ("actuators", "rudder_deg")),
    ("thrust of 3", lambda: with_table("actuators", {"thrust": [0, 1, 2]}),
     "s.toml: [actuators] thrust: expected 2 numbers, got 3", ("actuators", "thrust")),
    ("thrust a number", lambda: with_table("actuators", {"thrust": 10}),
     "s.toml: [actuators] thrust: expected an array of 2 numbers, got number 10",
     ("actuators", "thrust")),
    ("anti_windup a number", lambda: with_table("actuators", {"anti_windup": 1}),
     "s.toml: [actuators] anti_windup: expected a boolean (true or false), got number 1",
     ("actuators", "anti_windup")),
    ("anti_windup a string", lambda: with_table("actuators", {"anti_windup": "true"}),
     "s.toml: [actuators] anti_windup: expected a boolean (true or false), got string 'true'",
     ("actuators", "anti_windup")),
    # [plant]
    ("misspelt plant key", lambda: with_table("plant", {"mass_scal": 1.1}),
     "s.toml: [plant] mass_scal: unknown key (did you mean 'mass_scale'?)",
     ("plant", "mass_scal")),
    ("positive quadratic damping", lambda: with_table("plant", {"quadratic_damping": [-1, 2, 0]}),
     "s.toml: [plant] quadratic_damping[1]: must be <= 0, got 2.0",
     ("plant", "quadratic_damping")),
    ("quadratic damping of 2", lambda: with_table("plant", {"quadratic_damping": [-1, -2]}),
     "s.toml: [plant] quadratic_damping: expected 3 numbers, got 2",
     ("plant", "quadratic_damping")),
    ("zero mass scale", lambda: with_table("plant", {"mass_scale": 0}),
     "s.toml: [plant] mass_scale: must be > 0, got 0.0", ("plant", "mass_scale")),
    ("inf damping scale", lambda: with_table("plant", {"damping_scale": math.inf}),
     "s.toml: [plant] damping_scale: must be finite, got inf", ("plant", "damping_scale")),
    ("bad rudder lift", lambda: with_table("plant", {"rudder_lift": "speed_squard"}),
     "s.toml: [plant] rudder_lift: expected one of 'constant', 'speed_squared', got "
     "'speed_squard' (did you mean 'speed_squared'?)", ("plant", "rudder_lift")),
    ("plant not a table", lambda: with_table("plant", "model"),
     "s.toml: [plant]: expected a table, got string 'model'", ("plant", None)),
    # [noise]
    ("misspelt noise key", lambda: with_table("noise", {"position": 0.5}),
     "s.toml: [noise] position: unknown key (did you mean 'position_m'?)", ("noise", "position")),
    ("negative position noise", lambda: with_table("noise", {"position_m": -0.5}),
     "s.toml: [noise] position_m: must be >= 0, got -0.5", ("noise", "position_m")),
    ("bool heading noise", lambda: with_table("noise", {"heading_deg": True}),
     "s.toml: [noise] heading_deg: expected a number, got boolean true", ("noise", "heading_deg")),
    ("nan speed noise", lambda: with_table("noise", {"speed_m_s": math.nan}),
     "s.toml: [noise] speed_m_s: must be finite, got nan", ("noise", "speed_m_s")),
    ("string yaw rate noise", lambda: with_table("noise", {"yaw_rate_deg_s": "1"}),
     "s.toml: [noise] yaw_rate_deg_s: expected a number, got string '1'",
     ("noise", "yaw_rate_deg_s")),
    ("float noise seed", lambda: with_table("noise", {"seed": 2.5}),
     "s.toml: [noise] seed: expected a whole number >= 0, got number 2.5", ("noise", "seed")),
    ("seed beyond 64 bits", lambda: with_table("noise", {"seed": 2**64}),
     "s.toml: [noise] seed: must be a whole number <= 18446744073709551615", ("noise", "seed")),
]


@pytest.mark.parametrize(("data", "expected", "where"), [c[1:] for c in NEW_BAD_CASES],
                         ids=[c[0] for c in NEW_BAD_CASES])
def test_new_keys_are_refused_by_name(data: Callable[[], Any], expected: str,
                                      where: tuple[str | None, str | None]) -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data(), source="s.toml")
    assert str(info.value).startswith(expected), str(info.value)
    assert (info.value.source, info.value.table, info.value.key) == ("s.toml", *where)


def test_every_key_of_the_schema_is_refused_when_misspelt() -> None:
    """Every key of every table (and of every kind), with a letter dropped, is an unknown key
    that names the key meant."""
    bases = {"trajectory": {"line": paper_dict(), "waypoints": waypoints(),
                            "circle": with_table("trajectory", {
                                "kind": "circle", "centre": [0, 0], "radius": 30, "speed": 1}),
                            "spline": with_table("trajectory", {
                                "kind": "spline", "points": [[0, 0], [10, 0]], "speed": 1})},
             "current": {"constant": paper_dict(), "gauss_markov": gauss_markov()}}
    for table, kinds in scenario_module._schema.TABLES.items():
        for kind, model in kinds.items():
            base = bases.get(table, {}).get(kind, paper_dict())
            for key in model.model_fields:
                if key == "kind" or len(key) < 4:  # 'kp' -> 'k' is too far from anything
                    continue
                misspelt = key[:-2] + key[-1]
                data = copy.deepcopy(base)
                data.setdefault(table, {})[misspelt] = 1
                with pytest.raises(ScenarioError) as info:
                    Scenario.from_dict(data, source="s.toml")
                assert str(info.value).startswith(f"s.toml: [{table}] {misspelt}: unknown key"), \
                    str(info.value)
                assert key in str(info.value)


def test_defaults_of_the_new_tables() -> None:
    s = Scenario.paper()
    assert s.description.startswith("The case study of the paper's Sec. VII")
    assert s.actuators == scenario_module.ActuatorsConfig(None, None, True)
    assert not s.actuators.limited and s.actuators.rudder_rad is None
    assert s.plant == scenario_module.PlantConfig((0.0, 0.0, 0.0), 1.0, 1.0, "constant")
    assert s.noise == scenario_module.NoiseConfig(0.0, 0.0, 0.0, 0.0, 0)
    assert not s.noise.active
    assert s.current.kind == "constant" and s.trajectory.kind == "line"
    # an empty table is its defaults
    data = with_table("actuators", {}, with_table("plant", {}, with_table("noise", {})))
    assert Scenario.from_dict(data, source="paper.toml") == s
    # [current] without kind is constant
    data = with_table("current", {"velocity": [1, 2]})
    assert Scenario.from_dict(data).current == CurrentConfig(velocity_m_s=(1.0, 2.0))
    assert Scenario.from_dict(with_table("current", {"kind": "constant"})).current == \
        CurrentConfig()


def test_waypoints_are_kept_in_si_with_one_speed_per_leg() -> None:
    s = Scenario.from_dict(waypoints())
    t = s.trajectory
    assert isinstance(t, scenario_module.WaypointsConfig)
    assert t.kind == "waypoints"
    assert t.points_m == ((0.0, 0.0), (100.0, 0.0), (100.0, 50.0))
    assert t.speeds_m_s == (1.5, 1.5)
    assert (t.switch_distance_m, t.t0_s) == (0.0, 0.0)
    t = Scenario.from_dict(waypoints(speed=DELETE, speeds=[1, 2], switch_distance=3, t0=-5))\
        .trajectory
    assert isinstance(t, scenario_module.WaypointsConfig)
    assert (t.speeds_m_s, t.switch_distance_m, t.t0_s) == ((1.0, 2.0), 3.0, -5.0)


def test_gauss_markov_current_actuators_plant_noise_values() -> None:
    data = gauss_markov(seed=7)
    data["actuators"] = {"thrust": [-5, 20], "rudder_deg": [-30, 30], "anti_windup": False}
    data["plant"] = {"quadratic_damping": [-1.5, -20, -0.5], "mass_scale": 1.1,
                     "damping_scale": 0.9, "rudder_lift": "speed_squared"}
    data["noise"] = {"position_m": 0.5, "heading_deg": 1, "speed_m_s": 0.01,
                     "yaw_rate_deg_s": 0.2, "seed": 3}
    s = Scenario.from_dict(data)
    c = s.current
    assert isinstance(c, scenario_module.GaussMarkovCurrentConfig)
    assert (c.kind, c.velocity_m_s, c.time_constant_s, c.speed_sigma_m_s, c.seed) == \
        ("gauss_markov", (-0.05, 0.16), 120.0, 0.02, 7)
    assert c.direction_sigma_rad == pytest.approx(math.radians(5))
    assert s.actuators.thrust_n == (-5.0, 20.0) and s.actuators.anti_windup is False
    assert s.actuators.rudder_rad == pytest.approx((-math.radians(30), math.radians(30)))
    assert s.plant.quadratic_damping == (-1.5, -20.0, -0.5)
    assert (s.plant.mass_scale, s.plant.damping_scale, s.plant.rudder_lift) == \
        (1.1, 0.9, "speed_squared")
    assert s.noise.position_m == 0.5 and s.noise.seed == 3
    assert s.noise.yaw_rate_rad_s == pytest.approx(math.radians(0.2))
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_toml_str(s.to_toml_str()) == s


def short(data: dict[str, Any], duration: float = 60.0) -> dict[str, Any]:
    data = copy.deepcopy(data)
    data["simulation"]["duration"] = duration
    return data


def test_the_new_tables_reach_the_simulator() -> None:
    """Each new table changes what the native simulator does, as the table says: the recorded
    columns show it (computed again here from the table's values)."""
    base = Scenario.from_dict(short(paper_dict())).run()
    # [actuators]: the applied inputs are the commands clamped to the limits.
    limited = Scenario.from_dict(short(with_table("actuators", {"thrust": [0, 10],
                                                               "rudder_deg": [-25, 25]}))).run()
    np.testing.assert_array_equal(limited["thrust"], np.clip(limited["thrust_cmd"], 0, 10))
    rudder = math.radians(25)
    np.testing.assert_array_equal(limited["rudder"], np.clip(limited["rudder_cmd"], -rudder, rudder))
    assert (limited["thrust_cmd"] < 0).any()
    # [current] gauss_markov: the true current drifts about the mean, the same for the seed.
    drifting = Scenario.from_dict(short(gauss_markov())).run()
    again = Scenario.from_dict(short(gauss_markov())).run()
    np.testing.assert_array_equal(drifting["current_x"], again["current_x"])
    assert np.ptp(drifting["current_x"]) > 0
    np.testing.assert_array_equal(base["current_x"], np.full(len(base), base["current_x"][0]))
    # [plant]: a heavier plant than the model moves differently.
    heavier = Scenario.from_dict(short(with_table("plant", {"mass_scale": 1.2}))).run()
    assert not np.array_equal(heavier["x"], base["x"])
    # [noise]: the controller sees noise, so its commands differ from the exact run's.
    noisy = Scenario.from_dict(short(with_table("noise", {"heading_deg": 0.5, "seed": 3}))).run()
    assert not np.array_equal(noisy["thrust_cmd"], base["thrust_cmd"])
    # [trajectory] waypoints: the legs are flown in order.
    wp = Scenario.from_dict(waypoints())
    flown = wp.run()
    assert (np.diff(flown["leg"]) >= 0).all() and flown["leg"][-1] > 0
    # Judged against the last leg's steady state (course 90 deg here), it has converged.
    assert flown.converged is True, flown.summary["convergence"]
    assert flown.summary["predicted_heading_deg"] == pytest.approx(
        90.0 + flown.summary["crab_angle_deg"], abs=1e-9)


def test_defaults_of_the_new_tables_build_as_before() -> None:
    """An [actuators] without limits (anti_windup alone), an empty [plant] and a [noise] with a
    seed but no noise change nothing native: the run is the one without these tables, every
    recorded column bit for bit. (The comparison sees a change: 1 cm of noise is one.)"""
    base = paper_dict()
    base["simulation"]["duration"] = 30.0
    data = with_table("actuators", {"anti_windup": False},
                      with_table("noise", {"seed": 5}, with_table("plant", {}, base)))
    before, after = Scenario.from_dict(base).run(), Scenario.from_dict(data).run()

    def same(a: Result, b: Result) -> bool:
        return list(a.keys()) == list(b.keys()) and all(
            np.array_equal(a[k], b[k], equal_nan=True) for k in a.keys())

    assert len(before) == 3001 and same(before, after)
    noisy = with_table("noise", {"seed": 5, "position_m": 0.01}, base)
    assert not same(before, Scenario.from_dict(noisy).run())


# ------------------------------------------------------------------------------ JSON Schema
SCHEMA_FILE = Path(scenario_module.__file__).parent / "scenario.schema.json"
SHIPPED = sorted((Path(scenario_module.__file__).parent / "scenarios").glob("*.toml"))


def test_shipped_schema_is_the_generated_one() -> None:
    """Regenerate with: python -c "from handpos import scenario as s;
    open('python/handpos/scenario.schema.json', 'w').write(s.json_schema_text())" """
    assert SCHEMA_FILE.read_text(encoding="utf-8") == scenario_module.json_schema_text()
    assert json.loads(SCHEMA_FILE.read_text(encoding="utf-8")) == scenario_module.json_schema()


def test_schema_documents_every_key() -> None:
    schema = scenario_module.json_schema()
    models = [schema, *schema["$defs"].values()]
    for model in models:
        assert model.get("description"), model.get("title")
        for key, prop in model["properties"].items():
            if "$ref" in prop:  # a table: described by its model (pydantic drops the copy)
                prop = schema["$defs"][prop["$ref"].split("/")[-1]]
            assert prop.get("description"), f"{model.get('title')}.{key}"
    tables = set(schema["properties"]) - {"name", "description"}
    assert tables == set(scenario_module._TABLE_KEYS)
    assert schema["additionalProperties"] is False
    assert schema["properties"]["trajectory"]["oneOf"]


def test_schema_validates_the_shipped_scenarios() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = scenario_module.json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    assert SHIPPED
    for path in SHIPPED:
        errors = list(validator.iter_errors(tomllib.loads(path.read_text(encoding="utf-8"))))
        assert not errors, (path, errors)
    full = gauss_markov()
    full["trajectory"] = waypoints()["trajectory"]
    full["actuators"] = {"thrust": [-5, 20], "rudder_deg": [-30, 30]}
    full["plant"] = {"quadratic_damping": [-1.5, -20, -0.5]}
    full["noise"] = {"position_m": 0.5, "seed": 3}
    assert not list(validator.iter_errors(full))
    Scenario.from_dict(full)  # both accept it


@pytest.mark.parametrize("data", [
    lambda: changed(("controller", "kpp"), [1, 1]),
    lambda: changed(("simulation", "record_every"), 0),
    lambda: changed(("trajectory", "speed"), -1),
    lambda: changed(("trajectory", "kind"), "ellipse"),
    lambda: changed(("vessel", "frame"), "pivot"),
    lambda: changed(("initial", "position"), [0, 0]),
    lambda: waypoints(speeds=[1, 1]),
    lambda: waypoints(points=[[0, 0]]),
    lambda: gauss_markov(time_constant_s=DELETE),
    lambda: changed(("current", "seed"), 1),
    lambda: with_table("plant", {"quadratic_damping": [1, 0, 0]}),
    lambda: with_table("noise", {"seed": -1}),
    lambda: with_table("actuators", {"anti_windup": 1}),
    lambda: changed(("name",), ""),
])
def test_schema_and_loader_both_refuse(data: Callable[[], Any]) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    value = data()
    assert list(jsonschema.Draft202012Validator(scenario_module.json_schema()).iter_errors(value))
    with pytest.raises(ScenarioError):
        Scenario.from_dict(value)


# ------------------------------------------------------------------------------ by name
def test_shipped_scenarios_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shipped = scenario_module.shipped_scenarios()
    assert "paper" in shipped and shipped["paper"] == Scenario.paper().description
    assert Scenario.shipped("paper") == Scenario.paper() == Scenario.from_name("paper")
    assert Scenario.shipped("paper").source == "paper.toml"
    assert Scenario.shipped("paper", record_every=10).simulation.record_every == 10
    with pytest.raises(ScenarioError, match=r"^nope: not a shipped scenario \(shipped: .*paper"):
        Scenario.shipped("nope")
    with pytest.raises(ScenarioError, match=r"^nope: neither a scenario file nor a shipped "
                                            r"scenario \(shipped: .*paper"):
        Scenario.from_name("nope")
    with pytest.raises(ScenarioError, match=r"missing\.toml: cannot read"):
        Scenario.from_name(tmp_path / "missing.toml")
    # a file wins over a shipped name
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text(
        Scenario.paper().to_toml_str().replace('"paper-case-study"', '"local"'), encoding="utf-8")
    assert Scenario.from_name("paper").name == "local"


@settings(max_examples=60, deadline=None)
@given(st.builds(
    Scenario,
    name=st.just("new"),
    vessel=st.just(VesselConfig(preset="lauv")),
    controller=st.just(Scenario.paper().controller),
    trajectory=st.one_of(
        st.builds(TrajectoryConfig, start_m=vec2, course_deg=finite, speed_m_s=positive),
        st.builds(scenario_module.WaypointsConfig,
                  points_m=st.lists(vec2, min_size=2, max_size=5, unique=True).map(tuple),
                  speeds_m_s=st.just(()),
                  switch_distance_m=st.floats(0, 1e3), t0_s=finite),
    ),
    current=st.one_of(
        st.builds(CurrentConfig, velocity_m_s=vec2),
        st.builds(scenario_module.GaussMarkovCurrentConfig, velocity_m_s=vec2,
                  time_constant_s=positive, speed_sigma_m_s=st.floats(0, 10),
                  direction_sigma_deg=st.floats(0, 360), seed=st.integers(0, 2**64 - 1)),
    ),
    initial=st.just(Scenario.paper().initial),
    simulation=st.just(Scenario.paper().simulation),
    actuators=st.builds(scenario_module.ActuatorsConfig,
                        thrust_n=st.one_of(st.none(), st.just((-1.0, 25.0))),
                        rudder_deg=st.one_of(st.none(), st.tuples(st.floats(-90, -1),
                                                                  st.floats(1, 90))),
                        anti_windup=st.booleans()),
    plant=st.builds(scenario_module.PlantConfig,
                    quadratic_damping=st.tuples(*[st.floats(-1e3, 0)] * 3),
                    mass_scale=positive, damping_scale=positive,
                    rudder_lift=st.sampled_from(["constant", "speed_squared"])),
    noise=st.builds(scenario_module.NoiseConfig, position_m=st.floats(0, 10),
                    heading_deg=st.floats(0, 10), speed_m_s=st.floats(0, 1),
                    yaw_rate_deg_s=st.floats(0, 10), seed=st.integers(0, 2**64 - 1)),
    description=st.text(max_size=20),
), st.data())
def test_generated_scenarios_with_the_new_tables_round_trip(s: Scenario, data: st.DataObject
                                                           ) -> None:
    if isinstance(s.trajectory, scenario_module.WaypointsConfig):  # one speed per leg
        legs = len(s.trajectory.points_m) - 1
        points = s.trajectory.points_m
        if any(points[i] == points[i - 1] for i in range(1, len(points))):
            return  # unique=True compares lists of floats; 0.0 == -0.0
        speeds = data.draw(st.lists(positive, min_size=legs, max_size=legs).map(tuple))
        s = dataclasses.replace(s, trajectory=dataclasses.replace(s.trajectory,
                                                                  speeds_m_s=speeds))
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_toml_str(s.to_toml_str()) == s
