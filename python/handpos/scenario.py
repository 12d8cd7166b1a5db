"""Scenario files: a vessel, a controller, a reference line, a current, an initial condition
and simulation settings, read from TOML and validated before anything is built.

Schema (SI units; only keys ending in ``_deg`` are in degrees, so the yaw rate ``r`` of
``[initial] velocity`` is in rad/s)::

    name = "..."                                   # required, non-empty string
    [vessel]      preset = "lauv"                  # either a preset ...
                  mass = [[..3x3..]]               # ... or all three matrices (kg, kg m, kg m^2)
                  damping = [[..3x3..]]            # linear damping D (kg/s, kg m/s, kg m^2/s)
                  actuation = [[..3x2..]]          # B: columns thrust [N], rudder [rad]
                  frame = "centre" | "pivot"       # matrices about the centre (default) or
                                                   # already about the pivot point
    [controller]  mode = "tracking" | "path_following"   # eq. (12) or eq. (34)
                  hand_distance = 1.0              # l [m], > 0
                  kp = [x, y]; kv = [x, y]; ki = [x, y]  # > 0
    [trajectory]  kind = "line"; start = [x, y] (default [0, 0]) [m]
                  course_deg = 0.0 (default); speed = 1.0 [m/s], > 0
    [current]     velocity = [Vx, Vy] (default [0, 0]) [m/s, NED]; the table is optional
    [initial]     hand_position = [x, y]  OR  position = [x, y] (pivot point) [m, NED]
                  heading_deg; velocity = [u_r, v_r, r] (default [0, 0, 0]) [m/s, m/s, rad/s]
    [simulation]  dt = 0.01 [s]; duration = 600.0 [s]; sampling = "hold" (default) | "continuous"
                  record_every = 1 (default): record every N-th step (and always the last)

Loading (:meth:`Scenario.from_toml`, :meth:`Scenario.from_dict`) is pure Python; only
:meth:`Scenario.build` and :meth:`Scenario.run` touch the native module. Every problem is a
:class:`ScenarioError` whose message names the file, the table and the key.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NoReturn, Protocol, cast

import numpy as np
import numpy.typing as npt

from handpos.result import Result

if TYPE_CHECKING:
    from handpos._handpos import ConditionReport, Controller, Simulator, Vessel

from handpos._handpos import ConfigError


__all__ = [
    "ControllerConfig",
    "CurrentConfig",
    "InitialConfig",
    "MAX_STEPS",
    "PRESETS",
    "Scenario",
    "ScenarioError",
    "SimulationConfig",
    "TrajectoryConfig",
    "VesselConfig",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Matrix3 = tuple[Vec3, Vec3, Vec3]
Matrix32 = tuple[Vec2, Vec2, Vec2]
Frame = Literal["centre", "pivot"]
Mode = Literal["tracking", "path_following"]
Sampling = Literal["hold", "continuous"]
FloatArray = npt.NDArray[np.float64]

PRESETS: tuple[str, ...] = ("lauv",)
FRAMES: tuple[Frame, ...] = ("centre", "pivot")
MODES: tuple[Mode, ...] = ("tracking", "path_following")
SAMPLINGS: tuple[Sampling, ...] = ("hold", "continuous")
KINDS: tuple[str, ...] = ("line",)
MAX_STEPS = 5_000_000
"""Refuse runs longer than this many steps: every step is recorded (about 0.2 kB each)."""
_PAPER_RESOURCE = ("scenarios", "paper.toml")


class ScenarioError(ConfigError):
    """A scenario file or dict is unusable. ``source``, ``table`` and ``key`` say where."""

    def __init__(
        self, message: str, *, source: str = "", table: str | None = None, key: str | None = None
    ) -> None:
        super().__init__(message)
        self.source = source
        self.table = table
        self.key = key


# ------------------------------------------------------------------------------ dataclasses
@dataclass(frozen=True)
class VesselConfig:
    """``[vessel]``: a preset name, or the matrices of eq. (2) and the frame they are about."""

    preset: str | None = None
    mass: Matrix3 | None = None
    damping: Matrix3 | None = None
    actuation: Matrix32 | None = None
    frame: Frame = "centre"


@dataclass(frozen=True)
class ControllerConfig:
    """``[controller]``: outer loop of eq. (12) (tracking) or eq. (34) (path following)."""

    mode: Mode
    hand_distance_m: float
    kp: Vec2
    kv: Vec2
    ki: Vec2


@dataclass(frozen=True)
class TrajectoryConfig:
    """``[trajectory]``: straight line ``start + speed * t * (cos course, sin course)``."""

    speed_m_s: float
    kind: str = "line"
    start_m: Vec2 = (0.0, 0.0)
    course_deg: float = 0.0

    @property
    def course_rad(self) -> float:
        return math.radians(self.course_deg)


@dataclass(frozen=True)
class CurrentConfig:
    """``[current]``: constant irrotational current in NED (Assumption 4)."""

    velocity_m_s: Vec2 = (0.0, 0.0)


@dataclass(frozen=True)
class InitialConfig:
    """``[initial]``: exactly one of ``hand_position_m`` / ``position_m`` (pivot point)."""

    heading_deg: float
    hand_position_m: Vec2 | None = None
    position_m: Vec2 | None = None
    velocity: Vec3 = (0.0, 0.0, 0.0)  # [u_r m/s, v_r m/s, r rad/s], relative to the water

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_deg)

    def pivot_position_m(self, hand_distance_m: float) -> Vec2:
        """Pivot point; from the hand position h = p + l (cos psi, sin psi) (Sec. III)."""
        if self.position_m is not None:
            return self.position_m
        if self.hand_position_m is None:
            raise ValueError("InitialConfig needs hand_position_m or position_m")
        psi = self.heading_rad
        return (
            self.hand_position_m[0] - hand_distance_m * math.cos(psi),
            self.hand_position_m[1] - hand_distance_m * math.sin(psi),
        )

    def state(self, hand_distance_m: float) -> tuple[float, float, float, float, float, float]:
        """Native state ``[x, y, psi, u_r, v_r, r]`` (pivot point, radians)."""
        x, y = self.pivot_position_m(hand_distance_m)
        return (x, y, self.heading_rad, *self.velocity)


@dataclass(frozen=True)
class SimulationConfig:
    """``[simulation]``: fixed step, duration and how the controller is sampled."""

    dt_s: float
    duration_s: float
    sampling: Sampling = "hold"
    record_every: int = 1
    """Record every ``record_every``-th step (counted from step 0) and always the last one."""

    @property
    def steps(self) -> int:
        """Whole steps in the run: ``duration / dt`` rounded half away from zero, as the native
        ``run`` (Rust's ``f64::round``) does; Python's ``round`` would take 2.5 to 2."""
        ratio = self.duration_s / self.dt_s
        whole = math.floor(ratio)
        return whole + (1 if ratio - whole >= 0.5 else 0)  # ratio - floor(ratio) is exact


# ------------------------------------------------------------------------------ validation
_MISSING: Any = object()
_TOP_LEVEL = ("name", "vessel", "controller", "trajectory", "current", "initial", "simulation")
_TABLE_KEYS: dict[str, tuple[str, ...]] = {
    "vessel": ("preset", "mass", "damping", "actuation", "frame"),
    "controller": ("mode", "hand_distance", "kp", "kv", "ki"),
    "trajectory": ("kind", "start", "course_deg", "speed"),
    "current": ("velocity",),
    "initial": ("hand_position", "position", "heading_deg", "velocity"),
    "simulation": ("dt", "duration", "sampling", "record_every"),
}


def _describe(value: object) -> str:
    """Short description of a value for error messages (TOML vocabulary)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"string {shown!r}"
    if isinstance(value, numbers.Real):
        return f"number {value!r}"
    if isinstance(value, (list, tuple)):
        return f"array of {len(value)}"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def _suggest(key: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"


class _Table:
    """One table of the scenario being validated; every error names source, table and key."""

    def __init__(self, source: str, name: str, data: object) -> None:
        self.source = source
        self.name = name
        if not isinstance(data, Mapping):
            self.fail(None, f"expected a table, got {_describe(data)}")
        known = _TABLE_KEYS[name]
        for key in data:
            if not isinstance(key, str):
                self.fail(None, f"key {key!r}: expected a string key, got {_describe(key)}")
            if key not in known:
                self.fail(key, "unknown key" + _suggest(key, known))
        self.data: Mapping[str, object] = data

    def fail(self, key: str | None, problem: str, index: str = "") -> NoReturn:
        where = f"[{self.name}]" if key is None else f"[{self.name}] {key}{index}"
        raise ScenarioError(
            f"{self.source}: {where}: {problem}", source=self.source, table=self.name, key=key
        )

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> object:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            self.fail(key, "missing required key")
        return default

    def _to_float(self, key: str, value: object, index: str = "") -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            self.fail(key, f"expected a number, got {_describe(value)}", index)
        try:
            number = float(value)
        except (OverflowError, ValueError, TypeError):
            number = math.inf
        if not math.isfinite(number):
            self.fail(key, f"must be finite, got {value!r}", index)
        return number

    def count(self, key: str, default: Any = _MISSING) -> int:
        """A whole number >= 1 (an integer, not a bool or a float such as 2.0)."""
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            self.fail(key, f"expected a whole number >= 1, got {_describe(value)}")
        if value < 1:
            self.fail(key, f"must be a whole number >= 1, got {value!r}")
        return int(value)

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False) -> float:
        number = self._to_float(key, self._get(key, default))
        if positive and not number > 0.0:
            self.fail(key, f"must be > 0, got {number!r}")
        return number

    def _numbers(self, key: str, value: object, n: int, index: str = "") -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"expected an array of {n} numbers, got {_describe(value)}", index)
        if len(value) != n:
            self.fail(key, f"expected {n} numbers, got {len(value)}", index)
        return tuple(self._to_float(key, v, f"{index}[{i}]") for i, v in enumerate(value))

    def vector(
        self, key: str, n: int, default: Any = _MISSING, *, positive: bool = False
    ) -> tuple[float, ...]:
        vector = self._numbers(key, self._get(key, default), n)
        if positive:
            for i, v in enumerate(vector):
                if not v > 0.0:
                    self.fail(key, f"must be > 0, got {v!r}", f"[{i}]")
        return vector

    def matrix(self, key: str, rows: int, cols: int) -> tuple[tuple[float, ...], ...]:
        value = self._get(key, _MISSING)
        shape = f"a {rows}x{cols} matrix ({rows} arrays of {cols} numbers)"
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"expected {shape}, got {_describe(value)}")
        if len(value) != rows:
            self.fail(key, f"expected {shape}, got {len(value)} rows")
        return tuple(self._numbers(key, row, cols, f"[{i}]") for i, row in enumerate(value))

    def choice(self, key: str, options: Sequence[str], default: Any = _MISSING) -> str:
        value = self._get(key, default)
        listed = ", ".join(repr(o) for o in options)
        if not isinstance(value, str):
            self.fail(key, f"expected one of {listed}, got {_describe(value)}")
        if value not in options:
            close = difflib.get_close_matches(value, options, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            self.fail(key, f"expected one of {listed}, got {value!r}{hint}")
        return value


def _vec2(values: tuple[float, ...]) -> Vec2:
    return (values[0], values[1])


def _vec3(values: tuple[float, ...]) -> Vec3:
    return (values[0], values[1], values[2])


def _parse_vessel(table: _Table) -> VesselConfig:
    matrices = [k for k in ("mass", "damping", "actuation") if table.has(k)]
    if table.has("preset"):
        if matrices:
            table.fail("preset", f"cannot be combined with {', '.join(matrices)} "
                                 "(give either a preset or the three matrices)")
        if table.has("frame"):
            table.fail("frame", "applies to explicit matrices only, not to a preset")
        return VesselConfig(preset=table.choice("preset", PRESETS))
    if not matrices:
        table.fail(None, "give either preset or mass, damping and actuation")
    mass = table.matrix("mass", 3, 3)
    damping = table.matrix("damping", 3, 3)
    actuation = table.matrix("actuation", 3, 2)
    frame = cast(Frame, table.choice("frame", FRAMES, "centre"))
    return VesselConfig(
        mass=(_vec3(mass[0]), _vec3(mass[1]), _vec3(mass[2])),
        damping=(_vec3(damping[0]), _vec3(damping[1]), _vec3(damping[2])),
        actuation=(_vec2(actuation[0]), _vec2(actuation[1]), _vec2(actuation[2])),
        frame=frame,
    )


def _parse_controller(table: _Table) -> ControllerConfig:
    return ControllerConfig(
        mode=cast(Mode, table.choice("mode", MODES)),
        hand_distance_m=table.number("hand_distance", positive=True),
        kp=_vec2(table.vector("kp", 2, positive=True)),
        kv=_vec2(table.vector("kv", 2, positive=True)),
        ki=_vec2(table.vector("ki", 2, positive=True)),
    )


def _parse_trajectory(table: _Table) -> TrajectoryConfig:
    return TrajectoryConfig(
        kind=table.choice("kind", KINDS),
        start_m=_vec2(table.vector("start", 2, [0.0, 0.0])),
        course_deg=table.number("course_deg", 0.0),
        speed_m_s=table.number("speed", positive=True),
    )


def _parse_current(table: _Table) -> CurrentConfig:
    return CurrentConfig(velocity_m_s=_vec2(table.vector("velocity", 2, [0.0, 0.0])))


def _parse_initial(table: _Table) -> InitialConfig:
    hand: Vec2 | None = None
    pivot: Vec2 | None = None
    if table.has("hand_position") and table.has("position"):
        table.fail("position", "cannot be combined with hand_position (give one of them)")
    if table.has("position"):
        pivot = _vec2(table.vector("position", 2))
    elif table.has("hand_position"):
        hand = _vec2(table.vector("hand_position", 2))
    else:
        table.fail("hand_position", "missing required key (or give position, the pivot point)")
    return InitialConfig(
        hand_position_m=hand,
        position_m=pivot,
        heading_deg=table.number("heading_deg"),
        velocity=_vec3(table.vector("velocity", 3, [0.0, 0.0, 0.0])),
    )


def _parse_simulation(table: _Table) -> SimulationConfig:
    dt = table.number("dt", positive=True)
    duration = table.number("duration", positive=True)
    if dt > duration:
        table.fail("dt", f"must not exceed duration ({dt!r} > {duration!r})")
    record_every = table.count("record_every", 1)
    steps = duration / dt
    if record_every == 1 and steps > MAX_STEPS:
        table.fail("duration", f"duration / dt = {steps:.4g} steps exceeds the limit of "
                               f"{MAX_STEPS:,} recorded samples (raise record_every)")
    if steps / record_every > MAX_STEPS:
        table.fail("record_every", f"duration / dt / record_every = {steps / record_every:.4g} "
                                   f"recorded samples exceeds the limit of {MAX_STEPS:,}")
    sampling = cast(Sampling, table.choice("sampling", SAMPLINGS, "hold"))
    return SimulationConfig(dt_s=dt, duration_s=duration, sampling=sampling,
                            record_every=record_every)


def _parse_name(source: str, data: Mapping[str, object]) -> str:
    def fail(problem: str) -> NoReturn:
        raise ScenarioError(f"{source}: name: {problem}", source=source, key="name")

    if "name" not in data:
        fail("missing required key")
    name = data["name"]
    if not isinstance(name, str):
        fail(f"expected a string, got {_describe(name)}")
    if not name.strip():
        fail("must not be empty")
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        fail("is not valid Unicode text")
    return name


# ------------------------------------------------------------------------------ TOML output
def _toml_string(text: str) -> str:
    out = ['"']
    for char in text:
        if char == '"':
            out.append('\\"')
        elif char == "\\":
            out.append("\\\\")
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    out.append('"')
    return "".join(out)


def _toml_value(value: object) -> str:
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        if value and isinstance(value[0], (list, tuple)):
            rows = ",\n".join(f"  {_toml_value(row)}" for row in value)
            return f"[\n{rows},\n]"
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool):  # never produced by to_dict, kept for completeness
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):  # record_every
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))  # shortest exact decimal; valid TOML for finite floats
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


# ------------------------------------------------------------------------------ running
class _Runnable(Protocol):
    def run(self, duration_s: float, record_every: int = 1,
            progress: Callable[[float], object] | None = None) -> dict[str, FloatArray]: ...


@dataclass
class _Outcome:
    data: dict[str, FloatArray]
    interrupted: bool = False
    diverged: bool = False
    error: str | None = None
    divergence_step: int | None = None
    divergence_t_s: float | None = None


def run_recorded(
    simulator: _Runnable,
    duration_s: float,
    *,
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
    divergence_error: type[Exception] | None = None,
) -> _Outcome:
    """Advance ``simulator`` by ``duration_s`` in one call of its ``run``, which records
    straight into the arrays returned (no chunks to join). ``progress(fraction)`` is called
    by the native loop about every 0.1 s. Ctrl-C (in the run or in ``progress``) stops the
    run and keeps what was recorded (the ``partial`` of its KeyboardInterrupt). A
    ``divergence_error`` keeps its ``partial`` data too; any other exception propagates.
    """
    outcome = _Outcome(data={})
    try:
        outcome.data = dict(simulator.run(duration_s, record_every, progress))
    except KeyboardInterrupt as err:
        outcome.interrupted = True
        outcome.data = dict(getattr(err, "partial", None) or {})
    except Exception as err:
        if divergence_error is None or not isinstance(err, divergence_error):
            raise
        outcome.data = dict(getattr(err, "partial", None) or {})
        outcome.diverged = True
        outcome.error = str(err)
        step = getattr(err, "step", None)
        t = getattr(err, "t_s", None)
        outcome.divergence_step = int(step) if isinstance(step, int) else None
        outcome.divergence_t_s = float(t) if isinstance(t, (int, float)) else None
    if outcome.interrupted:
        times = outcome.data.get("t")
        reached = f"t = {float(times[-1]):.6g} s" if times is not None and len(times) else "start"
        outcome.error = f"interrupted by the user at {reached}"
    return outcome


def simulate(
    simulator: Simulator,
    duration_s: float,
    *,
    name: str = "simulator",
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
) -> Result:
    """Run ``simulator`` on for ``duration_s`` and return the Result ``Scenario.run`` gives:
    the recorded columns, the condition report (with the sampled loop's conditions in hold
    sampling), the verdict judged on the window before the planned end (so a run stopped early
    has not converged), and the divergence or interruption, whose partial data is kept.
    :meth:`handpos.Result.from_simulator` and :meth:`Scenario.run` both come here."""
    from handpos import _handpos as native

    controller = simulator.controller
    current = (float(simulator.current_m_s[0]), float(simulator.current_m_s[1]))
    dt_s = simulator.dt_s
    sampling = simulator.sampling
    report = controller.check(current, dt_s=dt_s if sampling == "hold" else None)
    t_start_s = simulator.t_s
    outcome = run_recorded(simulator, duration_s, record_every=record_every, progress=progress,
                           divergence_error=native.DivergenceError)
    data: Mapping[str, npt.ArrayLike] = outcome.data or {k: [] for k in native.RUN_KEYS}
    columns = {k: np.asarray(data[k], dtype=np.float64)
               for k in ("t", "along_track_error", "cross_track_error", "psi", "r")}
    planned_steps = round(duration_s / dt_s)
    verdict = native.judge_convergence(
        columns["t"], columns["along_track_error"], columns["cross_track_error"],
        columns["psi"], columns["r"], mode=cast(Mode, controller.mode),
        predicted_heading_rad=float(report["steady_state"]["heading_rad"]),
        t_start_s=t_start_s, t_end_s=t_start_s + planned_steps * dt_s,
    )
    # The summary's `steps`: up to the last recorded sample (the row count gives them only
    # when every step is recorded).
    t = columns["t"]
    reached = round((float(t[-1]) - t_start_s) / dt_s) if len(t) else 0
    return Result.from_run(
        data,
        name=name,
        report=cast(Mapping[str, Any], report),
        true_current_m_s=current,
        pivot_offset_m=simulator.vessel.pivot_offset_m,
        mode=controller.mode,
        dt_s=dt_s,
        duration_s=duration_s,
        sampling=sampling,
        error=outcome.error,
        diverged=outcome.diverged,
        interrupted=outcome.interrupted,
        divergence_step=outcome.divergence_step,
        divergence_t_s=outcome.divergence_t_s,
        verdict=cast(Mapping[str, Any], verdict),
        steps=reached,
        copy=False,  # the native run's arrays belong to nobody else
    )


# ------------------------------------------------------------------------------ Scenario
@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build one with :meth:`from_toml`, :meth:`from_dict` or
    :meth:`paper`; constructing the dataclasses directly skips validation."""

    name: str
    vessel: VesselConfig
    controller: ControllerConfig
    trajectory: TrajectoryConfig
    initial: InitialConfig
    simulation: SimulationConfig
    current: CurrentConfig = CurrentConfig()
    source: str = field(default="<dict>", compare=False)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: object, source: str = "<dict>") -> Scenario:
        """Validate a dict shaped like the TOML file; raises :class:`ScenarioError`."""
        if not isinstance(data, Mapping):
            raise ScenarioError(
                f"{source}: expected a table at the top level, got {_describe(data)}",
                source=source,
            )
        for key in data:
            if not isinstance(key, str):
                raise ScenarioError(
                    f"{source}: key {key!r}: expected a string key, got {_describe(key)}",
                    source=source,
                )
            if key not in _TOP_LEVEL:
                raise ScenarioError(
                    f"{source}: {key}: unknown top-level key" + _suggest(key, _TOP_LEVEL),
                    source=source,
                    key=key,
                )
        name = _parse_name(source, data)

        def table(key: str) -> _Table:
            if key not in data:
                if key == "current":
                    return _Table(source, key, {})
                raise ScenarioError(
                    f"{source}: [{key}]: missing required table", source=source, table=key
                )
            return _Table(source, key, data[key])

        return cls(
            name=name,
            vessel=_parse_vessel(table("vessel")),
            controller=_parse_controller(table("controller")),
            trajectory=_parse_trajectory(table("trajectory")),
            current=_parse_current(table("current")),
            initial=_parse_initial(table("initial")),
            simulation=_parse_simulation(table("simulation")),
            source=source,
        )

    @classmethod
    def from_toml_str(
        cls, text: str, source: str = "<string>", *, record_every: int | None = None
    ) -> Scenario:
        """Parse and validate TOML text; ``record_every`` (as ``handpos run --record-every``)
        replaces ``[simulation] record_every`` before the file is validated."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ScenarioError(f"{source}: invalid TOML: {err}", source=source) from err
        simulation = data.get("simulation")
        if record_every is not None and isinstance(simulation, dict):
            simulation["record_every"] = record_every
        return cls.from_dict(data, source=source)

    @classmethod
    def from_toml(
        cls, path: str | os.PathLike[str], *, record_every: int | None = None
    ) -> Scenario:
        """Read, parse and validate a scenario file; messages name ``path`` as given."""
        source = os.fspath(path)
        try:
            raw = Path(path).read_bytes()
        except OSError as err:
            raise ScenarioError(
                f"{source}: cannot read: {err.strerror or err}", source=source
            ) from err
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise ScenarioError(f"{source}: not UTF-8 text: {err}", source=source) from err
        return cls.from_toml_str(text, source=source, record_every=record_every)

    @classmethod
    def paper(cls, *, record_every: int | None = None) -> Scenario:
        """The case study of the paper's Sec. VII, packaged as ``handpos/scenarios/paper.toml``."""
        resource = resources.files("handpos")
        for part in _PAPER_RESOURCE:
            resource = resource.joinpath(part)
        return cls.from_toml_str(resource.read_text(encoding="utf-8"), source="paper.toml",
                                 record_every=record_every)

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the file's schema; ``from_dict(s.to_dict()) == s``."""
        vessel: dict[str, Any]
        if self.vessel.preset is not None:
            vessel = {"preset": self.vessel.preset}
        else:
            vessel = {
                "mass": [list(row) for row in self.vessel.mass or ()],
                "damping": [list(row) for row in self.vessel.damping or ()],
                "actuation": [list(row) for row in self.vessel.actuation or ()],
                "frame": self.vessel.frame,
            }
        initial: dict[str, Any] = {}
        if self.initial.hand_position_m is not None:
            initial["hand_position"] = list(self.initial.hand_position_m)
        if self.initial.position_m is not None:
            initial["position"] = list(self.initial.position_m)
        initial["heading_deg"] = self.initial.heading_deg
        initial["velocity"] = list(self.initial.velocity)
        return {
            "name": self.name,
            "vessel": vessel,
            "controller": {
                "mode": self.controller.mode,
                "hand_distance": self.controller.hand_distance_m,
                "kp": list(self.controller.kp),
                "kv": list(self.controller.kv),
                "ki": list(self.controller.ki),
            },
            "trajectory": {
                "kind": self.trajectory.kind,
                "start": list(self.trajectory.start_m),
                "course_deg": self.trajectory.course_deg,
                "speed": self.trajectory.speed_m_s,
            },
            "current": {"velocity": list(self.current.velocity_m_s)},
            "initial": initial,
            "simulation": {
                "dt": self.simulation.dt_s,
                "duration": self.simulation.duration_s,
                "sampling": self.simulation.sampling,
                **({"record_every": self.simulation.record_every}
                   if self.simulation.record_every != 1 else {}),
            },
        }

    def to_toml_str(self) -> str:
        """TOML text that :meth:`from_toml_str` reads back to an equal Scenario."""
        data = self.to_dict()
        lines = [f"name = {_toml_value(data.pop('name'))}"]
        for table, values in data.items():
            lines.append("")
            lines.append(f"[{table}]")
            lines.extend(f"{key} = {_toml_value(value)}" for key, value in values.items())
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ native side
    def _fail(self, table: str, err: Exception) -> NoReturn:
        raise ScenarioError(f"{self.source}: [{table}]: {err}", source=self.source,
                            table=table) from err

    def build(self) -> tuple[Vessel, Controller, Simulator]:
        """Native objects for this scenario. Errors of the native constructors (ModelError,
        ConfigError) become a ScenarioError naming the table, chained to the original."""
        from handpos import _handpos as native

        mass, damping, actuation = self.vessel.mass, self.vessel.damping, self.vessel.actuation
        try:
            if self.vessel.preset is not None:
                vessel = native.Vessel.lauv()
            elif mass is not None and damping is not None and actuation is not None:
                vessel = native.Vessel(mass, damping, actuation, frame=self.vessel.frame)
            else:
                raise native.ModelError("give either preset or mass, damping and actuation")
        except native.HandposError as err:
            self._fail("vessel", err)
        try:
            line = native.Line(
                self.trajectory.start_m, self.trajectory.course_rad, self.trajectory.speed_m_s
            )
        except native.HandposError as err:
            self._fail("trajectory", err)
        c = self.controller
        try:
            controller = native.Controller(
                vessel, line, c.hand_distance_m, c.kp, c.kv, c.ki, mode=c.mode
            )
        except native.HandposError as err:
            self._fail("controller", err)
        state = self._initial_state(c.hand_distance_m)
        try:
            simulator = native.Simulator(
                vessel,
                controller,
                self.current.velocity_m_s,
                state,
                self.simulation.dt_s,
                sampling=self.simulation.sampling,
            )
        except native.HandposError as err:
            self._fail_simulator(err)
        return vessel, controller, simulator

    def _position_key(self) -> str:
        return "hand_position" if self.initial.hand_position_m is not None else "position"

    def _fail_initial(self, key: str, problem: str, err: Exception | None = None) -> NoReturn:
        raise ScenarioError(f"{self.source}: [initial] {key}: {problem}", source=self.source,
                            table="initial", key=key.split("[")[0]) from err

    def _initial_state(self, hand_distance_m: float) -> tuple[float, ...]:
        """The native initial state, after checking that every number of ``[initial]`` is
        finite (a Scenario built from the dataclasses skips the loader's checks): each error
        names its key, where ``cos(inf)`` would raise a bare ValueError."""
        given: list[tuple[str, float]] = [("heading_deg", self.initial.heading_deg)]
        position = self.initial.hand_position_m or self.initial.position_m or ()
        given += [(f"{self._position_key()}[{i}]", v) for i, v in enumerate(position)]
        given += [(f"velocity[{i}]", v) for i, v in enumerate(self.initial.velocity)]
        for key, value in given:
            if not math.isfinite(value):
                self._fail_initial(key, f"must be finite, got {value!r}")
        state = self.initial.state(hand_distance_m)
        for i, axis in enumerate("xy"):
            if not math.isfinite(state[i]):
                self._fail_initial(
                    f"{self._position_key()}[{i}]",
                    f"the pivot point's {axis} = h - l (cos psi, sin psi) is not finite: "
                    f"{state[i]!r}")
        return state

    # What the native Simulator calls each part of the initial state, and the key it is from.
    _NATIVE_INITIAL = {
        "x (m)": ("position", 0), "y (m)": ("position", 1), "psi (rad)": ("heading_deg", None),
        "u_r (m/s)": ("velocity", 0), "v_r (m/s)": ("velocity", 1), "r (rad/s)": ("velocity", 2),
    }

    def _fail_simulator(self, err: Exception) -> NoReturn:
        """A native Simulator error as a ScenarioError under the table it concerns: ``[initial]``
        and the key for the initial state (the core names the part: "x (m) must be inside the
        envelope in the initial state"), ``[current] velocity`` for the current, else
        ``[simulation]``."""
        message = str(err)
        if "initial state" in message:
            for name, (key, index) in self._NATIVE_INITIAL.items():
                if not message.startswith(name + " "):
                    continue
                if key == "position":
                    key = self._position_key()
                    if key == "hand_position":  # the core checks the pivot point made from it
                        message = "the pivot point's " + message
                elif key == "heading_deg":
                    message += f" (heading_deg = {self.initial.heading_deg!r})"
                self._fail_initial(key + ("" if index is None else f"[{index}]"), message, err)
            raise ScenarioError(f"{self.source}: [initial]: {message}", source=self.source,
                                table="initial") from err
        if message.startswith("current "):
            raise ScenarioError(f"{self.source}: [current] velocity: {message}",
                                source=self.source, table="current", key="velocity") from err
        self._fail("simulation", err)

    def check(self) -> ConditionReport:
        """Conditions of Theorem 1 / Corollary 1 and the predicted steady state; with
        ``sampling = "hold"`` also those of the sampled outer loop at ``[simulation] dt``."""
        _, controller, _ = self.build()
        return self._check(controller)

    def _check(self, controller: Controller) -> ConditionReport:
        from handpos import _handpos as native

        dt_s = self.simulation.dt_s if self.simulation.sampling == "hold" else None
        return native.check_conditions(controller, self.current.velocity_m_s, dt_s=dt_s)

    def run(self, progress: Callable[[float], object] | None = None) -> Result:
        """Simulate ``[simulation] duration`` and return the recorded Result (every
        ``record_every``-th step and the last).

        One native call records straight into the Result's arrays; ``progress(fraction)`` is
        called about every 0.1 s. Ctrl-C stops cleanly (``result.interrupted``, the data so
        far kept); a DivergenceError keeps its partial data (``result.diverged``,
        ``result.error``). Other errors, and exceptions of ``progress``, propagate."""
        _, _, simulator = self.build()
        return simulate(simulator, self.simulation.duration_s, name=self.name,
                        record_every=self.simulation.record_every, progress=progress)
