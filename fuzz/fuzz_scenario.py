"""Fuzz the scenario parser: bytes -> TOML text -> ``Scenario.from_toml_str`` -> ``build``.

The only accepted outcomes are a Scenario or a ``ScenarioError`` naming the source. A Scenario
must then write itself back to an equal Scenario (``to_toml_str``), and build into native
objects, or fail with a ScenarioError that names the table the native side refused. Any other
exception, and a violated expectation (AssertionError), is a finding.

Longer runs with atheris (``pip install atheris``; libFuzzer options after the script)::

    mkdir -p fuzz/corpus fuzz/artifacts   # both git-ignored
    .venv/bin/python fuzz/fuzz_scenario.py fuzz/corpus -max_total_time=600 -artifact_prefix=fuzz/artifacts/

Without atheris, ``tests/python/test_fuzz_scenario.py`` runs :func:`check_one` over inputs
made by :func:`mutate`, a deterministic TOML-aware mutator that atheris also uses (half of its
mutations; the other half are libFuzzer's own byte-level ones).
"""

from __future__ import annotations

import random
import sys
from collections.abc import Callable

SOURCE = "fuzz.toml"
# build() names these; the last three, and kinds of trajectory and current, are refused by
# name until the native side takes them.
NATIVE_TABLES = ("vessel", "trajectory", "controller", "current", "initial", "simulation",
                 "actuators", "plant", "noise", "navigation")

# Set by main() under atheris, so that the parser is instrumented before it is imported.
_scenario_module = None


def _scenario() -> object:
    global _scenario_module
    if _scenario_module is None:
        from handpos import scenario as module

        _scenario_module = module
    return _scenario_module


def check_one(data: bytes) -> bool:
    """Feed one input; True if it loaded as a Scenario, False for a ScenarioError. Raises
    AssertionError (or whatever escaped) for a finding."""
    module = _scenario()
    scenario_type, error_type = module.Scenario, module.ScenarioError  # type: ignore[attr-defined]
    text = data.decode("utf-8", errors="replace")
    try:
        scenario = scenario_type.from_toml_str(text, source=SOURCE)
    except error_type as err:
        message = str(err)
        if not message.startswith(f"{SOURCE}: "):
            raise AssertionError(f"ScenarioError without its source: {message!r}") from err
        return False
    again = scenario_type.from_toml_str(scenario.to_toml_str(), source=SOURCE)
    if again != scenario:
        raise AssertionError(f"round trip changed the scenario:\n{scenario}\n{again}")
    try:
        scenario.build()
        report = scenario.check()
    except error_type as err:
        # "[table]: ..." or, where the native error concerns one key, "[table] key[i]: ...".
        where = f"[{err.table}]" + (f" {err.key}" if err.key else "")
        if err.table not in NATIVE_TABLES or not str(err).startswith(f"{SOURCE}: {where}"):
            raise AssertionError(f"native error not named by its table: {err!r}") from err
        return True
    # Theorem 1's 12 conditions (or ILOS's, and ILOS has no outer-loop model), the 2 of the
    # sampled outer loop with hold sampling, the whole loop's 1, the pre-flight's 2, and one
    # steady-input condition per limited actuator.
    ilos = scenario.controller.mode == "ilos"
    continuous = len([c for c in report["conditions"] if not str(c["name"]).startswith(
        ("sampled", "preflight", "steady_"))]) if ilos else 12
    limits = scenario.actuators
    expected = (continuous + (2 if scenario.simulation.sampling == "hold" and not ilos else 0) + 1 + 2
                + (limits.thrust_n is not None) + (limits.rudder_deg is not None))
    if len(report["conditions"]) != expected:
        raise AssertionError(f"condition report of {len(report['conditions'])} conditions")
    return True


# ------------------------------------------------------------------------------ inputs
def seeds() -> list[str]:
    """Valid scenarios to start from: the paper's, with matrices, path following."""
    paper = _scenario().Scenario.paper()  # type: ignore[attr-defined]
    data = paper.to_dict()
    matrices = {
        "mass": [[19.0, 0.0, 0.0], [0.0, 34.0, 0.0], [0.0, 0.0, 2.1]],
        "damping": [[2.4, 0.0, 0.0], [0.0, 23.0, -11.5], [0.0, 3.1, 9.7]],
        "actuation": [[1.0, 0.0], [0.0, 19.2], [0.0, -7.68]],
        "frame": "centre",
    }
    with_matrices = {**data, "vessel": matrices}
    following = {**data, "controller": {**data["controller"], "mode": "path_following"},
                 "initial": {"position": [3.0, -4.0], "heading_deg": -170.0,
                             "velocity": [1.0, 0.0, 0.1]},
                 "simulation": {**data["simulation"], "sampling": "continuous"}}
    missions = {**data, "trajectory": {"kind": "waypoints", "points": [[0.0, 0.0], [50.0, 0.0],
                                                                     [50.0, 30.0]],
                                       "speeds": [1.0, 0.8], "switch_distance": 2.0},
                "current": {"kind": "gauss_markov", "velocity": [0.1, 0.0],
                            "time_constant_s": 60.0, "speed_sigma_m_s": 0.01,
                            "direction_sigma_deg": 3.0, "seed": 1},
                "actuators": {"thrust": [-5.0, 20.0], "rudder_deg": [-30.0, 30.0]},
                "plant": {"quadratic_damping": [-1.0, -10.0, -0.5], "mass_scale": 1.1},
                "noise": {"position_m": 0.1, "heading_deg": 0.5, "seed": 2}}
    scenario_type = _scenario().Scenario  # type: ignore[attr-defined]
    return [paper.to_toml_str()] + [
        scenario_type.from_dict(d).to_toml_str() for d in (with_matrices, following, missions)
    ]


VALUES = [
    "nan", "inf", "-inf", "+inf", "0", "-0.0", "-1", "1e309", "1e-320", "5e-324", "1e300",
    "-1e300", "99999999999999999999999999", "0x10", "1_000", "true", "false", '"x"', "''",
    '"lauv"', '"tracking"', '"path_following"', '"pivot"', '"centre"', '"continuous"',
    '"hold"', '"line"', '"waypoints"', '"constant"', '"gauss_markov"', '"speed_squared"', "[]", "[1]", "[1, 2]", "[1, 2, 3]", "[[1, 2], [3]]", "[nan, 1]",
    "[1e308, 1e308]", "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "[[1, 0], [0, 1], [0, -1]]", "{}",
    "{ a = 1 }", "1979-05-27", "07:32:00", '"\\u0000"', "[true, false]", '"é\\t"',
]
KEYS = [
    "name", "preset", "mass", "damping", "actuation", "frame", "mode", "hand_distance", "kp",
    "kv", "ki", "kind", "start", "course_deg", "speed", "velocity", "hand_position",
    "position", "heading_deg", "dt", "duration", "sampling", "kpp", "Dt", "velocity2", "",
    "description", "points", "speeds", "switch_distance", "t0", "thrust", "rudder_deg",
    "anti_windup", "quadratic_damping", "mass_scale", "damping_scale", "rudder_lift",
    "time_constant_s", "speed_sigma_m_s", "direction_sigma_deg", "seed", "position_m",
    "speed_m_s", "yaw_rate_deg_s", "record_every",
]


def _vec(rng: random.Random, n: int, low: float, high: float) -> str:
    return "[" + ", ".join(repr(rng.uniform(low, high)) for _ in range(n)) + "]"


def _matrix(rng: random.Random, rows: list[list[float]]) -> str:
    """``rows`` with each entry scaled by a factor in (0.2, 5) or, rarely, set to 0 or moved."""
    def entry(x: float) -> float:
        r = rng.random()
        return 0.0 if r < 0.05 else x + 1.0 if r < 0.1 else x * rng.uniform(0.2, 5.0)
    return "[" + ", ".join("[" + ", ".join(repr(entry(x)) for x in row) + "]" for row in rows) + "]"


# Values inside (or at the edge of) each key's domain: they keep a scenario loadable and vary
# what build() and check() get.
VALID: dict[str, Callable[[random.Random], str]] = {
    "mode": lambda r: r.choice(['"tracking"', '"path_following"']),
    "sampling": lambda r: r.choice(['"hold"', '"continuous"']),
    "frame": lambda r: r.choice(['"centre"', '"pivot"']),
    "hand_distance": lambda r: repr(r.choice([r.uniform(0.01, 50.0), 1e-6, 1e6])),
    "kp": lambda r: _vec(r, 2, 1e-3, 100.0),
    "kv": lambda r: _vec(r, 2, 1e-3, 100.0),
    "ki": lambda r: _vec(r, 2, 1e-5, 10.0),
    "start": lambda r: _vec(r, 2, -1e3, 1e3),
    "course_deg": lambda r: repr(r.uniform(-720.0, 720.0)),
    "speed": lambda r: repr(r.uniform(1e-3, 20.0)),
    "velocity": lambda r: _vec(r, r.choice([2, 3]), -3.0, 3.0),
    "hand_position": lambda r: _vec(r, 2, -1e3, 1e3),
    "position": lambda r: _vec(r, 2, -1e3, 1e3),
    "heading_deg": lambda r: repr(r.uniform(-360.0, 360.0)),
    "dt": lambda r: repr(r.uniform(1e-4, 1.0)),
    "duration": lambda r: repr(r.uniform(1e-3, 1e3)),
    "name": lambda r: r.choice(['"a"', '"run 2"', '"\\u00e9\\u0007"', "'''multi\nline'''"]),
    "mass": lambda r: _matrix(r, [[19.0, 0.0, 0.0], [0.0, 34.0, 0.0], [0.0, 0.0, 2.1]]),
    "damping": lambda r: _matrix(r, [[2.4, 0.0, 0.0], [0.0, 23.0, -11.5], [0.0, 3.1, 9.7]]),
    "actuation": lambda r: _matrix(r, [[1.0, 0.0], [0.0, 19.2], [0.0, -7.68]]),
}
HEADERS = ["[vessel]", "[controller]", "[trajectory]", "[current]", "[initial]",
           "[simulation]", "[actuators]", "[plant]", "[noise]", "[extra]", "[[simulation]]", "[vessel.mass]", "[]"]


def _mutate_text(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    assignments = [i for i, line in enumerate(lines) if " = " in line]
    op = rng.randrange(16)
    valid = [i for i in assignments if lines[i].split(" = ", 1)[0] in VALID]
    if op >= 10 and valid:  # a value from the key's domain
        i = rng.choice(valid)
        key = lines[i].split(" = ", 1)[0]
        lines[i] = f"{key} = {VALID[key](rng)}"
        return "\n".join(lines)
    if op <= 2 and assignments:  # replace a value (most productive: reaches the validation)
        i = rng.choice(assignments)
        key = lines[i].split(" = ", 1)[0]
        lines[i] = f"{key} = {rng.choice(VALUES)}"
    elif op == 3 and assignments:  # scale a number
        i = rng.choice(assignments)
        key, value = lines[i].split(" = ", 1)
        # Mostly mild factors, which keep the scenario valid and reach build(); some extreme.
        factor = rng.choice([0.5, 0.9, 1.1, 2.0, 3.0, rng.uniform(0.1, 10.0), -1.0, 0.0,
                             1e-300, 1e-9, 1e9, 1e300])
        try:
            lines[i] = f"{key} = {float(value) * factor!r}"
        except ValueError:
            lines[i] = f"{key} = [{value}]"
    elif op == 4 and lines:  # delete a line
        del lines[rng.randrange(len(lines))]
    elif op == 5 and lines:  # duplicate or move a line
        line = lines.pop(rng.randrange(len(lines))) if rng.random() < 0.5 else rng.choice(lines)
        lines.insert(rng.randrange(len(lines) + 1), line)
    elif op == 6 and assignments:  # rename a key
        i = rng.choice(assignments)
        lines[i] = f"{rng.choice(KEYS)} = {lines[i].split(' = ', 1)[1]}"
    elif op == 7:  # a table header
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(HEADERS))
    elif op == 8 and text:  # replace or insert a character
        pos = rng.randrange(len(text))
        char = rng.choice('[]{}="\',.#\n\\ 0123456789-+eE_abcnfi')
        return text[:pos] + char + text[pos + (rng.random() < 0.5):]
    else:  # truncate
        return text[: rng.randrange(len(text) + 1)]
    return "\n".join(lines)


def mutate(data: bytes, seed: int, max_size: int = 1 << 16) -> bytes:
    """1-4 TOML-aware mutations of ``data`` (or of a seed, if it is empty or not UTF-8);
    mostly one, since every mutation tends to break the scenario."""
    rng = random.Random(seed)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = ""
    if not text.strip() or rng.random() < 0.05:
        text = rng.choice(seeds())
    for _ in range(rng.choice([1, 1, 1, 2, 2, 3, 4])):
        text = _mutate_text(text, rng)
    return text.encode("utf-8")[:max_size]


def generated_inputs(count: int, seed: int = 0) -> list[bytes]:
    """``count`` inputs, each :func:`mutate` of a seed (deterministic)."""
    rng = random.Random(seed)
    starts = [s.encode() for s in seeds()]
    return [mutate(rng.choice(starts), rng.getrandbits(32)) for _ in range(count)]


# ------------------------------------------------------------------------------ atheris
def main() -> None:
    import atheris  # type: ignore[import-not-found,import-untyped,unused-ignore]

    global _scenario_module
    with atheris.instrument_imports(include=["handpos", "tomllib"]):
        from handpos import scenario as module
    _scenario_module = module

    def custom_mutator(data: bytes, max_size: int, seed: int) -> bytes:
        if seed % 2:
            return bytes(atheris.Mutate(data, max_size))
        return mutate(data, seed, max_size)

    atheris.Setup(sys.argv, lambda data: check_one(data) and None, custom_mutator=custom_mutator)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
