"""The scenario schema, declared once as pydantic models.

Everything about a key lives here: its type, its range, its default and its description.
From these models come the checks of :meth:`handpos.Scenario.from_dict`, the messages of its
:class:`~handpos.ScenarioError` (:func:`scenario_error` turns pydantic's errors into "file:
[table] key: problem", with "did you mean" for a misspelt key) and the JSON Schema shipped as
``handpos/scenario.schema.json`` (:func:`json_schema`), with which editors validate scenario
files. :mod:`handpos.scenario` turns a validated :class:`ScenarioModel` into its frozen
dataclasses.

Units are SI; a key ending in ``_deg`` is in degrees. Numbers are finite (no nan, no inf) and a
boolean is not a number; counts and seeds are whole numbers (an integer, not ``2.0``).
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
    ValidationError,
    model_validator,
)
from pydantic.json_schema import SkipJsonSchema
from pydantic_core import PydanticCustomError

__all__ = ["HAND_POSITION_KEYS", "ILOS_DEFAULTS", "ILOS_KEYS", "MAX_STEPS", "ScenarioModel",
           "json_schema", "scenario_error"]

MAX_STEPS = 5_000_000
"""Refuse runs that record more than this many samples (about 0.2 kB each)."""
MAX_SEED = 2**64 - 1
MAX_PATH_POINTS = 64
"""The most points of a curved path (a spline, waypoints with rounded corners): the core's
``handpos_core::path::MAX_PATH_POINTS``, which keeps the path without allocation."""


# ------------------------------------------------------------------------------ leaf types
def _real(value: object) -> object:
    """Any real number but a bool as a float (an int too large for one as +-inf, which the
    finiteness check then refuses); anything else unchanged, for the strict type to refuse."""
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, float)):
        try:
            return float(value)
        except OverflowError:
            return math.inf if value > 0 else -math.inf  # type: ignore[operator]
    return value


def _array(value: object) -> object:
    """A list as a tuple (TOML arrays are lists); the strict tuple refuses anything else."""
    return tuple(value) if isinstance(value, list) else value


# The constraints come before the BeforeValidator so that they apply to the float itself, and
# show in the JSON Schema as minimum / exclusiveMinimum / maxItems ...
Number = Annotated[float, Strict(), AllowInfNan(False), BeforeValidator(_real)]
Positive = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0), BeforeValidator(_real)]
NonNegative = Annotated[float, Strict(), AllowInfNan(False), Field(ge=0), BeforeValidator(_real)]
NonPositive = Annotated[float, Strict(), AllowInfNan(False), Field(le=0), BeforeValidator(_real)]
Count = Annotated[int, Strict(), Field(ge=1)]
Seed = Annotated[int, Strict(), Field(ge=0, le=MAX_SEED)]
Bool = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]

Vec2 = Annotated[tuple[Number, Number], Strict(), BeforeValidator(_array)]
Vec3 = Annotated[tuple[Number, Number, Number], Strict(), BeforeValidator(_array)]
PositiveVec2 = Annotated[tuple[Positive, Positive], Strict(), BeforeValidator(_array)]
NonPositiveVec3 = Annotated[tuple[NonPositive, NonPositive, NonPositive], Strict(),
                            BeforeValidator(_array)]
Matrix3 = Annotated[tuple[Vec3, Vec3, Vec3], Strict(), BeforeValidator(_array)]
Matrix32 = Annotated[tuple[Vec2, Vec2, Vec2], Strict(), BeforeValidator(_array)]
Points = Annotated[tuple[Vec2, ...], Strict(), Field(min_length=2), BeforeValidator(_array)]
Speeds = Annotated[tuple[Positive, ...], Strict(), Field(min_length=1), BeforeValidator(_array)]


def _problem(key: str | None, problem: str) -> PydanticCustomError:
    """A check across keys of one table; ``key`` (with an index, "points[2]") is the key the
    message names, None for the table."""
    return PydanticCustomError("scenario", "{problem}", {"key": key, "problem": problem})


def _one_of(*keys: str) -> dict[str, Any]:
    """JSON Schema: exactly one of ``keys`` is given."""
    return {"oneOf": [{"required": [key]} for key in keys]}


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------------------ tables
class VesselModel(_Table):
    """The model of eq. (2): a preset, or the three matrices (and the frame they are about)."""

    model_config = ConfigDict(json_schema_extra={"oneOf": [
        {"required": ["preset"],
         "not": {"anyOf": [{"required": [k]} for k in ("mass", "damping", "actuation", "frame")]}},
        {"required": ["mass", "damping", "actuation"], "not": {"required": ["preset"]}},
    ]})

    preset: Literal["lauv"] | SkipJsonSchema[None] = Field(
        default=None, description='A packaged vessel: "lauv", the LAUV of the paper\'s Sec. VII, moved '
        "to its pivot point. Not with mass, damping, actuation or frame.")
    mass: Matrix3 | SkipJsonSchema[None] = Field(
        default=None, description="Mass matrix M, rigid body and added mass, 3x3 over (surge, sway, "
        "yaw) [kg, kg m, kg m^2].")
    damping: Matrix3 | SkipJsonSchema[None] = Field(
        default=None, description="Linear damping matrix D, 3x3 [kg/s, kg m/s, kg m^2/s].")
    actuation: Matrix32 | SkipJsonSchema[None] = Field(
        default=None, description="Actuation matrix B, 3x2: columns thrust [N] and rudder [rad].")
    frame: Literal["centre", "pivot"] | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": "centre"},
        description='The origin the matrices are about: "centre" (any point on the centre '
        'line; moved to the pivot point) or "pivot" (already about the pivot point).')

    @model_validator(mode="after")
    def _preset_or_matrices(self) -> VesselModel:
        matrices = [k for k in ("mass", "damping", "actuation") if getattr(self, k) is not None]
        if self.preset is not None:
            if matrices:
                raise _problem("preset", f"cannot be combined with {', '.join(matrices)} "
                                         "(give either a preset or the three matrices)")
            if self.frame is not None:
                raise _problem("frame", "applies to explicit matrices only, not to a preset")
            return self
        if not matrices:
            raise _problem(None, "give either preset or mass, damping and actuation")
        for key in ("mass", "damping", "actuation"):
            if getattr(self, key) is None:
                raise _problem(key, "missing required key")
        return self


HAND_POSITION_KEYS: tuple[str, ...] = ("hand_distance", "kp", "kv", "ki")
"""The keys of ``[controller]`` in the hand-position modes (tracking, path_following)."""
#: The optional keys of the outer loop's shaping for getting under way (hand-position modes).
UNDERWAY_KEYS: tuple[str, ...] = ("steerage_speed", "approach_speed", "wait_distance")
ILOS_KEYS: tuple[str, ...] = ("lookahead", "sigma", "surge_gain", "heading_gain", "yaw_rate_gain")
"""The keys of ``[controller]`` with ``mode = "ilos"``."""
ILOS_DEFAULTS: dict[str, float] = {"lookahead": 4.0, "sigma": 0.5, "surge_gain": 0.5,
                                   "heading_gain": 1.0, "yaw_rate_gain": 2.0}
"""The ILOS gains a scenario leaves out: the core's ``IlosGains::lauv`` (Delta and sigma from
LSTS DUNE's ``etc/auv/control.ini``; a critically damped yaw loop at 1 rad/s)."""
_HAND_MODES = ("tracking", "path_following")


def _ilos_field(key: str, description: str) -> Any:
    return Field(default=None, json_schema_extra={"default": ILOS_DEFAULTS[key]},
                 description=f"{description} Default {ILOS_DEFAULTS[key]:g}. Only with "
                 'mode = "ilos".')


_HAND_SCHEMA: dict[str, Any] = {
    "hand_distance": "l [m], > 0: the hand position h = p + l (cos psi, sin psi) ahead of the "
    "pivot point.",
    "kp": "Proportional gains [along, cross] [1/s^2], > 0.",
    "kv": "Velocity gains [along, cross] [1/s], > 0.",
    "ki": "Integral gains [along, cross] [1/s^3], > 0; the integral states estimate the "
    "current.",
}
_ILOS_SCHEMA: dict[str, str] = {
    "lookahead": "Delta [m], > 0: the lookahead distance of ILOS guidance, psi_d = chi - "
    "atan((y_e + sigma y_int) / Delta).",
    "sigma": "sigma [m/s], > 0: the integral gain of ILOS guidance (sigma y_int is the "
    "lookahead's lateral offset, which learns the current across the line).",
    "surge_gain": "k_u [1/s], > 0: the surge loop, u_r' = -k_u (u_r - u_d).",
    "heading_gain": "k_psi [1/s^2], > 0: the heading gain of the yaw loop.",
    "yaw_rate_gain": "k_r [1/s], > 0: the yaw-rate gain of the yaw loop.",
}


class ControllerModel(_Table):
    """The outer loop: eq. (12) (tracking) or eq. (34) (path following) with their gains, or
    integral line-of-sight path following (ILOS, the paper's reference [10]) with its own."""

    model_config = ConfigDict(json_schema_extra={"if": {
        "properties": {"mode": {"const": "ilos"}}, "required": ["mode"]},
        "then": {"not": {"anyOf": [{"required": [k]}
                                   for k in HAND_POSITION_KEYS + UNDERWAY_KEYS]}},
        "else": {"required": list(HAND_POSITION_KEYS),
                 "not": {"anyOf": [{"required": [k]} for k in ILOS_KEYS]}}})

    mode: Literal["tracking", "path_following", "ilos"] = Field(
        description='"tracking" (eq. 12: h follows a point moving along the reference), '
        '"path_following" (eq. 34: h follows the path at the reference speed) or "ilos" '
        "(integral line-of-sight path following of the pivot point: Borhaug et al. 2008, "
        "Caharija et al. 2016).")
    hand_distance: Positive | SkipJsonSchema[None] = Field(
        default=None, description=_HAND_SCHEMA["hand_distance"] + " Tracking and path "
        "following only (required there).")
    kp: PositiveVec2 | SkipJsonSchema[None] = Field(
        default=None, description=_HAND_SCHEMA["kp"] + " Tracking and path following only "
        "(required there).")
    kv: PositiveVec2 | SkipJsonSchema[None] = Field(
        default=None, description=_HAND_SCHEMA["kv"] + " Tracking and path following only "
        "(required there).")
    ki: PositiveVec2 | SkipJsonSchema[None] = Field(
        default=None, description=_HAND_SCHEMA["ki"] + " Tracking and path following only "
        "(required there).")
    steerage_speed: Positive | SkipJsonSchema[None] = Field(
        default=None, description="m/s. Getting under way from any start (crate::approach of "
        "the core): the least speed along the heading the outer loop asks of h, so that a "
        "demand pointing astern turns the vehicle instead of asking a propeller that does not "
        "reverse for thrust astern, and the fins keep the speed they steer with. Giving it "
        "turns the shaping on (off by default: the paper's law). A third to a half of the "
        "line's speed; below |[u_d, 0] - V| so that it is inactive at the steady state.")
    approach_speed: Positive | SkipJsonSchema[None] = Field(
        default=None, description="m/s. With steerage_speed: the largest magnitude of the "
        "outer loop's velocity correction (k_p e + k_I int e) / k_v, how fast h closes on its "
        "reference. Default: the line's speed. Must exceed the current's speed (the integral "
        "term's share of the correction is the current estimate).")
    wait_distance: Positive | SkipJsonSchema[None] = Field(
        default=None, description="m. With steerage_speed, tracking: the reference slows when "
        "h is more than this behind it (or off the line) and stops at twice this distance, "
        "instead of running away from a vehicle that cannot keep up; the run reports the "
        "delay (schedule_delay). Default: the reference never waits.")
    lookahead: Positive | SkipJsonSchema[None] = _ilos_field("lookahead", _ILOS_SCHEMA["lookahead"])
    sigma: Positive | SkipJsonSchema[None] = _ilos_field("sigma", _ILOS_SCHEMA["sigma"])
    surge_gain: Positive | SkipJsonSchema[None] = _ilos_field("surge_gain",
                                                              _ILOS_SCHEMA["surge_gain"])
    heading_gain: Positive | SkipJsonSchema[None] = _ilos_field("heading_gain",
                                                                _ILOS_SCHEMA["heading_gain"])
    yaw_rate_gain: Positive | SkipJsonSchema[None] = _ilos_field("yaw_rate_gain",
                                                                 _ILOS_SCHEMA["yaw_rate_gain"])

    @model_validator(mode="after")
    def _keys_of_the_mode(self) -> ControllerModel:
        given = self.model_fields_set
        if self.mode == "ilos":
            for key in HAND_POSITION_KEYS + UNDERWAY_KEYS:
                if key in given:
                    raise _problem(key, "belongs to the hand-position modes (mode = "
                                        '"tracking" or "path_following"), not to mode = "ilos" '
                                        f"(ILOS keys: {', '.join(ILOS_KEYS)})")
            return self
        for key in ILOS_KEYS:
            if key in given:
                raise _problem(key, 'belongs to mode = "ilos", not to the hand-position mode '
                                    f"{self.mode!r} (its keys: {', '.join(HAND_POSITION_KEYS)})")
        for key in HAND_POSITION_KEYS:
            if getattr(self, key) is None:
                raise _problem(key, "missing required key")
        for key in UNDERWAY_KEYS[1:]:
            if key in given and self.steerage_speed is None:
                raise _problem(key, "needs steerage_speed (the shaping for getting under way "
                                    "is on only with it)")
        if "wait_distance" in given and self.mode != "tracking":
            raise _problem("wait_distance", 'is for mode = "tracking" (a path-following '
                                            "reference has no schedule to wait on)")
        return self


class CompareHandModel(_Table):
    """The gains `handpos compare` flies a hand-position controller with; a key left out is
    the default: the scenario's own [controller] value for its own mode, else the paper's
    (hand_distance 1, kp [0.5, 0.5], kv [10, 10], ki [0.007, 0.007])."""

    hand_distance: Positive | SkipJsonSchema[None] = Field(
        default=None, description=_HAND_SCHEMA["hand_distance"])
    kp: PositiveVec2 | SkipJsonSchema[None] = Field(default=None, description=_HAND_SCHEMA["kp"])
    kv: PositiveVec2 | SkipJsonSchema[None] = Field(default=None, description=_HAND_SCHEMA["kv"])
    ki: PositiveVec2 | SkipJsonSchema[None] = Field(default=None, description=_HAND_SCHEMA["ki"])


class CompareIlosModel(_Table):
    """The gains `handpos compare` flies ILOS with; a key left out is the scenario's own
    [controller] value when it is an ILOS scenario, else the default (lookahead 4, sigma 0.5,
    surge_gain 0.5, heading_gain 1, yaw_rate_gain 2)."""

    lookahead: Positive | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": ILOS_DEFAULTS["lookahead"]},
        description=_ILOS_SCHEMA["lookahead"])
    sigma: Positive | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": ILOS_DEFAULTS["sigma"]},
        description=_ILOS_SCHEMA["sigma"])
    surge_gain: Positive | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": ILOS_DEFAULTS["surge_gain"]},
        description=_ILOS_SCHEMA["surge_gain"])
    heading_gain: Positive | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": ILOS_DEFAULTS["heading_gain"]},
        description=_ILOS_SCHEMA["heading_gain"])
    yaw_rate_gain: Positive | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra={"default": ILOS_DEFAULTS["yaw_rate_gain"]},
        description=_ILOS_SCHEMA["yaw_rate_gain"])


class CompareModel(_Table):
    """What `handpos compare` flies: the gains of each of its three controllers (hand-position
    tracking, hand-position path following, ILOS). Optional; ignored by `handpos run`."""

    tracking: CompareHandModel = Field(default=CompareHandModel(),
                                       description=CompareHandModel.__doc__)
    path_following: CompareHandModel = Field(default=CompareHandModel(),
                                             description=CompareHandModel.__doc__)
    ilos: CompareIlosModel = Field(default=CompareIlosModel(), description=CompareIlosModel.__doc__)


class LineModel(_Table):
    """A straight line: start + speed t (cos course, sin course)."""

    kind: Literal["line"] = Field(description='"line": a straight line.')
    start: Vec2 = Field(default=(0.0, 0.0), description="[x, y] [m, NED]: the reference at t = 0.")
    course_deg: Number = Field(default=0.0, description="Course of the line [deg], from north (x) "
                               "towards east (y).")
    speed: Positive = Field(description="u_d [m/s], > 0: the reference speed.")


class WaypointsModel(_Table):
    """Straight legs through points, each at its speed."""

    model_config = ConfigDict(json_schema_extra=_one_of("speed", "speeds"))

    kind: Literal["waypoints"] = Field(description='"waypoints": legs between points.')
    points: Points = Field(
        description="[[x, y], ...] [m, NED]: at least 2 points, consecutive ones distinct.")
    speed: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[m/s], > 0: the speed on every leg. Give speed or speeds.")
    speeds: Speeds | SkipJsonSchema[None] = Field(
        default=None, description="[m/s], each > 0: one speed per leg (one fewer than points). Give "
        "speed or speeds.")
    switch_distance: NonNegative = Field(
        default=0.0, description="[m], >= 0: in path following a leg ends when h's along-track "
        "coordinate reaches the leg's length minus this.")
    t0: Number = Field(default=0.0, description="[s]: the time the reference is at the first point.")
    turn_radius: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[m], > 0: round every corner by an arc of this radius tangent "
        "to both legs, flown as one curved path at speed (not with speeds or switch_distance); "
        "its tangent length R tan(|turn|/2) must fit in half of each adjacent leg. Default: "
        "sharp corners, the legs switched one after the other.")

    @model_validator(mode="after")
    def _legs(self) -> WaypointsModel:
        legs = len(self.points) - 1
        for i in range(1, len(self.points)):
            if self.points[i] == self.points[i - 1]:
                raise _problem(f"points[{i}]", f"equals points[{i - 1}] "
                                               "(consecutive points must be distinct)")
        if self.speed is not None and self.speeds is not None:
            raise _problem("speeds", "cannot be combined with speed (give one of them)")
        if self.speed is None and self.speeds is None:
            raise _problem("speed", "missing required key (or give speeds, one per leg)")
        if self.speeds is not None and len(self.speeds) != legs:
            raise _problem("speeds", f"expected {legs} speeds (one per leg of the "
                                     f"{len(self.points)} points), got {len(self.speeds)}")
        if self.turn_radius is not None:
            # A rounded path is one curve with one reference speed, and no legs to switch.
            if self.speeds is not None:
                raise _problem("speeds", "cannot be combined with turn_radius (a path with "
                                         "rounded corners has one speed: give speed)")
            if "switch_distance" in self.model_fields_set:
                raise _problem("switch_distance", "cannot be combined with turn_radius (a path "
                                                  "with rounded corners has no legs to switch)")
            _path_points(self.points)
            _turn_fits(self.points, self.turn_radius)
        return self


def _path_points(points: Sequence[tuple[float, float]]) -> None:
    """A curved path's points: at most :data:`MAX_PATH_POINTS`."""
    if len(points) > MAX_PATH_POINTS:
        raise _problem("points", f"at most {MAX_PATH_POINTS} points on a curved path, got "
                                 f"{len(points)}")


def _turn_fits(points: Sequence[tuple[float, float]], radius_m: float) -> None:
    """Each inner corner of ``points`` rounded by an arc of ``radius_m`` tangent to both legs
    must fit: its tangent length ``R tan(|a|/2)`` (``a`` the turn, wrapped to (-pi, pi)) at
    most half of either adjacent leg, so that the arcs of two corners do not overlap (the
    core's ``RoundedWaypoints`` refuses the same; checked here so that the file's key and the
    corner are named when the file is read)."""
    for i in range(1, len(points) - 1):
        (x0, y0), (x1, y1), (x2, y2) = points[i - 1], points[i], points[i + 1]
        turn = math.remainder(math.atan2(y2 - y1, x2 - x1) - math.atan2(y1 - y0, x1 - x0),
                              math.tau)
        tangent = radius_m * math.tan(abs(turn) / 2.0)  # a reversal: about 1e16 R, never fits
        half = min(math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x1, y2 - y1)) / 2.0
        if not tangent <= half:
            raise _problem("turn_radius", (
                f"{radius_m!r} m does not fit at the corner points[{i}] (a turn of "
                f"{math.degrees(turn):.4g} deg): its arc's tangent length R tan(|turn|/2) = "
                f"{tangent:.4g} m exceeds half the shorter adjacent leg ({half:.4g} m)"))


class CircleModel(_Table):
    """A circle flown at constant speed: the reference starts at the position angle
    start_angle_deg about the centre (from north, clockwise seen from above) and goes round."""

    kind: Literal["circle"] = Field(description='"circle": a circle, lap after lap.')
    centre: Vec2 = Field(description="[x, y] [m, NED]: the centre.")
    radius: Positive = Field(description="[m], > 0: the radius.")
    speed: Positive = Field(description="u_d [m/s], > 0: the reference speed along the circle.")
    clockwise: Bool = Field(default=False, description="Clockwise seen from above with north "
                            "up (a starboard turn); default false (counter-clockwise, to port).")
    start_angle_deg: Number = Field(default=0.0, description="[deg]: where the reference "
                                    "starts on the circle, the position angle about the centre "
                                    "from north (x) towards east (y).")


class SplineModel(_Table):
    """A smooth Catmull-Rom spline through points, flown at constant speed along its arc."""

    kind: Literal["spline"] = Field(description='"spline": a smooth curve through points.')
    points: Points = Field(
        description="[[x, y], ...] [m, NED]: at least 2 points, consecutive ones distinct.")
    speed: Positive = Field(description="u_d [m/s], > 0: the reference speed along the spline.")
    catmull_rom: Literal["uniform", "centripetal", "chordal"] = Field(
        default="centripetal", description='The knot spacing: "centripetal" (the default: no '
        'cusps or self-intersections within a piece), "uniform" or "chordal".')

    @model_validator(mode="after")
    def _distinct(self) -> SplineModel:
        for i in range(1, len(self.points)):
            if self.points[i] == self.points[i - 1]:
                raise _problem(f"points[{i}]", f"equals points[{i - 1}] "
                                               "(consecutive points must be distinct)")
        _path_points(self.points)
        return self


class ConstantCurrentModel(_Table):
    """A constant irrotational current (Assumption 4), unknown to the controller."""

    kind: Literal["constant"] = Field(default="constant", description='"constant" (the default).')
    velocity: Vec2 = Field(default=(0.0, 0.0), description="[Vx, Vy] [m/s, NED].")


class GaussMarkovCurrentModel(_Table):
    """A current whose speed and direction wander about a mean (first-order Gauss-Markov)."""

    kind: Literal["gauss_markov"] = Field(description='"gauss_markov".')
    velocity: Vec2 = Field(default=(0.0, 0.0), description="The mean [Vx, Vy] [m/s, NED].")
    time_constant_s: Positive = Field(description="[s], > 0: the correlation time.")
    speed_sigma_m_s: NonNegative = Field(
        description="[m/s], >= 0: standard deviation of the speed about the mean's.")
    direction_sigma_deg: NonNegative = Field(
        description="[deg], >= 0: standard deviation of the direction about the mean's.")
    seed: Seed = Field(default=0, description="Seed of the random numbers: a whole number >= 0.")


class InitialModel(_Table):
    """The state at t = 0: where the vessel is (by its hand position or its pivot point), its
    heading and its velocity relative to the water."""

    model_config = ConfigDict(json_schema_extra=_one_of("hand_position", "position"))

    hand_position: Vec2 | SkipJsonSchema[None] = Field(
        default=None, description="h = [x, y] [m, NED]. Give hand_position or position. With "
        '[controller] mode = "ilos" (l = 0) it is the pivot point itself.')
    position: Vec2 | SkipJsonSchema[None] = Field(
        default=None, description="The pivot point p = [x, y] [m, NED]. Give hand_position or position.")
    heading_deg: Number = Field(description="psi [deg], from north (x) towards east (y).")
    velocity: Vec3 = Field(default=(0.0, 0.0, 0.0), description="[u_r, v_r, r] [m/s, m/s, rad/s], "
                           "relative to the water.")

    @model_validator(mode="after")
    def _one_position(self) -> InitialModel:
        if self.hand_position is not None and self.position is not None:
            raise _problem("position", "cannot be combined with hand_position (give one of them)")
        if self.hand_position is None and self.position is None:
            raise _problem("hand_position",
                           "missing required key (or give position, the pivot point)")
        return self


class SimulationModel(_Table):
    """The fixed step, the duration, how the controller is sampled and what is recorded."""

    dt: Positive = Field(description="[s], > 0, at most duration: the integration step.")
    duration: Positive = Field(description="[s], > 0.")
    sampling: Literal["hold", "continuous"] = Field(
        default="hold", description='"hold": the controller is evaluated once per step and held (zero-'
        'order hold, as on an autopilot); "continuous": at every stage of the integrator.')
    record_every: Count = Field(
        default=1, description="Record every N-th step (counted from step 0) and always the last: a "
        f"whole number >= 1. At most {MAX_STEPS:,} samples are recorded.")

    @model_validator(mode="after")
    def _steps(self) -> SimulationModel:
        if self.dt > self.duration:
            raise _problem("dt", f"must not exceed duration ({self.dt!r} > {self.duration!r})")
        steps = self.duration / self.dt
        if self.record_every == 1 and steps > MAX_STEPS:
            raise _problem("duration", f"duration / dt = {steps:.4g} steps exceeds the limit of "
                                       f"{MAX_STEPS:,} recorded samples (raise record_every)")
        if steps / self.record_every > MAX_STEPS:
            raise _problem("record_every",
                           f"duration / dt / record_every = {steps / self.record_every:.4g} "
                           f"recorded samples exceeds the limit of {MAX_STEPS:,}")
        return self


class ActuatorsModel(_Table):
    """Limits of the actuators. Without the table (or a key) there are none, as in the paper."""

    thrust: Vec2 | SkipJsonSchema[None] = Field(
        default=None, description="[min, max] [N], min < max: the thrust the actuator gives.")
    rudder_deg: Vec2 | SkipJsonSchema[None] = Field(
        default=None, description="[min, max] [deg], min < max: the rudder angle.")
    anti_windup: Bool = Field(
        default=True, description="Stop the integral states while an actuator is at its limit "
        "(magnitude or rate).")
    thrust_rate_n_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[N/s], > 0: the fastest the thrust changes (none if absent).")
    rudder_rate_deg_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[deg/s], > 0: the fastest the fin turns (none if absent).")
    thrust_time_constant_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[s], > 0: the thruster's first-order lag (none if absent).")
    rudder_time_constant_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[s], > 0: the fin servo's first-order lag (none if absent). "
        "Rates and lags need hold sampling; the actuator starts at the first command, clamped.")

    @model_validator(mode="after")
    def _ranges(self) -> ActuatorsModel:
        for key in ("thrust", "rudder_deg"):
            limits = getattr(self, key)
            if limits is not None and not limits[0] < limits[1]:
                raise _problem(key, f"expected [min, max] with min < max, got "
                                    f"[{limits[0]!r}, {limits[1]!r}]")
        return self


class PlantModel(_Table):
    """What the simulator integrates, where it differs from [vessel], the controller's model."""

    quadratic_damping: NonPositiveVec3 = Field(
        default=(0.0, 0.0, 0.0), description="[X_uu, Y_vv, N_rr] [kg/m, kg/m, kg m^2], each <= 0 "
        "(SNAME signs): the surge, sway and yaw forces X_uu |u_r| u_r, ...")
    mass_scale: Positive = Field(default=1.0, description="> 0: the plant's M is this times the "
                                 "model's.")
    damping_scale: Positive = Field(default=1.0, description="> 0: the plant's D is this times the "
                                    "model's.")
    rudder_lift: Literal["constant", "speed_squared"] = Field(
        default="constant", description='"constant": the rudder column of B as given; '
        '"speed_squared": scaled by u_r |u_r| (m^2/s^2), as fin lift is: equal to the '
        'model at 1 m/s, zero at rest, reversed astern.')


class NoiseModel(_Table):
    """Measurement noise: zero-mean Gaussian, on what the controller is given."""

    position_m: NonNegative = Field(default=0.0, description="[m], >= 0: on x and y.")
    heading_deg: NonNegative = Field(default=0.0, description="[deg], >= 0: on psi.")
    speed_m_s: NonNegative = Field(default=0.0, description="[m/s], >= 0: on u_r and v_r.")
    yaw_rate_deg_s: NonNegative = Field(default=0.0, description="[deg/s], >= 0: on r.")
    seed: Seed = Field(default=0, description="Seed of the random numbers: a whole number >= 0.")


class NavigationModel(_Table):
    """A navigation filter between the sensors and the controller: "none" (the default) or an
    extended Kalman filter on the controller's model with the current as a random-walk state
    (the core's navigation module). The sigmas default to [noise]'s."""

    filter: Literal["none", "kalman"] = Field(default="none", description='"none": the '
        'controller is given the measurement; "kalman": the filter\'s estimate.')
    speed_walk_m_s_per_sqrt_s: NonNegative = Field(
        default=0.002, description="[m/s per sqrt(s)], >= 0: process noise of u_r and v_r (how "
        "fast the model's velocity prediction drifts from the truth).")
    yaw_rate_walk_deg_s_per_sqrt_s: NonNegative = Field(
        default=0.05, description="[deg/s per sqrt(s)], >= 0: process noise of r.")
    current_walk_m_s_per_sqrt_s: NonNegative = Field(
        default=0.02, description="[m/s per sqrt(s)], >= 0: process noise of each current "
        "component (a current that moves by dV over T s: dV / sqrt(T)).")
    acceleration_walk_m_s2_per_sqrt_s: NonNegative = Field(
        default=0.001, description="[m/s^2 per sqrt(s)], >= 0: process noise of the surge and "
        "sway accelerations the model misses (quadratic drag, fin lift, wrong coefficients).")
    yaw_acceleration_walk_deg_s2_per_sqrt_s: NonNegative = Field(
        default=0.05, description="[deg/s^2 per sqrt(s)], >= 0: the same for yaw.")
    position_sigma_m: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[m], > 0: the filter's measurement sigma of x and y "
        "(default [noise] position_m).")
    heading_sigma_deg: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[deg], > 0: of psi (default [noise] heading_deg).")
    speed_sigma_m_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[m/s], > 0: of u_r and v_r (default [noise] speed_m_s).")
    yaw_rate_sigma_deg_s: Positive | SkipJsonSchema[None] = Field(
        default=None, description="[deg/s], > 0: of r (default [noise] yaw_rate_deg_s).")
    initial_current_sigma_m_s: Positive = Field(
        default=0.3, description="[m/s], > 0: uncertainty of the initial current estimate (0).")


# ------------------------------------------------------------------------------ unions
def _kind(default: str | None) -> Any:
    """The tag of a table with kinds: its ``kind`` (``default`` where absent); None (no tag)
    for a value that is not a table, and a marker that matches no kind for a kind that is not
    a string (a list would not even hash)."""
    def tag(value: object) -> str | None:
        if not isinstance(value, Mapping):
            return None
        kind = value.get("kind", default)
        if kind is None:
            return None
        return kind if isinstance(kind, str) else "<not a string>"
    return Discriminator(tag)


Trajectory = Annotated[
    Union[Annotated[LineModel, Tag("line")], Annotated[WaypointsModel, Tag("waypoints")],
          Annotated[CircleModel, Tag("circle")], Annotated[SplineModel, Tag("spline")]],
    _kind(None),
]
Current = Annotated[
    Union[Annotated[ConstantCurrentModel, Tag("constant")],
          Annotated[GaussMarkovCurrentModel, Tag("gauss_markov")]],
    _kind("constant"),
]


class ScenarioModel(_Table):
    """A handpos scenario (Paliotta, Lefeber, Pettersen, CDC 2016): a vessel, a controller, a
    reference, a current, an initial condition and simulation settings. SI units; keys ending
    in _deg are in degrees."""

    model_config = ConfigDict(title="handpos scenario")

    name: Text = Field(pattern=r"\S", description="The run's name (not empty); also the "
                       "default output folder's.")
    description: Text = Field(default="", description="One line on what the scenario is (handpos "
                              "scenarios lists it).")
    vessel: VesselModel = Field(description=VesselModel.__doc__)
    controller: ControllerModel = Field(description=ControllerModel.__doc__)
    trajectory: Trajectory = Field(description='The reference: kind = "line", "waypoints", '
                                   '"circle" or "spline".')
    current: Current = Field(default=ConstantCurrentModel(), description='The ocean current: kind = '
                             '"constant" (the default) or "gauss_markov". Optional.')
    initial: InitialModel = Field(description=InitialModel.__doc__)
    simulation: SimulationModel = Field(description=SimulationModel.__doc__)
    actuators: ActuatorsModel = Field(default=ActuatorsModel(), description=ActuatorsModel.__doc__)
    plant: PlantModel = Field(default=PlantModel(), description=PlantModel.__doc__)
    noise: NoiseModel = Field(default=NoiseModel(), description=f"{NoiseModel.__doc__} Optional.")
    navigation: NavigationModel = Field(default=NavigationModel(),
                                        description=f"{NavigationModel.__doc__} Optional.")
    compare: CompareModel = Field(default=CompareModel(), description=f"{CompareModel.__doc__}")


# The tables, and the models of each kind of a table ("" for a table without kinds).
TABLES: dict[str, dict[str, type[BaseModel]]] = {
    "vessel": {"": VesselModel},
    "controller": {"": ControllerModel},
    "trajectory": {"line": LineModel, "waypoints": WaypointsModel, "circle": CircleModel,
                   "spline": SplineModel},
    "current": {"constant": ConstantCurrentModel, "gauss_markov": GaussMarkovCurrentModel},
    "initial": {"": InitialModel},
    "simulation": {"": SimulationModel},
    "actuators": {"": ActuatorsModel},
    "plant": {"": PlantModel},
    "noise": {"": NoiseModel},
    "navigation": {"": NavigationModel},
    "compare": {"": CompareModel},
}
# The tables inside a table ([compare.tracking], ...): (table, key) -> model.
SUBTABLES: dict[tuple[str, str], type[BaseModel]] = {
    ("compare", "tracking"): CompareHandModel,
    ("compare", "path_following"): CompareHandModel,
    ("compare", "ilos"): CompareIlosModel,
}
TOP_LEVEL: tuple[str, ...] = tuple(ScenarioModel.model_fields)
TABLE_KEYS: dict[str, tuple[str, ...]] = {
    table: tuple(dict.fromkeys(k for model in kinds.values() for k in model.model_fields))
    for table, kinds in TABLES.items()
}


# ------------------------------------------------------------------------------ JSON Schema
def _tidy_schema(node: object) -> object:
    """Drop what a TOML file cannot say: ``"default": null`` (an absent optional key)."""
    if isinstance(node, dict):
        return {k: _tidy_schema(v) for k, v in node.items()
                if not (k == "default" and v is None)}
    if isinstance(node, list):
        return [_tidy_schema(v) for v in node]
    return node


@cache
def _json_schema() -> dict[str, Any]:
    schema = ScenarioModel.model_json_schema()
    tidy = _tidy_schema(schema)
    assert isinstance(tidy, dict)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **tidy}


def json_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files (draft 2020-12), generated from the models; the
    package ships it as ``handpos/scenario.schema.json`` and ``handpos schema`` prints it."""
    import copy

    return copy.deepcopy(_json_schema())


@cache
def _field_schema(model: type[BaseModel], key: str) -> Mapping[str, Any]:
    properties: dict[str, Any] = model.model_json_schema()["properties"]
    return dict(properties.get(key, {}))


# ------------------------------------------------------------------------------ errors
def describe(value: object) -> str:
    """Short description of a value for error messages (TOML vocabulary)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"string {shown!r}"
    if isinstance(value, numbers.Real):
        shown = repr(value)
        return f"number {shown if len(shown) <= 40 else shown[:37] + '...'}"
    if isinstance(value, (list, tuple)):
        return f"array of {len(value)}"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def suggest(key: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"


def _options(schema: Mapping[str, Any]) -> list[Any] | None:
    if "enum" in schema:
        return list(schema["enum"])
    if "const" in schema:
        return [schema["const"]]
    return None


def _listed(options: Sequence[object]) -> str:
    return ", ".join(repr(o) for o in options)


def _is_numbers(schema: Mapping[str, Any]) -> bool:
    return schema.get("type") == "number"


def expected(schema: Mapping[str, Any]) -> str:
    """What a value of ``schema`` is, in words: "a number", "an array of 2 numbers", ..."""
    options = _options(schema)
    if options is not None:
        return f"one of {_listed(options)}"
    kind = schema.get("type")
    if kind == "number":
        return "a number"
    if kind == "integer":
        return f"a whole number >= {schema['minimum']}" if "minimum" in schema else \
            "a whole number"
    if kind == "boolean":
        return "a boolean (true or false)"
    if kind == "string":
        return "a string"
    if kind == "array":
        prefix = schema.get("prefixItems")
        if prefix:
            if all(_is_numbers(item) for item in prefix):
                return f"an array of {len(prefix)} numbers"
            cols = len(prefix[0].get("prefixItems", ()))
            return f"a {len(prefix)}x{cols} matrix ({len(prefix)} arrays of {cols} numbers)"
        items = schema.get("items", {})
        if items.get("type") == "array":
            return f"an array of {expected(items).removeprefix('an array of ')}"
        return "an array of numbers"
    return "a table"


def _at(schema: Mapping[str, Any], index: object) -> Mapping[str, Any]:
    """The schema of element ``index`` of an array schema."""
    prefix = schema.get("prefixItems")
    if prefix and isinstance(index, int) and 0 <= index < len(prefix):
        item: Mapping[str, Any] = prefix[index]
        return item
    return schema.get("items", {}) or {}


def _number(value: object) -> str:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        try:
            return repr(float(value))
        except OverflowError:
            pass
    shown = repr(value)
    return shown if len(shown) <= 40 else shown[:37] + "..."


def _length_problem(schema: Mapping[str, Any], actual: object) -> str:
    prefix = schema.get("prefixItems")
    if prefix:
        if all(_is_numbers(item) for item in prefix):
            return f"expected {len(prefix)} numbers, got {actual}"
        return f"expected {expected(schema)}, got {actual} rows"
    noun = "points" if schema.get("items", {}).get("type") == "array" else "numbers"
    return f"expected at least {schema.get('minItems', 1)} {noun}, got {actual}"


def _value_problem(kind: str, schema: Mapping[str, Any], error: Mapping[str, Any]) -> str:
    """The problem of one value, from pydantic's error type and the value's schema."""
    value = error.get("input")
    ctx: Mapping[str, Any] = error.get("ctx") or {}
    whole = schema.get("type") == "integer"
    if kind == "missing":
        return "missing required key"
    if kind == "finite_number":
        return f"must be finite, got {_number(value)}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op, bound = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
                     "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}[kind]
        limit = ctx.get(bound)
        if isinstance(limit, float) and limit.is_integer():
            limit = int(limit)  # "> 0", as declared, not "> 0.0"
        if whole:
            return f"must be a whole number {op} {limit}, got {value!r}"
        return f"must be {op} {limit}, got {_number(value)}"
    if kind in ("too_short", "too_long"):
        return _length_problem(schema, ctx.get("actual_length"))
    if kind == "string_pattern_mismatch":
        return "must not be empty"
    if kind == "string_unicode":
        return "is not valid Unicode text"
    options = _options(schema)
    if options is not None and isinstance(value, str):
        close = difflib.get_close_matches(value, [str(o) for o in options], n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"expected {expected(schema)}, got {value!r}{hint}"
    if kind.endswith("_type") or kind in ("literal_error", "enum"):
        return f"expected {expected(schema)}, got {describe(value)}"
    return str(error.get("msg", kind))


class _Where:
    """Where an error is: the table (None at the top level), the key, its index."""

    def __init__(self, table: str | None, key: str | None, index: str = "") -> None:
        self.table, self.key, self.index = table, key, index

    def __str__(self) -> str:
        if self.table is None:
            return f"{self.key}{self.index}"
        return f"[{self.table}]" + ("" if self.key is None else f" {self.key}{self.index}")


def _table_problem(table: str, kinds: Mapping[str, type[BaseModel]], error: Mapping[str, Any]
                   ) -> tuple[_Where, str]:
    """An error about a whole table: missing, not a table, its kind."""
    kind, value = error["type"], error.get("input")
    if kind == "missing":
        return _Where(table, None), "missing required table"
    if kind == "scenario":
        ctx = error["ctx"]
        key = ctx.get("key")
        base = None if key is None else str(key).split("[")[0]
        return _Where(table, base, "" if key is None else str(key)[len(base or ""):]), \
            str(ctx["problem"])
    if not isinstance(value, Mapping):
        return _Where(table, None), f"expected a table, got {describe(value)}"
    listed = _listed(list(kinds))
    if kind == "union_tag_not_found":
        return _Where(table, "kind"), "missing required key"
    tag = value.get("kind")
    if isinstance(tag, str):
        close = difflib.get_close_matches(tag, list(kinds), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return _Where(table, "kind"), f"expected one of {listed}, got {tag!r}{hint}"
    return _Where(table, "kind"), f"expected one of {listed}, got {describe(tag)}"


def _locate(error: Mapping[str, Any]) -> tuple[_Where, str]:
    loc = list(error["loc"])
    kind = error["type"]
    if not loc:
        return _Where(None, None), str(error.get("msg"))
    head = loc[0]
    if kind == "invalid_key" and len(loc) == 1:
        return _Where(None, f"key {head!r}"), f"expected a string key, got {describe(head)}"
    if head not in TABLES:
        key = str(head)
        if kind == "extra_forbidden":
            return _Where(None, key), "unknown top-level key" + suggest(key, TOP_LEVEL)
        return _Where(None, key), _value_problem(kind, _field_schema(ScenarioModel, key), error)
    table = str(head)
    kinds = TABLES[table]
    rest = loc[1:]
    model = kinds.get("")
    tag = ""
    if len(rest) >= 2 and isinstance(rest[0], str) and (table, rest[0]) in SUBTABLES:
        # A key of a table inside the table: [compare.tracking] kp.
        model = SUBTABLES[(table, rest[0])]
        table = f"{table}.{rest[0]}"
        kinds = {"": model}
        rest = rest[1:]
    if model is None and rest:  # the loc of a table with kinds names the kind
        tag = str(rest.pop(0))
        model = kinds[tag]
    if not rest:
        return _table_problem(table, kinds, error)
    assert model is not None
    key = rest[0]
    if kind == "invalid_key" or not isinstance(key, str):
        return _Where(table, None), f"key {key!r}: expected a string key, got {describe(key)}"
    # After the key: array indices, and the labels pydantic gives the members of an optional
    # key's union (``X | None``), which say nothing to a user.
    indices = [i for i in rest[1:] if isinstance(i, int)]
    where = _Where(table, key, "".join(f"[{i}]" for i in indices))
    if kind == "extra_forbidden":
        known = tuple(model.model_fields)
        if "." in table:  # [compare.ilos] kp: a key of the sibling tables?
            parent = table.split(".")[0]
            siblings = [f"[{parent}.{k}]" for (p, k), m in SUBTABLES.items()
                        if p == parent and f"{parent}.{k}" != table and key in m.model_fields]
            if siblings:
                return where, (f"unknown key here (a key of {' and '.join(siblings)}; known: "
                               f"{', '.join(known)})")
        others = [t for t, m in kinds.items() if t != tag and key in m.model_fields]
        if others:
            return where, (f"unknown key for kind = {tag!r} (a key of kind = {others[0]!r}; "
                           f"known: {', '.join(known)})")
        return where, "unknown key" + suggest(key, known)
    schema = _field_schema(model, key)
    if kind == "missing" and indices:  # a fixed-length array that is too short
        for i in indices[:-1]:
            schema = _at(schema, i)
        where.index = "".join(f"[{i}]" for i in indices[:-1])
        actual = error.get("input")
        return where, _length_problem(schema, len(actual) if isinstance(actual, tuple) else "?")
    for i in indices:
        schema = _at(schema, i)
    return where, _value_problem(kind, schema, error)


def _order(error: Mapping[str, Any]) -> tuple[int, int]:
    """Report unknown keys first (a misspelt key also shows as a missing one), then the
    tables in the order of the file."""
    loc = error["loc"]
    head = loc[0] if loc else None
    position = TOP_LEVEL.index(head) if isinstance(head, str) and head in TOP_LEVEL else -1
    unknown = error["type"] in ("extra_forbidden", "invalid_key")
    return position, 0 if unknown else 1


def scenario_error(err: ValidationError, source: str) -> tuple[str, str | None, str | None]:
    """The first problem of ``err``: its message "source: [table] key: problem", its table
    and its key."""
    errors = err.errors(include_url=False)
    # "Input should be None": the other member of an optional key's union, never the point.
    errors = sorted([e for e in errors if e["type"] != "none_required"] or errors, key=_order)
    where, problem = _locate(errors[0])
    prefix = f"{source}: {where}" if str(where) else source
    key = where.key if where.key is not None and not where.key.startswith("key ") else None
    return f"{prefix}: {problem}", where.table, key
