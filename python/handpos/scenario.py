"""Scenario files: a vessel, a controller, a reference, a current, an initial condition and
simulation settings (and, optionally, actuator limits, a plant that differs from the
controller's model, and measurement noise), read from TOML and validated before anything is
built.

The schema is declared once, as the pydantic models of :mod:`handpos._schema`: the keys, their
types, ranges, defaults and descriptions. The checks below, the messages of
:class:`ScenarioError` ("file: [table] key: problem", with "did you mean" for a misspelt key)
and the JSON Schema (:func:`json_schema`, shipped as ``handpos/scenario.schema.json`` and
printed by ``handpos schema``) all come from it. See README.md, "Scenario files", for every key.

SI units; only keys ending in ``_deg`` are in degrees (the yaw rate ``r`` of ``[initial]
velocity`` is in rad/s). A validated scenario is a tree of frozen dataclasses with unit-suffixed
names (``simulation.dt_s``, ``actuators.thrust_n``, ...); angles are kept in degrees, as given,
with a ``..._rad`` property, so that a scenario writes itself back unchanged.

Loading (:meth:`Scenario.from_toml`, :meth:`Scenario.from_dict`, :meth:`Scenario.shipped`) is
pure Python; only :meth:`Scenario.build` and :meth:`Scenario.run` touch the native module.
"""

from __future__ import annotations

import copy
import json
import math
import numbers
import os
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NoReturn, cast

import numpy as np
import numpy.typing as npt
from pydantic import ValidationError

from handpos import _schema
from handpos._schema import MAX_STEPS
from handpos._running import (leg_entry, preflight_duration_s, run_fields, run_recorded,
                              with_line_entry, with_preflight)
from handpos.result import Result

if TYPE_CHECKING:
    from handpos._handpos import (Condition, ConditionReport, Controller, IlosController,
                                  Simulator, Vessel, World)

from handpos._handpos import ConfigError


__all__ = [
    "ActuatorsConfig",
    "CompareConfig",
    "CompareHandConfig",
    "CompareIlosConfig",
    "ControllerConfig",
    "CircleConfig",
    "CurrentConfig",
    "GaussMarkovCurrentConfig",
    "IlosConfig",
    "InitialConfig",
    "MAX_STEPS",
    "NoiseConfig",
    "NavigationConfig",
    "PRESETS",
    "PlantConfig",
    "Scenario",
    "ScenarioError",
    "SimulationConfig",
    "SplineConfig",
    "TrajectoryConfig",
    "VesselConfig",
    "WaypointsConfig",
    "json_schema",
    "shipped_scenarios",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Matrix3 = tuple[Vec3, Vec3, Vec3]
Matrix32 = tuple[Vec2, Vec2, Vec2]
Frame = Literal["centre", "pivot"]
Mode = Literal["tracking", "path_following"]
ControllerMode = Literal["tracking", "path_following", "ilos"]
Sampling = Literal["hold", "continuous"]
RudderLift = Literal["constant", "speed_squared"]
FloatArray = npt.NDArray[np.float64]

PRESETS: tuple[str, ...] = ("lauv",)
SCENARIOS_PACKAGE = "scenarios"
SCHEMA_FILE = "scenario.schema.json"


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
    #: Getting under way from any start (``steerage_speed`` etc.; None: the paper's law).
    steerage_speed_m_s: float | None = None
    approach_speed_m_s: float | None = None
    wait_distance_m: float | None = None

    def approach_kwargs(self) -> dict[str, float]:
        """The keyword arguments of ``handpos.Controller`` for the shaping, those given."""
        keys = {"steerage_speed_m_s": self.steerage_speed_m_s,
                "approach_speed_m_s": self.approach_speed_m_s,
                "wait_distance_m": self.wait_distance_m}
        return {k: v for k, v in keys.items() if v is not None}


@dataclass(frozen=True)
class IlosConfig:
    """``[controller] mode = "ilos"``: integral line-of-sight path following of the pivot
    point (``handpos.IlosController``; Borhaug et al. 2008, Caharija et al. 2016). The
    defaults are the core's ``IlosGains::lauv``."""

    lookahead_m: float = 4.0
    sigma_m_s: float = 0.5
    surge_gain_1_s: float = 0.5
    heading_gain_1_s2: float = 1.0
    yaw_rate_gain_1_s: float = 2.0
    mode: Literal["ilos"] = "ilos"

    @property
    def hand_distance_m(self) -> float:
        """0: ILOS steers the pivot point itself, so an ``[initial] hand_position`` is the
        pivot point."""
        return 0.0


@dataclass(frozen=True)
class CompareHandConfig:
    """``[compare.tracking]`` / ``[compare.path_following]``: the gains ``handpos compare``
    flies that hand-position mode with; None is the default (see :mod:`handpos.comparison`)."""

    hand_distance_m: float | None = None
    kp: Vec2 | None = None
    kv: Vec2 | None = None
    ki: Vec2 | None = None


@dataclass(frozen=True)
class CompareIlosConfig:
    """``[compare.ilos]``: the gains ``handpos compare`` flies ILOS with; None is the
    default (see :mod:`handpos.comparison`)."""

    lookahead_m: float | None = None
    sigma_m_s: float | None = None
    surge_gain_1_s: float | None = None
    heading_gain_1_s2: float | None = None
    yaw_rate_gain_1_s: float | None = None


@dataclass(frozen=True)
class CompareConfig:
    """``[compare]``: the gains of the three controllers of ``handpos compare``."""

    tracking: CompareHandConfig = CompareHandConfig()
    path_following: CompareHandConfig = CompareHandConfig()
    ilos: CompareIlosConfig = CompareIlosConfig()


@dataclass(frozen=True)
class TrajectoryConfig:
    """``[trajectory] kind = "line"``: ``start + speed * t * (cos course, sin course)``."""

    speed_m_s: float
    kind: Literal["line"] = "line"
    start_m: Vec2 = (0.0, 0.0)
    course_deg: float = 0.0

    @property
    def course_rad(self) -> float:
        return math.radians(self.course_deg)


LineConfig = TrajectoryConfig


@dataclass(frozen=True)
class WaypointsConfig:
    """``[trajectory] kind = "waypoints"``: straight legs between ``points_m``, leg ``i`` at
    ``speeds_m_s[i]`` (one speed per leg, also when the file gives one ``speed``). With
    ``turn_radius_m`` every corner is rounded by an arc of that radius tangent to both legs,
    and the path is flown as one curve at the one speed (``speeds_m_s`` then all equal)."""

    points_m: tuple[Vec2, ...]
    speeds_m_s: tuple[float, ...]
    switch_distance_m: float = 0.0
    t0_s: float = 0.0
    turn_radius_m: float | None = None
    kind: Literal["waypoints"] = "waypoints"

    def path(self) -> dict[str, Any] | None:
        """The native path dict of the rounded path, None for sharp corners (legs)."""
        if self.turn_radius_m is None:
            return None
        return {"kind": "rounded", "points_m": [list(p) for p in self.points_m],
                "turn_radius_m": self.turn_radius_m}


@dataclass(frozen=True)
class CircleConfig:
    """``[trajectory] kind = "circle"``: the reference goes round the circle of ``radius_m``
    about ``centre_m`` at ``speed_m_s``, from the point at the position angle
    ``start_angle_deg`` (from north, clockwise seen from above: the point
    ``centre + R (cos theta, sin theta)``), clockwise (a starboard turn) or not."""

    centre_m: Vec2
    radius_m: float
    speed_m_s: float
    clockwise: bool = False
    start_angle_deg: float = 0.0
    kind: Literal["circle"] = "circle"

    @property
    def start_angle_rad(self) -> float:
        return math.radians(self.start_angle_deg)

    @property
    def start_m(self) -> Vec2:
        """Where the reference starts: ``centre + R (cos theta0, sin theta0)``."""
        theta = self.start_angle_rad
        return (self.centre_m[0] + self.radius_m * math.cos(theta),
                self.centre_m[1] + self.radius_m * math.sin(theta))

    @property
    def course_rad(self) -> float:
        """The tangent's course at the start: ``theta0 + pi/2`` clockwise, ``theta0 - pi/2``
        counter-clockwise (the core's ``Arc``, path.rs)."""
        return self.start_angle_rad + (math.pi / 2 if self.clockwise else -math.pi / 2)

    def path(self) -> dict[str, Any]:
        """The native path dict."""
        return {"kind": "circle", "centre_m": list(self.centre_m), "radius_m": self.radius_m,
                "start_angle_rad": self.start_angle_rad, "clockwise": self.clockwise}


@dataclass(frozen=True)
class SplineConfig:
    """``[trajectory] kind = "spline"``: a Catmull-Rom spline through ``points_m``
    (``catmull_rom``: "centripetal", "uniform" or "chordal"), flown at ``speed_m_s`` along its
    arc length from the first point."""

    points_m: tuple[Vec2, ...]
    speed_m_s: float
    catmull_rom: Literal["uniform", "centripetal", "chordal"] = "centripetal"
    kind: Literal["spline"] = "spline"

    @property
    def start_m(self) -> Vec2:
        return self.points_m[0]

    @property
    def course_rad(self) -> float:
        """The tangent's course at the first point: with the end reflected (path.rs,
        ``m_0 = (P_1 - P_0) / d_0``) that of the first chord."""
        (x0, y0), (x1, y1) = self.points_m[0], self.points_m[1]
        return math.atan2(y1 - y0, x1 - x0)

    def path(self) -> dict[str, Any]:
        """The native path dict."""
        return {"kind": "spline", "points_m": [list(p) for p in self.points_m],
                "catmull_rom": self.catmull_rom}


@dataclass(frozen=True)
class CurrentConfig:
    """``[current]`` (``kind = "constant"``): constant irrotational current in NED
    (Assumption 4)."""

    velocity_m_s: Vec2 = (0.0, 0.0)
    kind: Literal["constant"] = "constant"


@dataclass(frozen=True)
class GaussMarkovCurrentConfig:
    """``[current] kind = "gauss_markov"``: speed and direction wander about the mean
    ``velocity_m_s`` with correlation time ``time_constant_s``."""

    velocity_m_s: Vec2
    time_constant_s: float
    speed_sigma_m_s: float
    direction_sigma_deg: float
    seed: int = 0
    kind: Literal["gauss_markov"] = "gauss_markov"

    @property
    def direction_sigma_rad(self) -> float:
        return math.radians(self.direction_sigma_deg)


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


@dataclass(frozen=True)
class ActuatorsConfig:
    """``[actuators]``: ``[min, max]`` of the thrust and of the rudder angle; None is no limit
    (the default, as in the paper)."""

    thrust_n: Vec2 | None = None
    rudder_deg: Vec2 | None = None
    anti_windup: bool = True
    thrust_rate_n_s: float | None = None
    rudder_rate_deg_s: float | None = None
    thrust_time_constant_s: float | None = None
    rudder_time_constant_s: float | None = None

    @property
    def rudder_rad(self) -> Vec2 | None:
        if self.rudder_deg is None:
            return None
        return (math.radians(self.rudder_deg[0]), math.radians(self.rudder_deg[1]))

    @property
    def limited(self) -> bool:
        """Whether any actuator is limited."""
        return self.thrust_n is not None or self.rudder_deg is not None

    @property
    def dynamics(self) -> dict[str, float | list[float]] | None:
        """The native World's ``actuator_dynamics`` (rates in SI units), None without any.
        A scenario's actuators start at rest: no thrust and the fin centred, each clamped into
        its limits (``initial_f``), as the vehicle of ``[initial]`` starts; the output then
        moves at the rates from there, so the recorded inputs never jump at the start."""
        out = {"thrust_rate_n_s": self.thrust_rate_n_s,
               "rudder_rate_rad_s": None if self.rudder_rate_deg_s is None
               else math.radians(self.rudder_rate_deg_s),
               "thrust_time_constant_s": self.thrust_time_constant_s,
               "rudder_time_constant_s": self.rudder_time_constant_s}
        given: dict[str, float | list[float]] = {k: v for k, v in out.items() if v is not None}
        if not given:
            return None

        def at_rest(limits: Vec2 | None) -> float:
            return 0.0 if limits is None else min(max(0.0, limits[0]), limits[1])

        given["initial_f"] = [at_rest(self.thrust_n), at_rest(self.rudder_rad)]
        return given


@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: what the simulator integrates where it differs from ``[vessel]`` (the
    controller's model). The default is the model itself."""

    quadratic_damping: Vec3 = (0.0, 0.0, 0.0)  # [X_uu kg/m, Y_vv kg/m, N_rr kg m^2], <= 0
    mass_scale: float = 1.0
    damping_scale: float = 1.0
    rudder_lift: RudderLift = "constant"


@dataclass(frozen=True)
class NoiseConfig:
    """``[noise]``: standard deviations of the measurement noise (0: none, the default)."""

    position_m: float = 0.0
    heading_deg: float = 0.0
    speed_m_s: float = 0.0  # on u_r and v_r
    yaw_rate_deg_s: float = 0.0
    seed: int = 0

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_deg)

    @property
    def yaw_rate_rad_s(self) -> float:
        return math.radians(self.yaw_rate_deg_s)

    @property
    def active(self) -> bool:
        return any(v > 0.0 for v in (self.position_m, self.heading_deg, self.speed_m_s,
                                     self.yaw_rate_deg_s))


@dataclass(frozen=True)
class NavigationConfig:
    """``[navigation]``: the filter between the sensors and the controller (``"none"``, the
    default, or ``"kalman"``) and its settings; a sigma of None is ``[noise]``'s."""

    filter: Literal["none", "kalman"] = "none"
    speed_walk_m_s_per_sqrt_s: float = 0.002
    yaw_rate_walk_deg_s_per_sqrt_s: float = 0.05
    current_walk_m_s_per_sqrt_s: float = 0.02
    acceleration_walk_m_s2_per_sqrt_s: float = 0.001
    yaw_acceleration_walk_deg_s2_per_sqrt_s: float = 0.05
    position_sigma_m: float | None = None
    heading_sigma_deg: float | None = None
    speed_sigma_m_s: float | None = None
    yaw_rate_sigma_deg_s: float | None = None
    initial_current_sigma_m_s: float = 0.3


Trajectory = TrajectoryConfig | WaypointsConfig | CircleConfig | SplineConfig
AnyController = ControllerConfig | IlosConfig
Current = CurrentConfig | GaussMarkovCurrentConfig


# ------------------------------------------------------------------------------ validation
# Derived from the models; the hostile-input tests draw keys from them.
_TOP_LEVEL = _schema.TOP_LEVEL
_TABLE_KEYS = _schema.TABLE_KEYS


def json_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files, generated from the pydantic models of
    :mod:`handpos._schema`: ``handpos/scenario.schema.json`` is this, written by
    :func:`json_schema_text`."""
    return _schema.json_schema()


def json_schema_text() -> str:
    """:func:`json_schema` as the text of the shipped ``scenario.schema.json``."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


def _validate(data: object, source: str) -> _schema.ScenarioModel:
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"{source}: expected a table at the top level, got {_schema.describe(data)}",
            source=source,
        )
    try:
        return _schema.ScenarioModel.model_validate(data)
    except ValidationError as err:
        message, table, key = _schema.scenario_error(err, source)
        raise ScenarioError(message, source=source, table=table, key=key) from None


def _trajectory(model: _schema.LineModel | _schema.WaypointsModel | _schema.CircleModel
                | _schema.SplineModel) -> Trajectory:
    if isinstance(model, _schema.LineModel):
        return TrajectoryConfig(start_m=model.start, course_deg=model.course_deg,
                                speed_m_s=model.speed)
    if isinstance(model, _schema.CircleModel):
        return CircleConfig(centre_m=model.centre, radius_m=model.radius, speed_m_s=model.speed,
                            clockwise=model.clockwise, start_angle_deg=model.start_angle_deg)
    if isinstance(model, _schema.SplineModel):
        return SplineConfig(points_m=model.points, speed_m_s=model.speed,
                            catmull_rom=model.catmull_rom)
    legs = len(model.points) - 1
    speeds = model.speeds if model.speeds is not None else (cast(float, model.speed),) * legs
    return WaypointsConfig(points_m=model.points, speeds_m_s=speeds,
                           switch_distance_m=model.switch_distance, t0_s=model.t0,
                           turn_radius_m=model.turn_radius)


def curve_of(trajectory: Trajectory) -> dict[str, Any] | None:
    """The native World's ``path`` of a curved reference, ``{"path": <path dict>,
    "speed_m_s": u_d, "s0_m": 0, "t0_s": t0}`` (the reference at the path's start at t0), or
    None for a line or sharp-cornered waypoints (the controller's line, the legs)."""
    if isinstance(trajectory, WaypointsConfig):
        path = trajectory.path()
        if path is None:
            return None
        return {"path": path, "speed_m_s": trajectory.speeds_m_s[0], "s0_m": 0.0,
                "t0_s": trajectory.t0_s}
    if isinstance(trajectory, (CircleConfig, SplineConfig)):
        return {"path": trajectory.path(), "speed_m_s": trajectory.speed_m_s, "s0_m": 0.0,
                "t0_s": 0.0}
    return None


def _current(model: _schema.ConstantCurrentModel | _schema.GaussMarkovCurrentModel) -> Current:
    if isinstance(model, _schema.ConstantCurrentModel):
        return CurrentConfig(velocity_m_s=model.velocity)
    return GaussMarkovCurrentConfig(
        velocity_m_s=model.velocity, time_constant_s=model.time_constant_s,
        speed_sigma_m_s=model.speed_sigma_m_s, direction_sigma_deg=model.direction_sigma_deg,
        seed=model.seed)


def _controller(c: _schema.ControllerModel) -> AnyController:
    if c.mode == "ilos":
        d = _schema.ILOS_DEFAULTS
        return IlosConfig(
            lookahead_m=c.lookahead if c.lookahead is not None else d["lookahead"],
            sigma_m_s=c.sigma if c.sigma is not None else d["sigma"],
            surge_gain_1_s=c.surge_gain if c.surge_gain is not None else d["surge_gain"],
            heading_gain_1_s2=c.heading_gain if c.heading_gain is not None else d["heading_gain"],
            yaw_rate_gain_1_s=(c.yaw_rate_gain if c.yaw_rate_gain is not None
                               else d["yaw_rate_gain"]))
    # The model has checked that the hand-position keys are there.
    assert c.hand_distance is not None and c.kp and c.kv and c.ki
    return ControllerConfig(mode=c.mode, hand_distance_m=c.hand_distance, kp=c.kp, kv=c.kv,
                            ki=c.ki, steerage_speed_m_s=c.steerage_speed,
                            approach_speed_m_s=c.approach_speed,
                            wait_distance_m=c.wait_distance)


def _compare(model: _schema.CompareModel) -> CompareConfig:
    def hand(m: _schema.CompareHandModel) -> CompareHandConfig:
        return CompareHandConfig(hand_distance_m=m.hand_distance, kp=m.kp, kv=m.kv, ki=m.ki)

    i = model.ilos
    return CompareConfig(
        tracking=hand(model.tracking), path_following=hand(model.path_following),
        ilos=CompareIlosConfig(lookahead_m=i.lookahead, sigma_m_s=i.sigma,
                               surge_gain_1_s=i.surge_gain, heading_gain_1_s2=i.heading_gain,
                               yaw_rate_gain_1_s=i.yaw_rate_gain))


def _configs(model: _schema.ScenarioModel) -> dict[str, Any]:
    """The dataclasses of a validated scenario, by Scenario field."""
    v, c, i, s = model.vessel, model.controller, model.initial, model.simulation
    return {
        "name": model.name,
        "description": model.description,
        "vessel": VesselConfig(preset=v.preset) if v.preset is not None else VesselConfig(
            mass=v.mass, damping=v.damping, actuation=v.actuation, frame=v.frame or "centre"),
        "controller": _controller(c),
        "trajectory": _trajectory(model.trajectory),
        "current": _current(model.current),
        "initial": InitialConfig(hand_position_m=i.hand_position, position_m=i.position,
                                 heading_deg=i.heading_deg, velocity=i.velocity),
        "simulation": SimulationConfig(dt_s=s.dt, duration_s=s.duration, sampling=s.sampling,
                                       record_every=s.record_every),
        "actuators": ActuatorsConfig(thrust_n=model.actuators.thrust,
                                     rudder_deg=model.actuators.rudder_deg,
                                     anti_windup=model.actuators.anti_windup,
                                     thrust_rate_n_s=model.actuators.thrust_rate_n_s,
                                     rudder_rate_deg_s=model.actuators.rudder_rate_deg_s,
                                     thrust_time_constant_s=model.actuators.thrust_time_constant_s,
                                     rudder_time_constant_s=model.actuators.rudder_time_constant_s),
        "plant": PlantConfig(quadratic_damping=model.plant.quadratic_damping,
                             mass_scale=model.plant.mass_scale,
                             damping_scale=model.plant.damping_scale,
                             rudder_lift=model.plant.rudder_lift),
        "noise": NoiseConfig(position_m=model.noise.position_m,
                             heading_deg=model.noise.heading_deg,
                             speed_m_s=model.noise.speed_m_s,
                             yaw_rate_deg_s=model.noise.yaw_rate_deg_s, seed=model.noise.seed),
        "navigation": NavigationConfig(**model.navigation.model_dump()),
        "compare": _compare(model.compare),
    }


# The words of a native message about a curved path, and for each kind of [trajectory] the key
# a message with these words is about (the first that matches).
_PATH_WORDS = ("path", "corner", "spline", "circle", "arc ", "radius", "catmull", "Catmull")
_PATH_KEYS: dict[str, tuple[tuple[tuple[str, ...], str], ...]] = {
    "circle": ((("radius",), "radius"), (("centre",), "centre"),
               (("start_angle", "angle"), "start_angle_deg"), (("speed",), "speed")),
    "spline": ((("catmull", "Catmull"), "catmull_rom"), (("speed",), "speed"),
               (("point", "spline", "index"), "points")),
    "waypoints": ((("turn radius", "turn_radius", "corner"), "turn_radius"),
                  (("speed",), "speed"), (("t0",), "t0"), (("point", "index"), "points")),
}

_UNLIMITED = 1e300
"""The bound of an input an ``[actuators]`` table leaves unlimited (the native limits are
finite pairs)."""


def _radians(deg: float | None) -> float | None:
    return None if deg is None else math.radians(deg)


# ------------------------------------------------------------------------------ shipped scenarios
def _shipped_files() -> dict[str, Any]:
    folder = resources.files("handpos").joinpath(SCENARIOS_PACKAGE)
    files = {Path(entry.name).stem: entry for entry in folder.iterdir()
             if entry.name.endswith(".toml") and entry.is_file()}
    return dict(sorted(files.items()))


def shipped_scenarios() -> dict[str, str]:
    """The scenarios shipped in ``handpos/scenarios/``: name (the file's stem) -> the file's
    ``description`` (empty if it has none, or cannot be read)."""
    out: dict[str, str] = {}
    for name, entry in _shipped_files().items():
        try:
            description = tomllib.loads(entry.read_text(encoding="utf-8")).get("description", "")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            description = ""
        out[name] = description if isinstance(description, str) else ""
    return out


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
def simulate(
    simulator: Simulator,
    duration_s: float,
    *,
    name: str = "simulator",
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
    thrust_limits_n: Sequence[float] | None = None,
    rudder_limits_rad: Sequence[float] | None = None,
    waypoints_m: Sequence[Sequence[float]] | None = None,
    check: Callable[[Simulator, Mapping[str, Any]], Mapping[str, Any]] | None = None,
    path: Mapping[str, Any] | None = None,
) -> Result:
    """Run ``simulator`` on for ``duration_s`` and return the Result ``Scenario.run`` gives
    (:func:`handpos._running.run_fields`, as :meth:`handpos.Result.from_simulator` gives it);
    the actuator limits and the waypoints, which the simulator does not tell, are only
    written into the summary (:meth:`Result.from_run`). ``check(simulator, preflight)`` makes
    the report of the simulator as it is at the end, with the pre-flight's report (default:
    its ``check()`` in the mean current, with its plant, step and limits, and the pre-flight's
    conditions)."""
    return Result.from_run(
        **run_fields(simulator, duration_s, record_every=record_every, progress=progress,
                     thrust_limits_n=thrust_limits_n, rudder_limits_rad=rudder_limits_rad,
                     waypoints_m=waypoints_m, check=check, path=path), name=name)


# ------------------------------------------------------------------------------ Scenario
@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build one with :meth:`from_toml`, :meth:`from_dict`,
    :meth:`shipped` or :meth:`paper`; constructing the dataclasses directly skips validation."""

    name: str
    vessel: VesselConfig
    controller: AnyController
    trajectory: Trajectory
    initial: InitialConfig
    simulation: SimulationConfig
    current: Current = CurrentConfig()
    actuators: ActuatorsConfig = ActuatorsConfig()
    plant: PlantConfig = PlantConfig()
    noise: NoiseConfig = NoiseConfig()
    navigation: NavigationConfig = NavigationConfig()
    description: str = ""
    source: str = field(default="<dict>", compare=False)
    compare: CompareConfig = CompareConfig()
    """``[compare]``: the gains ``handpos compare`` flies; ``handpos run`` ignores it."""

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: object, source: str = "<dict>") -> Scenario:
        """Validate a dict shaped like the TOML file; raises :class:`ScenarioError`."""
        return cls(**_configs(_validate(data, source)), source=source)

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
        if not data:
            raise ScenarioError(
                f"{source}: the file is empty (no keys{', only comments' if text.strip() else ''}"
                "): a scenario needs name and the tables [vessel], [controller], [trajectory], "
                "[initial] and [simulation] (handpos scenarios lists examples)", source=source)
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
    def shipped(cls, name: str, *, record_every: int | None = None) -> Scenario:
        """A scenario shipped in ``handpos/scenarios/``, by name (``"paper"``: the file
        ``paper.toml``; :func:`shipped_scenarios` lists them). Its source is the file's name."""
        files = _shipped_files()
        if name not in files:
            raise ScenarioError(f"{name}: not a shipped scenario (shipped: "
                                f"{', '.join(files) or 'none'})", source=name)
        return cls.from_toml_str(files[name].read_text(encoding="utf-8"),
                                 source=f"{name}.toml", record_every=record_every)

    @classmethod
    def from_name(
        cls, name_or_path: str | os.PathLike[str], *, record_every: int | None = None
    ) -> Scenario:
        """A scenario file, or else a shipped scenario by name, as ``handpos run NAME`` takes
        it: an existing file wins; a name that is neither is refused with the shipped names."""
        text = os.fspath(name_or_path)
        files = _shipped_files()
        if os.path.exists(text):
            return cls.from_toml(text, record_every=record_every)
        if text in files:
            return cls.shipped(text, record_every=record_every)
        if os.sep in text or (os.altsep or os.sep) in text or text.endswith(".toml"):
            return cls.from_toml(text, record_every=record_every)  # "cannot read: ..."
        raise ScenarioError(f"{text}: neither a scenario file nor a shipped scenario (shipped: "
                            f"{', '.join(files) or 'none'})", source=text)

    @classmethod
    def paper(cls, *, record_every: int | None = None) -> Scenario:
        """The case study of the paper's Sec. VII, packaged as ``handpos/scenarios/paper.toml``."""
        return cls.shipped("paper", record_every=record_every)

    # ------------------------------------------------------------------ output
    def _trajectory_dict(self) -> dict[str, Any]:
        t = self.trajectory
        if isinstance(t, WaypointsConfig):
            speeds: dict[str, Any] = (
                {"speed": t.speeds_m_s[0]} if len(set(t.speeds_m_s)) == 1
                else {"speeds": list(t.speeds_m_s)})
            if t.turn_radius_m is not None:  # no legs to switch: no switch_distance
                return {"kind": t.kind, "points": [list(p) for p in t.points_m], **speeds,
                        "turn_radius": t.turn_radius_m, "t0": t.t0_s}
            return {"kind": t.kind, "points": [list(p) for p in t.points_m], **speeds,
                    "switch_distance": t.switch_distance_m, "t0": t.t0_s}
        if isinstance(t, CircleConfig):
            return {"kind": t.kind, "centre": list(t.centre_m), "radius": t.radius_m,
                    "speed": t.speed_m_s, "clockwise": t.clockwise,
                    "start_angle_deg": t.start_angle_deg}
        if isinstance(t, SplineConfig):
            return {"kind": t.kind, "points": [list(p) for p in t.points_m],
                    "speed": t.speed_m_s, "catmull_rom": t.catmull_rom}
        return {"kind": t.kind, "start": list(t.start_m), "course_deg": t.course_deg,
                "speed": t.speed_m_s}

    def _current_dict(self) -> dict[str, Any]:
        c = self.current
        if isinstance(c, GaussMarkovCurrentConfig):
            return {"kind": c.kind, "velocity": list(c.velocity_m_s),
                    "time_constant_s": c.time_constant_s, "speed_sigma_m_s": c.speed_sigma_m_s,
                    "direction_sigma_deg": c.direction_sigma_deg, "seed": c.seed}
        return {"velocity": list(c.velocity_m_s)}

    def _controller_dict(self) -> dict[str, Any]:
        c = self.controller
        if isinstance(c, IlosConfig):
            return {"mode": c.mode, "lookahead": c.lookahead_m, "sigma": c.sigma_m_s,
                    "surge_gain": c.surge_gain_1_s, "heading_gain": c.heading_gain_1_s2,
                    "yaw_rate_gain": c.yaw_rate_gain_1_s}
        shaping = {"steerage_speed": c.steerage_speed_m_s, "approach_speed": c.approach_speed_m_s,
                   "wait_distance": c.wait_distance_m}
        return {"mode": c.mode, "hand_distance": c.hand_distance_m, "kp": list(c.kp),
                "kv": list(c.kv), "ki": list(c.ki),
                **{k: v for k, v in shaping.items() if v is not None}}

    def _compare_dict(self) -> dict[str, dict[str, Any]]:
        """``[compare]``'s sub-tables, each with the keys given (empty ones left out)."""
        out: dict[str, dict[str, Any]] = {}
        for mode in ("tracking", "path_following"):
            h: CompareHandConfig = getattr(self.compare, mode)
            keys = {"hand_distance": h.hand_distance_m, "kp": h.kp, "kv": h.kv, "ki": h.ki}
            given = {k: list(v) if isinstance(v, tuple) else v for k, v in keys.items()
                     if v is not None}
            if given:
                out[mode] = given
        i = self.compare.ilos
        ilos = {"lookahead": i.lookahead_m, "sigma": i.sigma_m_s, "surge_gain": i.surge_gain_1_s,
                "heading_gain": i.heading_gain_1_s2, "yaw_rate_gain": i.yaw_rate_gain_1_s}
        if any(v is not None for v in ilos.values()):
            out["ilos"] = {k: v for k, v in ilos.items() if v is not None}
        return out

    def _optional_tables(self) -> dict[str, dict[str, Any]]:
        """``[actuators]``, ``[plant]``, ``[noise]``: written only where they differ from the
        default (no limits, the plant is the model, no noise)."""
        out: dict[str, dict[str, Any]] = {}
        a = self.actuators
        if a != ActuatorsConfig():
            out["actuators"] = {
                **({"thrust": list(a.thrust_n)} if a.thrust_n is not None else {}),
                **({"rudder_deg": list(a.rudder_deg)} if a.rudder_deg is not None else {}),
                "anti_windup": a.anti_windup,
                **{k: v for k in ("thrust_rate_n_s", "rudder_rate_deg_s", "thrust_time_constant_s",
                                  "rudder_time_constant_s") if (v := getattr(a, k)) is not None},
            }
        p = self.plant
        if p != PlantConfig():
            out["plant"] = {"quadratic_damping": list(p.quadratic_damping),
                            "mass_scale": p.mass_scale, "damping_scale": p.damping_scale,
                            "rudder_lift": p.rudder_lift}
        n = self.noise
        if n != NoiseConfig():
            out["noise"] = {"position_m": n.position_m, "heading_deg": n.heading_deg,
                            "speed_m_s": n.speed_m_s, "yaw_rate_deg_s": n.yaw_rate_deg_s,
                            "seed": n.seed}
        nav = self.navigation
        if nav != NavigationConfig():
            out["navigation"] = {k: v for k, v in asdict(nav).items() if v is not None}
        compare = self._compare_dict()
        if compare:
            out["compare"] = compare
        return out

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
            **({"description": self.description} if self.description else {}),
            "vessel": vessel,
            "controller": self._controller_dict(),
            "trajectory": self._trajectory_dict(),
            "current": self._current_dict(),
            "initial": initial,
            "simulation": {
                "dt": self.simulation.dt_s,
                "duration": self.simulation.duration_s,
                "sampling": self.simulation.sampling,
                **({"record_every": self.simulation.record_every}
                   if self.simulation.record_every != 1 else {}),
            },
            **self._optional_tables(),
        }

    def to_toml_str(self) -> str:
        """TOML text that :meth:`from_toml_str` reads back to an equal Scenario."""
        data = self.to_dict()
        lines = [f"{key} = {_toml_value(data.pop(key))}"
                 for key in [k for k, v in data.items() if not isinstance(v, dict)]]
        for table, values in data.items():
            inner = {k: v for k, v in values.items() if isinstance(v, dict)}
            if len(inner) < len(values):
                lines.append("")
                lines.append(f"[{table}]")
                lines.extend(f"{key} = {_toml_value(value)}" for key, value in values.items()
                             if key not in inner)
            for sub, sub_values in inner.items():  # [compare.tracking], ...
                lines.append("")
                lines.append(f"[{table}.{sub}]")
                lines.extend(f"{key} = {_toml_value(value)}" for key, value in sub_values.items())
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ native side
    def _fail(self, table: str, err: Exception) -> NoReturn:
        raise ScenarioError(f"{self.source}: [{table}]: {err}", source=self.source,
                            table=table) from err

    def build(self, world: World | None = None
              ) -> tuple[Vessel, Controller | IlosController, Simulator]:
        """Native objects for this scenario: the vessel the controller believes, the controller
        (an IlosController for ``mode = "ilos"``) and the simulator, flown in ``world`` (default
        :meth:`world`: ``[current]``, ``[actuators]``, ``[noise]``, ``[plant]``'s quadratic
        damping and rudder lift, the waypoints of ``[trajectory]``; a caller that builds many
        scenarios of one world, as a sweep does, passes the World it built once). Errors of
        the native constructors (ModelError, ConfigError) become a ScenarioError naming the
        table, chained to the original."""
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
        trajectory = self.trajectory
        try:
            if isinstance(trajectory, (CircleConfig, SplineConfig)):
                # The simulator flies the curve of the World's path; the controller's own line
                # is then only where it starts: the tangent at the path's start.
                line = native.Line(trajectory.start_m, trajectory.course_rad,
                                   trajectory.speed_m_s)
            elif isinstance(trajectory, WaypointsConfig):
                # The controller starts on the first leg; the simulator switches legs (or, with
                # turn_radius, flies the rounded path from the first leg's tangent).
                (x0, y0), (x1, y1) = trajectory.points_m[0], trajectory.points_m[1]
                line = native.Line(trajectory.points_m[0], math.atan2(y1 - y0, x1 - x0),
                                   trajectory.speeds_m_s[0], t0_s=trajectory.t0_s)
            else:
                line = native.Line(trajectory.start_m, trajectory.course_rad,
                                   trajectory.speed_m_s)
        except native.HandposError as err:
            self._fail("trajectory", err)
        plant = self.plant
        try:
            plant_vessel = vessel
            if (plant.mass_scale, plant.damping_scale) != (1.0, 1.0):
                plant_vessel = vessel.scaled(plant.mass_scale, plant.damping_scale)
        except native.HandposError as err:
            self._fail("plant", err)
        c = self.controller
        controller: Controller | IlosController
        try:
            if isinstance(c, IlosConfig):
                controller = native.IlosController(
                    vessel, line, lookahead_m=c.lookahead_m, sigma_m_s=c.sigma_m_s,
                    surge_gain_1_s=c.surge_gain_1_s, heading_gain_1_s2=c.heading_gain_1_s2,
                    yaw_rate_gain_1_s=c.yaw_rate_gain_1_s)
            else:
                controller = native.Controller(
                    vessel, line, c.hand_distance_m, c.kp, c.kv, c.ki, mode=c.mode,
                    **c.approach_kwargs()
                )
        except native.HandposError as err:
            self._fail("controller", err)
        state = self._initial_state(c.hand_distance_m)
        if world is None:
            world = self.world()
        try:
            simulator = native.Simulator(plant_vessel, controller, world, state,
                                         self.simulation.dt_s,
                                         sampling=self.simulation.sampling)
        except native.HandposError as err:
            self._fail_simulator(err)
        return vessel, controller, simulator

    def world(self) -> World:
        """The native World of this scenario: the current of ``[current]``, the limits of
        ``[actuators]``, ``[noise]``, ``[plant]``'s quadratic damping and rudder lift and the
        waypoints of ``[trajectory]`` (what the simulator flies in besides the vessel, the
        controller, the start and the step). A bad part is a ScenarioError naming its table."""
        from handpos import _handpos as native

        current, parts = self._world_parts()
        try:
            return native.World(current, **parts)
        except native.HandposError as err:
            self._fail_simulator(err)

    def _world_parts(self) -> tuple[Vec2, dict[str, Any]]:
        """The arguments of :meth:`world`'s ``World(current_m_s, **parts)``, plain values only
        (equal arguments, equal worlds: a sweep keys the worlds it built by them)."""
        world: dict[str, Any] = {"rudder_lift": self.plant.rudder_lift}
        trajectory = self.trajectory
        curve = curve_of(trajectory)
        if curve is not None:
            world["path"] = curve
        elif isinstance(trajectory, WaypointsConfig):
            world["waypoints"] = {"points_m": [list(p) for p in trajectory.points_m],
                                  "speeds_m_s": list(trajectory.speeds_m_s),
                                  "t0_s": trajectory.t0_s,
                                  "switch_distance_m": trajectory.switch_distance_m}
        if any(v != 0.0 for v in self.plant.quadratic_damping):
            world["quadratic_damping"] = list(self.plant.quadratic_damping)
        actuators = self.actuators
        if actuators.limited:
            unlimited = [-_UNLIMITED, _UNLIMITED]  # an input the table leaves out
            world["limits"] = {
                "thrust_n": list(actuators.thrust_n) if actuators.thrust_n else unlimited,
                "rudder_rad": list(actuators.rudder_rad) if actuators.rudder_rad else unlimited,
            }
        if actuators.dynamics is not None:
            world["actuator_dynamics"] = actuators.dynamics
        if actuators.limited or actuators.dynamics is not None:
            world["anti_windup"] = actuators.anti_windup
        current = self.current
        if isinstance(current, GaussMarkovCurrentConfig):
            world["current_drift"] = {"time_constant_s": current.time_constant_s,
                                      "speed_sigma_m_s": current.speed_sigma_m_s,
                                      "direction_sigma_rad": current.direction_sigma_rad,
                                      "seed": current.seed}
        noise = self.noise
        if noise.active:
            world["noise"] = {"position_m": noise.position_m, "heading_rad": noise.heading_rad,
                              "speed_m_s": noise.speed_m_s, "yaw_rate_rad_s": noise.yaw_rate_rad_s,
                              "seed": noise.seed}
        nav = self.navigation
        if nav.filter != "none":
            sigmas = {"position_sigma_m": nav.position_sigma_m,
                      "heading_sigma_rad": _radians(nav.heading_sigma_deg),
                      "speed_sigma_m_s": nav.speed_sigma_m_s,
                      "yaw_rate_sigma_rad_s": _radians(nav.yaw_rate_sigma_deg_s)}
            world["navigation"] = {
                "filter": nav.filter,
                "speed_walk_m_s_per_sqrt_s": nav.speed_walk_m_s_per_sqrt_s,
                "yaw_rate_walk_rad_s_per_sqrt_s": math.radians(nav.yaw_rate_walk_deg_s_per_sqrt_s),
                "current_walk_m_s_per_sqrt_s": nav.current_walk_m_s_per_sqrt_s,
                "acceleration_walk_m_s2_per_sqrt_s": nav.acceleration_walk_m_s2_per_sqrt_s,
                "yaw_acceleration_walk_rad_s2_per_sqrt_s":
                    math.radians(nav.yaw_acceleration_walk_deg_s2_per_sqrt_s),
                "initial_current_sigma_m_s": nav.initial_current_sigma_m_s,
                **{k: v for k, v in sigmas.items() if v is not None},
            }
        return self.current.velocity_m_s, world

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
        if curve_of(self.trajectory) is not None and "sampling" not in message:
            # What the core refuses of the controller on a curve: gains that differ along and
            # across in tracking ("curved path tracking: k_py - k_px"), the getting under way.
            gains = [k for k, w in (("kp", "k_p"), ("kv", "k_v"), ("ki", "k_I")) if w in message]
            if "curved path" in message and (gains or "approach" in message):
                gain = gains[0] if gains else None
                raise ScenarioError(
                    f"{self.source}: [controller]{'' if gain is None else ' ' + gain}: {message}",
                    source=self.source, table="controller", key=gain) from err
            if any(w in message for w in _PATH_WORDS):
                self._fail_path(err)
        # The world's parts, by the words the native messages name them with.
        for words, table in (
            (("waypoint", "switch distance", "leg "), "trajectory"),
            # "navigation noise ..." is [noise]'s; the filter's messages say "navigation".
            (("noise",), "noise"),
            (("navigation",), "navigation"),
            (("limits", "actuator", "rate limit", "thrust time constant", "rudder time constant"),
             "actuators"),
            (("X_uu", "Y_vv", "N_rr", "rudder_lift", "quadratic"), "plant"),
            (("current ", "current_drift"), "current"),
        ):
            if any(w in message for w in words):
                self._fail(table, err)
        self._fail("simulation", err)

    def _fail_path(self, err: Exception) -> NoReturn:
        """A native error of the curved path of ``[trajectory]`` under the key it concerns
        (by the words of the message: the core's "corner turn radius (m) ... at index 2", the
        binding's ``path["radius_m"] ...``); a point by its index where the message gives one."""
        message = str(err)
        kind = self.trajectory.kind
        for words, key in _PATH_KEYS[kind]:
            if any(w in message for w in words):
                index = ""
                found = re.search(r"at index (\d+)", message)
                if key == "points" and found:
                    index = f"[{found.group(1)}]"
                raise ScenarioError(f"{self.source}: [trajectory] {key}{index}: {message}",
                                    source=self.source, table="trajectory", key=key) from err
        self._fail("trajectory", err)

    def check(self, *, preflight_s: float | None = None) -> ConditionReport:
        """Conditions of Theorem 1 / Corollary 1 (of the ILOS theorem for ``mode = "ilos"``)
        and the predicted steady state, in the mean current; the sampled loop at
        ``[simulation] dt`` with this vessel, plant and sampling (``sampled_loop``; in hold
        sampling also the outer loop's ``sampled_x``, ``sampled_y``); with ``[actuators]``
        limits the steady thrust and rudder against them (``steady_thrust_within_limits``,
        ``steady_rudder_within_limits``; the thrust from the plant's drag, quadratic damping
        included); and the start flown for ``preflight_s`` (default 60 s,
        :data:`handpos._running.PREFLIGHT_S`, or the whole run if shorter) in this world,
        limits and noise included (``preflight_envelope``, ``preflight_inputs``; what it saw
        under ``preflight``): the report ``summary.json`` holds.

        ``legs`` holds one entry per leg (one for a line): ``leg``, ``start_m``, ``end_m``,
        ``course_deg``, ``speed_m_s``, ``ok``, and that leg's ``conditions``,
        ``steady_state`` and ``eq13_max_speed_m_s``. On a waypoint path ``ok`` is every leg's,
        each condition of ``conditions`` is the one of the first leg it fails on (leg 0's if
        it holds on all), with its ``leg`` (a leg's sampled loop is its controller's, on the
        vessel's model), and ``steady_state`` is leg 0's (its ``leg`` says so)."""
        from handpos import _handpos as native

        model, controller, simulator = self.build()
        if preflight_s is None:
            preflight_s = preflight_duration_s(self.simulation.duration_s, self.simulation.dt_s)
        flown = cast("ConditionReport", dict(simulator.check(preflight_s=preflight_s)))
        plant = simulator.vessel
        trajectory = self.trajectory
        curve = curve_of(trajectory)
        if curve is not None:
            return self._check_curve(flown, model, controller, curve)
        if not isinstance(trajectory, WaypointsConfig):
            # A line: the simulator's own check.
            return cast("ConditionReport", with_line_entry(flown, controller.line))
        legs: list[ConditionReport] = []
        points = trajectory.points_m
        for i in range(len(points) - 1):
            (x0, y0), (x1, y1) = points[i], points[i + 1]
            on_leg = copy.deepcopy(controller)
            on_leg.set_line(native.Line(points[i], math.atan2(y1 - y0, x1 - x0),
                                        trajectory.speeds_m_s[i], t0_s=trajectory.t0_s),
                            trajectory.t0_s)
            legs.append(self._check(on_leg, plant))
        report = cast("ConditionReport", dict(legs[0]))
        merged: list[Condition] = []
        for j in range(len(legs[0]["conditions"])):
            leg = next((i for i, r in enumerate(legs) if not r["conditions"][j]["holds"]), 0)
            condition = cast("Condition", dict(legs[leg]["conditions"][j]))
            condition["leg"] = leg
            merged.append(condition)
        preflight = [c for c in flown["conditions"] if str(c["name"]).startswith("preflight")]
        report["conditions"] = merged + preflight
        report["ok"] = all(r["ok"] for r in legs) and all(c["holds"] for c in preflight)
        report["preflight"] = flown.get("preflight")  # type: ignore[typeddict-unknown-key]
        report["steady_state"] = {**legs[0]["steady_state"], "leg": 0}
        report["legs"] = [
            leg_entry(i, points[i], points[i + 1], math.degrees(math.atan2(
                points[i + 1][1] - points[i][1], points[i + 1][0] - points[i][0])),
                trajectory.speeds_m_s[i], r) for i, r in enumerate(legs)]
        return report

    def _check_curve(self, flown: Mapping[str, Any], model: Vessel,
                     controller: Controller | IlosController,
                     curve: Mapping[str, Any]) -> ConditionReport:
        """The check of a curved path: the simulator's own (the theorem's conditions on the
        path's tangent at the start, the sampled loop, the steady inputs there, the pre-flight)
        and the turn conditions of every piece (``handpos._handpos.turn_conditions``: the yaw
        rate and the thrust a turn needs against the limits, the hand distance against the
        radius, the heading's zero dynamics on the turn, and in path following the start's tube).
        ``conditions`` holds each turn condition once, on the first piece it fails on, else on
        the tightest piece (its ``piece``, ``piece_kind``, ``s_start_m``, ``length_m`` say which);
        ``turns`` holds them all, piece by piece."""
        from handpos import _handpos as native

        report = with_line_entry(flown, controller.line)
        mode = self.controller.mode
        if mode == "ilos":
            # The turn conditions are derived for the hand position l > 0 ahead of the pivot
            # (its steady turn, the heading left free with h on the turn); ILOS steers the pivot
            # itself, and has none here: the report says so instead of failing.
            report["turns"] = []
            report["turns_note"] = ("no turn conditions for ILOS: they are derived for the hand "
                                    "position (l > 0), ILOS steers the pivot")
            return cast("ConditionReport", report)
        start_m = None
        if mode != "tracking":
            # The point path following projects: h.
            start = self.initial.state(controller.hand_distance_m)
            l_m = controller.hand_distance_m
            start_m = [start[0] + l_m * math.cos(start[2]), start[1] + l_m * math.sin(start[2])]
        a = self.actuators
        turns = native.turn_conditions(
            model, curve["path"], curve["speed_m_s"], controller.hand_distance_m,
            rudder_limits_rad=a.rudder_rad, thrust_limits_n=a.thrust_n, start_position_m=start_m,
            mode="tracking" if mode == "tracking" else "path_following")
        # The tightest piece: the smallest radius (turn_hand_distance's value is the piece's R).
        radii = {t["piece"]: t["value"] for t in turns if t["name"] == "turn_hand_distance"}
        tightest = min(radii, key=lambda piece: radii[piece]) if radii else None
        merged: list[dict[str, Any]] = []
        for name in dict.fromkeys(t["name"] for t in turns):
            of_name = [t for t in turns if t["name"] == name]
            failing = [t for t in of_name if not t["holds"]]
            on_tightest = [t for t in of_name if t["piece"] == tightest] or of_name
            merged.append(dict(failing[0] if failing else on_tightest[0]))
        report["conditions"] = list(report["conditions"]) + merged
        report["ok"] = bool(report["ok"]) and all(t["holds"] for t in turns)
        report["turns"] = [dict(t) for t in turns]
        return cast("ConditionReport", report)

    def _check(self, controller: Controller | IlosController, plant: Vessel | None = None
               ) -> ConditionReport:
        """``controller.check`` in this scenario's mean current, at its step (hold sampling),
        against its actuator limits (the steady thrust from ``plant``, the simulated vessel,
        and [plant]'s quadratic damping)."""
        dt_s = self.simulation.dt_s if self.simulation.sampling == "hold" else None
        return controller.check(self.current.velocity_m_s, dt_s=dt_s, **self._steady_inputs(plant))

    def _steady_inputs(self, plant: Vessel | None) -> dict[str, Any]:
        """The keyword arguments of ``check`` that add the steady inputs against the limits:
        none without ``[actuators]`` limits."""
        actuators = self.actuators
        if not actuators.limited:
            return {}
        out: dict[str, Any] = {"limits": {"thrust_n": actuators.thrust_n,
                                          "rudder_rad": actuators.rudder_rad},
                               "plant_vessel": plant}
        if any(v != 0.0 for v in self.plant.quadratic_damping):
            out["quadratic_damping"] = list(self.plant.quadratic_damping)
        return out

    def run(self, progress: Callable[[float], object] | None = None) -> Result:
        """Simulate ``[simulation] duration`` and return the recorded Result (every
        ``record_every``-th step and the last).

        One native call records straight into the Result's arrays; ``progress(fraction)`` is
        called about every 0.1 s. Ctrl-C stops cleanly (``result.interrupted``, the data so
        far kept); a DivergenceError keeps its partial data (``result.diverged``,
        ``result.error``). Other errors, and exceptions of ``progress``, propagate."""
        _, _, simulator = self.build()
        trajectory = self.trajectory
        curve = curve_of(trajectory)
        # A curved path (rounded corners too) is one reference, without legs: its path dict
        # goes into the summary, and the simulator's check is its report.
        waypoints = (trajectory.points_m if isinstance(trajectory, WaypointsConfig)
                     and curve is None else None)
        plant = simulator.vessel
        return simulate(simulator, self.simulation.duration_s, name=self.name,
                        record_every=self.simulation.record_every, progress=progress,
                        thrust_limits_n=self.actuators.thrust_n,
                        rudder_limits_rad=self.actuators.rudder_rad, waypoints_m=waypoints,
                        check=lambda sim, preflight: (
                            with_preflight(self._check(sim.controller, plant), preflight)
                            if waypoints is not None else
                            with_line_entry(with_preflight(sim.check(), preflight),
                                            sim.controller.line)),
                        path=None if curve is None else curve["path"])
