"""Type stubs for the compiled module ``handpos._handpos`` (crates/handpos-py).

Conventions: SI units; angles in radians; NED (x north, y east, yaw clockwise from above).
A vessel state is a length-6 array ``[x_m, y_m, psi_rad, u_r_m_s, v_r_m_s, r_rad_s]``: position of
the pivot point in NED, heading, and the velocities relative to the water in the body frame.
"""

from collections.abc import Mapping
from typing import Any, Callable, Literal, NotRequired, Protocol, Sequence, TypedDict, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "HandposError",
    "ModelError",
    "ConfigError",
    "DivergenceError",
    "SimulatorBusyError",
    "Vessel",
    "Line",
    "Controller",
    "IlosController",
    "Mission",
    "World",
    "Simulator",
    "check_conditions",
    "turn_conditions",
    "path_projection",
    "path_points",
    "min_turn_radius_m",
    "smallest_turn_radius_m",
    "judge_convergence",
    "pivot_state_from_point",
    "point_state_from_pivot",
    "write_csv",
    "run_batch",
    "BATCH_COLUMNS",
    "RUN_KEYS",
    "__version__",
]

__version__: str

FloatArray = npt.NDArray[np.float64]
ArrayLike2 = Sequence[float] | FloatArray

class HandposError(ValueError):
    """Root of every error the package raises on bad input or a failed run. No other exception
    comes out of bad arguments: a wrong type (a string, None, a bool or a complex where a number
    goes), a wrong shape or an integer too large for a float is a ConfigError naming the
    argument, not a TypeError or OverflowError."""

class ModelError(HandposError):
    """The vessel matrices are unusable (not symmetric, not positive definite, no pivot point, a
    pivot point beyond 100 yaw radii of gyration sqrt(m33/m22) from the origin...)."""

class ConfigError(HandposError):
    """A controller, line, simulation or scenario parameter is out of its domain."""

class DivergenceError(HandposError):
    """A run left the sane envelope or became non-finite.

    ``partial`` holds the recorded trajectory up to the last good sample (same keys as
    ``Simulator.run``; from ``Simulator.step``, that one sample); ``step`` and ``t`` say where
    it happened: the step that failed and the time it would have reached."""

    partial: dict[str, FloatArray]
    step: int
    t_s: float

class SimulatorBusyError(HandposError):
    """The Simulator is in use by a run (``Simulator.run`` in another thread, or a callback
    inside its run): read or copy it after the run returns."""

class Coefficients(TypedDict):
    X1: float
    X2: float
    Y1: float
    Y2: float
    det: float
    m11: float
    m22: float
    m23: float
    m33: float
    d11: float
    d22: float
    d23: float
    d32: float
    d33: float
    b11: float
    b22: float
    b32: float
    tau_u_per_thrust: float
    tau_r_per_rudder: float

@final
class Vessel:
    """3-DOF surge-sway-yaw model (paper eq. 1-3), stored at its pivot point (Assumption 5).
    Immutable; pickles and copies exactly (matrices, coefficients, pivot offset)."""

    def __new__(
        cls,
        mass: Sequence[Sequence[float]] | FloatArray,
        damping: Sequence[Sequence[float]] | FloatArray,
        actuation: Sequence[Sequence[float]] | FloatArray,
        frame: Literal["centre", "pivot"] = "centre",
    ) -> Vessel: ...
    @staticmethod
    def lauv() -> Vessel: ...
    def scaled(self, mass_scale: float, damping_scale: float) -> Vessel:
        """The same vessel with M times ``mass_scale`` and D times ``damping_scale`` (a plant
        that differs from the model; the pivot point does not move)."""
    def __reduce__(self) -> tuple[object, tuple[object, ...]]: ...
    @property
    def pivot_offset_m(self) -> float: ...
    def offset_from_pivot_m(self, x_m: float) -> float:
        """How far the point ``x_m`` ahead of the model's origin lies ahead of the pivot point:
        ``x_m - pivot_offset_m`` (m), the ``offset_m`` of ``pivot_state_from_point``."""
    @property
    def mass(self) -> FloatArray: ...
    @property
    def damping(self) -> FloatArray: ...
    @property
    def actuation(self) -> FloatArray: ...
    @property
    def coefficients(self) -> Coefficients: ...
    def tau_from_f(self, f: ArrayLike2) -> FloatArray: ...
    def f_from_tau(self, tau: ArrayLike2) -> FloatArray: ...
    def derivative(
        self, state: Sequence[float] | FloatArray, f: ArrayLike2, current_m_s: ArrayLike2
    ) -> FloatArray:
        """Right-hand side of eq. (1) for a state of length 6 and physical inputs f."""

@final
class Line:
    """Straight reference: ``start_m + speed_m_s * (t - t0_s) * (cos course, sin course)``.
    ``t0_s`` is the time of the controller's clock at which the reference is at ``start_m``."""

    def __new__(
        cls,
        start_m: ArrayLike2 | None = None,
        course_rad: float | None = None,
        speed_m_s: float = 1.0,
        t0_s: float = 0.0,
        *,
        course_deg: float | None = None,
    ) -> Line:
        """``course_rad`` or ``course_deg`` (not both; neither: 0)."""
    def __reduce__(self) -> tuple[object, tuple[object, ...]]: ...
    @property
    def t0_s(self) -> float: ...
    @property
    def start_m(self) -> FloatArray: ...
    @property
    def course_rad(self) -> float: ...
    @property
    def course_deg(self) -> float: ...
    @property
    def speed_m_s(self) -> float: ...
    def point(self, t_s: float) -> FloatArray: ...

class ControlOutput(TypedDict):
    tau: FloatArray  # [tau_u, tau_r], model inputs of eq. (3)
    f: FloatArray  # [thrust_N, rudder_rad]
    mu: FloatArray  # outer-loop inputs, line frame (eq. 12 / 34)
    hand_position_m: FloatArray  # NED
    reference_m: FloatArray  # NED reference point
    error_m: FloatArray  # hand position minus reference, line frame [along, cross]
    velocity_error_m_s: FloatArray  # line frame
    integral_m_s: FloatArray  # integral of `error_m`, line frame
    current_estimate_m_s: FloatArray  # NED; NaN where not observable (path following)
    cross_current_estimate_m_s: float  # across the line, to starboard; both modes
    gap_s: float | None  # the interval not integrated (longer than max_gap_s), else None
    schedule_delay_s: float  # how long a waiting reference has waited (s); 0 without one
    approach_active: bool  # the outer loop's demand was shaped (integral states held next)

class ApproachDict(TypedDict):
    steerage_speed_m_s: float  # least speed of h's demanded velocity along the heading
    approach_speed_m_s: float  # largest closing speed of the outer loop's correction
    wait_distance_m: float | None  # tracking reference slows beyond it, stops at twice it

SideName = Literal["free", "upper", "lower"]

class SaturationDict(TypedDict):
    thrust: SideName
    rudder: SideName

class MissionOutput(ControlOutput):
    leg: int  # the active leg, 0 first
    complete: bool  # Mission.is_complete() after this update

class WaypointsDict(TypedDict):
    points_m: Sequence[ArrayLike2]  # NED (m), 2 to 64
    speeds_m_s: float | Sequence[float]  # one for all legs, or one per leg
    t0_s: NotRequired[float]  # when the reference is at the first waypoint (s)
    switch_distance_m: NotRequired[float]  # finish line before each leg's end (m)

@final
class Mission:
    """The paper's controller flying a waypoint path leg by leg (legs by time in tracking, by
    the hand position's finish lines in path following), the current estimate carried over."""

    def __new__(
        cls,
        vessel: Vessel,
        waypoints: WaypointsDict | Mapping[str, Any],
        hand_distance_m: float,
        kp: ArrayLike2,
        kv: ArrayLike2,
        ki: ArrayLike2,
        mode: Literal["tracking", "path_following"] = "tracking",
        *,
        steerage_speed_m_s: float | None = None,
        approach_speed_m_s: float | None = None,
        wait_distance_m: float | None = None,
    ) -> Mission:
        """The shaping keywords as Controller's (the approach speed defaults to the first
        leg's speed); a waiting reference changes legs by its delayed schedule."""
    def update(self, t_s: float, state: ArrayLike2) -> MissionOutput:
        """One sample: the leg active now, then Controller.update; with "leg" and "complete"."""
    def is_complete(self) -> bool:
        """Whether the path has been flown to its end (latched)."""
    def set_saturation(self, *, thrust: SideName, rudder: SideName) -> None:
        """Anti-windup, as Controller.set_saturation; kept across leg changes."""
    @property
    def saturation(self) -> SaturationDict: ...
    @property
    def leg(self) -> int: ...
    @property
    def leg_count(self) -> int: ...
    @property
    def mode(self) -> str: ...
    @property
    def controller(self) -> Controller: ...
    @property
    def current_estimate_m_s(self) -> FloatArray: ...
    def set_current_estimate_m_s(self, current_m_s: ArrayLike2) -> None: ...
    @property
    def max_gap_s(self) -> float: ...
    @max_gap_s.setter
    def max_gap_s(self, max_gap_s: float) -> None: ...

def pivot_state_from_point(state: ArrayLike2, offset_m: float) -> FloatArray:
    """The pivot point's state from the state at the centre-line point ``offset_m`` ahead of
    it: ``p_P = p_A - d (cos psi, sin psi)``, ``v_P = v_A - d r``, ``d = offset_m``."""

def point_state_from_pivot(state: ArrayLike2, offset_m: float) -> FloatArray:
    """The state of the centre-line point ``offset_m`` ahead of the pivot point:
    ``p_A = p_P + d (cos psi, sin psi)``, ``v_A = v_P + d r``, ``d = offset_m``."""

@final
class Controller:
    """Feedback linearization (eq. 9) with the PID outer loop of eq. 12 or eq. 34. Keeps a copy
    of the vessel's coefficients and of the line; a Simulator steps its own copy of it.
    Pickles and copies with its whole state (integral states, last update, max_gap_s)."""

    def __new__(
        cls,
        vessel: Vessel,
        line: Line,
        hand_distance_m: float,
        kp: ArrayLike2,
        kv: ArrayLike2,
        ki: ArrayLike2,
        mode: Literal["tracking", "path_following"] = "tracking",
        *,
        steerage_speed_m_s: float | None = None,
        approach_speed_m_s: float | None = None,
        wait_distance_m: float | None = None,
    ) -> Controller:
        """``steerage_speed_m_s`` turns on the shaping of the outer loop for getting under way
        (least speed along the heading; ``approach_speed_m_s`` bounds the closing speed,
        default the line's speed; ``wait_distance_m``: a tracking reference that waits)."""
    @property
    def approach(self) -> ApproachDict | None:
        """The shaping for getting under way, or None (the paper's law)."""
    @property
    def schedule_delay_s(self) -> float:
        """How long a waiting reference has waited so far (s)."""
    def update(self, t_s: float, state: ArrayLike2) -> ControlOutput:
        """One sample: integrates the error since the last call (trapezoid) and returns inputs."""
    def reset(self) -> None: ...
    def set_line(self, line: Line, t_s: float) -> None:
        """Follows ``line`` from time ``t_s`` on, keeping the NED current estimate."""
    def set_integral_m_s(self, integral_m_s: ArrayLike2) -> None:
        """Sets the integral states (line frame, m s)."""
    def set_current_estimate_m_s(self, current_m_s: ArrayLike2) -> None:
        """A bumpless start from a known current (NED, m/s)."""
    def set_saturation(self, *, thrust: SideName, rudder: SideName) -> None:
        """Anti-windup: which applied input was held at which limit since the last update."""
    @property
    def saturation(self) -> SaturationDict: ...
    @property
    def max_gap_s(self) -> float:
        """The longest interval between updates that is integrated (s)."""
    @max_gap_s.setter
    def max_gap_s(self, max_gap_s: float) -> None: ...
    @property
    def integral_m_s(self) -> FloatArray: ...
    @property
    def current_estimate_m_s(self) -> FloatArray: ...
    @property
    def mode(self) -> str: ...
    @property
    def hand_distance_m(self) -> float: ...
    @property
    def kp(self) -> FloatArray: ...
    @property
    def kv(self) -> FloatArray: ...
    @property
    def ki(self) -> FloatArray: ...
    @property
    def line(self) -> Line: ...
    def __reduce__(self) -> tuple[object, tuple[object, ...], dict[str, object]]: ...
    def __setstate__(self, state: dict[str, object]) -> None: ...
    def check(
        self, current_m_s: ArrayLike2, dt_s: float | None = None, *,
        limits: Mapping[str, ArrayLike2 | None] | None = None, plant_vessel: Vessel | None = None,
        quadratic_damping: Sequence[float] | None = None,
    ) -> ConditionReport:
        """The conditions of Theorem 1 / Corollary 1 in `current_m_s`; with `dt_s`, also those
        of the hold-sampled outer loop at that step; with ``limits`` (``{"thrust_n": [min,
        max] or None, "rudder_rad": ...}``) also ``steady_thrust_within_limits`` and
        ``steady_rudder_within_limits`` for each limited input, the thrust from the plant
        (``plant_vessel``, ``quadratic_damping`` [X_uu, Y_vv, N_rr]) when given, else from
        the model."""

@final
class IlosController:
    """Integral line-of-sight path following of the pivot point (Borhaug et al. 2008, Caharija
    et al. 2016): psi_d = chi - atan((y_e + sigma y_int)/Delta), surge and yaw loops
    feedback-linearizing on eq. (3). The defaults (None) are the LAUV's of IlosGains::lauv.
    Pickles and copies with its whole state."""

    def __new__(
        cls,
        vessel: Vessel,
        line: Line,
        lookahead_m: float | None = None,
        sigma_m_s: float | None = None,
        surge_gain_1_s: float | None = None,
        heading_gain_1_s2: float | None = None,
        yaw_rate_gain_1_s: float | None = None,
    ) -> IlosController: ...
    def update(self, t_s: float, state: ArrayLike2) -> ControlOutput:
        """One sample: integrates y_int since the last call (trapezoid) and returns inputs."""
    def reset(self) -> None: ...
    def set_line(self, line: Line, t_s: float) -> None:
        """Follows ``line`` from time ``t_s`` on, keeping the learnt cross current."""
    def set_integral_s(self, integral_s: float) -> None:
        """Sets the integral state y_int (s)."""
    def set_current_estimate_m_s(self, current_m_s: ArrayLike2) -> None:
        """A bumpless start from a known current (NED, m/s)."""
    @property
    def max_gap_s(self) -> float:
        """The longest interval between updates that is integrated (s)."""
    @max_gap_s.setter
    def max_gap_s(self, max_gap_s: float) -> None: ...
    @property
    def integral_s(self) -> float: ...
    @property
    def cross_current_estimate_m_s(self) -> float: ...
    @property
    def mode(self) -> Literal["ilos"]: ...
    @property
    def hand_distance_m(self) -> float: ...
    @property
    def lookahead_m(self) -> float: ...
    @property
    def sigma_m_s(self) -> float: ...
    @property
    def surge_gain_1_s(self) -> float: ...
    @property
    def heading_gain_1_s2(self) -> float: ...
    @property
    def yaw_rate_gain_1_s(self) -> float: ...
    @property
    def line(self) -> Line: ...
    def desired_heading_rad(self, state: Sequence[float] | FloatArray) -> float:
        """psi_d (NED, rad) at ``state`` with the present integral state."""
    def __reduce__(self) -> tuple[object, tuple[object, ...], dict[str, object]]: ...
    def __setstate__(self, state: dict[str, object]) -> None: ...
    def check(
        self, current_m_s: ArrayLike2, dt_s: float | None = None, *,
        limits: Mapping[str, ArrayLike2 | None] | None = None, plant_vessel: Vessel | None = None,
        quadratic_damping: Sequence[float] | None = None,
    ) -> ConditionReport:
        """The conditions of the ILOS theorem in `current_m_s` and the steady state; the
        keyword arguments as for ``Controller.check``."""

class Condition(TypedDict):
    name: str
    equation: str
    description: str
    value: float
    relation: Literal[">", "<"]  # "<": value < bound (and 0 < value for eq13/eq35_speed)
    bound: float
    holds: bool
    leg: NotRequired[int]  # Scenario.check of a waypoint path: the leg it is of

class SteadyState(TypedDict):
    crab_angle_rad: float  # line frame
    heading_rad: float  # NED
    relative_speed_m_s: float  # U_d (tracking) or U_d bar (path following)
    tau_u: float
    tau_r: float
    thrust_N: float
    rudder_rad: float
    leg: NotRequired[int]  # Scenario.check of a waypoint path: 0

class ConditionReport(TypedDict):
    ok: bool
    conditions: list[Condition]
    steady_state: SteadyState
    eq13_max_speed_m_s: float | None  # largest u_d for which (13) / (35) holds here
    eq13_max_cross_current_m_s: float | None  # Y2/Y1: (13) needs |V_y| below it
    largest_stable_dt_s: float | None  # with dt_s: the largest step the sampled check accepts
    legs: NotRequired[list[dict[str, Any]]]  # Scenario.check: one entry per leg
    leg: NotRequired[int]  # a waypoint run's report: the leg it is of

def check_conditions(
    controller: Controller, current_m_s: ArrayLike2, dt_s: float | None = None
) -> ConditionReport:
    """The condition report of Theorem 1 / Corollary 1 for a controller in a current (and of the
    sampled loop at `dt_s`, if given)."""

class TurnCondition(TypedDict):
    name: Literal["turn_yaw_rate", "turn_thrust", "turn_hand_distance", "turn_zero_dynamics", "curvature_tube"]
    piece: int  # the piece's index along the path
    piece_kind: Literal["straight", "arc", "corner", "spline"]
    s_start_m: float  # the arc length where the piece starts
    length_m: float
    value: float
    bound: float
    relation: Literal[">", "<"]
    holds: bool
    description: str
    equation: str

def turn_conditions(
    vessel: Vessel,
    path: Mapping[str, Any],
    speed_m_s: float,
    hand_distance_m: float,
    *,
    rudder_limits_rad: ArrayLike2 | None = None,
    thrust_limits_n: ArrayLike2 | None = None,
    start_position_m: ArrayLike2 | None = None,
    mode: Literal["tracking", "path_following"] = "tracking",
) -> list[TurnCondition]:
    """The turn and curvature conditions of flying `path` (a path dict, as World's "path"
    takes it) at `speed_m_s`, per piece: "turn_yaw_rate" (the yaw rate u_d |kappa| against
    80 % of the steady turn at the rudder limit; holds without limits), "turn_thrust" (the
    thrust on the turn against 80 % of the thrust range), "turn_hand_distance"
    (R > |l - x_c|), "turn_zero_dynamics" (the heading left free with h on the turn is
    stable) and, in path following with a start, "curvature_tube"."""

class OnPath(TypedDict):
    s_m: float
    leg: int
    heading_rad: float | None
    yaw_rate_rad_s: float | None

class PathProjection(TypedDict):
    s_m: FloatArray
    cross_track_m: FloatArray

def path_projection(path: Mapping[str, Any], x_m: FloatArray, y_m: FloatArray, *,
                    window_m: float = 20.0) -> PathProjection:
    """The projection of each point of a run, in order, on the curved `path` (a path dict):
    the arc length and the signed cross-track distance (m, > 0 to starboard), each point
    searched near the previous projection (within `window_m`) and over the whole path where
    that does not converge."""

class PathPoints(TypedDict):
    s_m: FloatArray
    x_m: FloatArray
    y_m: FloatArray

def path_points(path: Mapping[str, Any], count: int = 512) -> PathPoints:
    """`count` (>= 2) points of the curved `path` (a path dict) equally spaced in arc length
    from its start to its end (one lap of a circle): arc length and NED position (m)."""

def min_turn_radius_m(vessel: Vessel, speed_m_s: float, rudder_limit_rad: float) -> float:
    """The smallest turn radius "turn_yaw_rate" passes at `speed_m_s` with the rudder limited to
    `rudder_limit_rad`: the steady turn at full rudder, 20 % held back."""

def smallest_turn_radius_m(
    vessel: Vessel,
    speed_m_s: float,
    hand_distance_m: float,
    *,
    rudder_limits_rad: ArrayLike2 | None = None,
    thrust_limits_n: ArrayLike2 | None = None,
) -> float | None:
    """The smallest turn radius for which every per-piece condition of turn_conditions holds
    (yaw rate, thrust, hand distance, zero dynamics); None if none up to 1000 max(l, 1 m)."""

class ConvergenceCriterion(TypedDict):
    window_fraction: float
    position_tolerance_m: float
    heading_tolerance_rad: float
    yaw_rate_tolerance_rad_s: float

class Verdict(TypedDict):
    converged: bool
    failed: str | None  # "position", "heading", "yaw_rate", "no_samples_in_window", "non_finite"
    samples_judged: int
    window_start_s: float
    worst_position_error_m: float
    worst_heading_error_rad: float
    worst_yaw_rate_rad_s: float
    criterion: ConvergenceCriterion

def judge_convergence(
    t_s: FloatArray,
    along_m: FloatArray,
    cross_m: FloatArray,
    psi_rad: FloatArray,
    r_rad_s: FloatArray,
    *,
    mode: Literal["tracking", "path_following"],
    predicted_heading_rad: float | FloatArray,
    t_start_s: float,
    t_end_s: float,
    window_fraction: float = 0.1,
    position_tolerance_m: float = 0.1,
    heading_tolerance_rad: float = ...,
    yaw_rate_tolerance_rad_s: float = ...,
) -> Verdict:
    """Judges recorded samples by the convergence criterion of `handpos_core::verdict` (the last
    `window_fraction` of the run from `t_start_s` to `t_end_s`); arrays of equal length.
    `predicted_heading_rad` is one heading (a constant current) or an array with one per
    sample (a drifting current: the steady heading of each sample's true current)."""

class _BinaryWriter(Protocol):
    def write(self, data: bytes, /) -> int | None: ...

def write_csv(file: _BinaryWriter, columns: Sequence[FloatArray], header: Sequence[str]) -> int:
    """Writes ``header`` joined by commas, then one line per row of ``columns`` (1-D float64
    arrays of one length), each float as ``repr`` writes it, to the binary file object
    ``file`` in blocks of 1 MiB; returns the bytes written. Neither flushes nor closes
    ``file``. Ctrl-C stops it between two blocks (KeyboardInterrupt)."""

def run_batch(
    simulators: Sequence[Simulator],
    duration_s: float,
    *,
    workers: int | None = None,
    progress: Callable[[int], object] | None = None,
    window_fraction: float = 0.1,
    position_tolerance_m: float = 0.1,
    heading_tolerance_rad: float = ...,
    yaw_rate_tolerance_rad_s: float = ...,
) -> dict[str, npt.NDArray[np.generic]]:
    """Runs a copy of every simulator for ``duration_s`` (whole steps of its dt) in parallel on
    ``workers`` threads (default: the available cores), the GIL released, and reduces each run
    to one row: ``{column: 1-D array}`` in the order of ``simulators``, the columns of
    ``BATCH_COLUMNS``. ``converged``, ``diverged``: bool (the convergence criterion of a single
    run's summary.json, on the last ``window_fraction`` of the planned run, against the
    steady-state heading of the leg active at the end, in a drifting current that of each
    judged sample's true current); ``failed``: object, the first test that
    failed (``"non_finite"``, ``"no_samples_in_window"``, ``"position"``, ``"heading"``,
    ``"yaw_rate"``), ``"diverged"`` or ``"error"`` for a run stopped while every sample passed,
    None when converged; ``steps_run``, ``samples_judged``, ``final_leg``: int64; ``error``:
    object, the message of what stopped a run early, or None; the rest float64
    (``settling_time_s`` NaN if never). The table is the same, bit for bit, for any
    ``workers``. ``progress(done_count)`` is called about every 0.1 s and once at the end;
    Ctrl-C, or an exception from ``progress``, stops the workers and propagates with
    ``partial``: the table of the runs that finished plus an ``index`` (int64) column of their
    positions."""

BATCH_COLUMNS: list[str]
"""Columns of ``run_batch``'s table, in order."""

RUN_KEYS: list[str]
"""Keys of the dict returned by ``Simulator.run`` (each a column view of one ``(samples, 31)`` array); the first 21 are the CSV columns."""

@final
class World:
    """The world a vehicle flies in: everything but the vessel, the controller, the start and
    the step. ``World(current_m_s)`` alone is the paper's world (a constant current, ideal
    actuators, exact navigation, the model's plant, the controller's own line). The parts:
    ``current_m_s`` ``[V_x, V_y]`` (NED, m/s), constant or the mean of ``current_drift``
    ``{"time_constant_s" s, "speed_sigma_m_s" m/s, "direction_sigma_rad" rad, "seed"}``;
    ``limits`` ``{"thrust_n": [min, max] N, "rudder_rad": [min, max] rad}`` with
    ``anti_windup`` (default: on with limits or actuator dynamics); ``actuator_dynamics``
    ``{"thrust_rate_n_s" N/s, "rudder_rate_rad_s" rad/s, "thrust_time_constant_s" s,
    "rudder_time_constant_s" s, "initial_f" [N, rad]}`` (each optional, > 0: rate limits and
    first-order lags, hold sampling only; the output starts at ``initial_f``, default the
    first command clamped); ``noise`` ``{"position_m" m, "heading_rad"
    rad, "speed_m_s" m/s, "yaw_rate_rad_s" rad/s, "seed"}`` (standard deviations);
    ``quadratic_damping`` ``[X_uu kg/m, Y_vv kg/m, N_rr kg m^2]`` (SNAME signs, <= 0) and
    ``rudder_lift`` for the plant; ``waypoints`` ``{"points_m", "speeds_m_s", "t0_s",
    "switch_distance_m"}``; ``navigation`` ``{"filter": "kalman", "speed_walk_m_s_per_sqrt_s",
    "yaw_rate_walk_rad_s_per_sqrt_s", "current_walk_m_s_per_sqrt_s", "position_sigma_m",
    "heading_sigma_rad", "speed_sigma_m_s", "yaw_rate_sigma_rad_s",
    "initial_current_sigma_m_s"}`` (SI units; the sigmas default to the noise's), a Kalman
    filter between the sensors and the controller; ``path`` ``{"path": <path dict>,
    "speed_m_s" m/s, "s0_m" m, "t0_s" s}``, a curved path flown instead of the controller's
    line (the path dict ``{"kind": "segment" | "arc" | "circle" | "rounded" | "spline", ...}``;
    hold sampling only; not with ``waypoints``). A bad part is refused by name (ConfigError). Immutable; compares
    by its parts, pickles and copies; a Simulator copies it, so one World flown by several
    simulators starts each the same."""

    def __new__(
        cls,
        current_m_s: ArrayLike2,
        *,
        current_drift: Mapping[str, float | int] | None = None,
        limits: Mapping[str, Sequence[float]] | None = None,
        anti_windup: bool | None = None,
        noise: Mapping[str, float | int] | None = None,
        quadratic_damping: Sequence[float] | None = None,
        rudder_lift: Literal["constant", "speed_squared"] = "constant",
        waypoints: Mapping[str, object] | None = None,
        actuator_dynamics: Mapping[str, float | Sequence[float] | None] | None = None,
        navigation: Mapping[str, float | str] | None = None,
        path: Mapping[str, Any] | None = None,
    ) -> World: ...
    def __reduce__(self) -> tuple[object, tuple[object, ...]]: ...
    def __eq__(self, value: object, /) -> bool: ...
    @property
    def current_m_s(self) -> tuple[float, float]:
        """The current (NED, m/s): constant, or the mean of a drifting one."""
    @property
    def current_drift(self) -> dict[str, float | int] | None: ...
    @property
    def limits(self) -> dict[str, list[float]] | None: ...
    @property
    def actuator_dynamics(self) -> dict[str, float | list[float] | None] | None: ...
    @property
    def anti_windup(self) -> bool: ...
    @property
    def noise(self) -> dict[str, float | int] | None: ...
    @property
    def navigation(self) -> dict[str, float | str] | None: ...
    @property
    def quadratic_damping(self) -> tuple[float, float, float] | None: ...
    @property
    def rudder_lift(self) -> Literal["constant", "speed_squared"]: ...
    @property
    def waypoints(self) -> dict[str, Any] | None: ...
    @property
    def path(self) -> dict[str, Any] | None:
        """The curved path ``{"path", "speed_m_s", "s0_m", "t0_s"}``, every key filled in."""

@final
class Simulator:
    """Fixed-step RK4 plant plus controller. ``sampling='hold'`` samples the controller once per
    step (zero-order hold, as an embedded autopilot); ``'continuous'`` evaluates it in every RK4
    stage (the closed loop of Theorem 1).

    The initial state is ``initial_state`` (the pivot point's) or ``hand_position_m`` with
    ``heading_rad`` and ``velocity`` (default 0). The simulator steps its own copies of the
    vessel and the controller; ``controller`` returns a copy. Pickles and copies with its whole
    state. While ``run`` holds it (another thread), reading it raises SimulatorBusyError."""

    def __new__(
        cls,
        vessel: Vessel,
        controller: Controller | IlosController,
        world: World | ArrayLike2,
        initial_state: Sequence[float] | FloatArray | None = None,
        dt_s: float | None = None,
        sampling: Literal["hold", "continuous"] = "hold",
        t0_s: float = 0.0,
        *,
        hand_position_m: ArrayLike2 | None = None,
        heading_rad: float | None = None,
        velocity: Sequence[float] | FloatArray | None = None,
    ) -> Simulator:
        """``dt_s`` is required; a None default only lets it follow the optional
        ``initial_state``. ``world`` is a ``World`` (current, limits, noise, the plant's terms
        beyond the model, waypoints) or a plain current ``[V_x, V_y]`` (NED, m/s) for the
        paper's world."""
    @property
    def controller(self) -> Controller | IlosController: ...
    def __reduce__(self) -> tuple[object, tuple[object, ...]]: ...
    def step(self) -> None: ...
    @property
    def t_s(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def state(self) -> FloatArray: ...
    @property
    def output(self) -> ControlOutput: ...
    @property
    def dt_s(self) -> float: ...
    @property
    def vessel(self) -> Vessel:
        """A copy of the vessel the simulator integrates (the plant, which may differ from the
        controller's model)."""
    @property
    def world(self) -> World:
        """The World this simulator was built in (its description, not where a drifting
        current has drifted to)."""
    @property
    def on_path(self) -> OnPath | None:
        """On a curved path: the arc length and leg the controller is measured at now and the
        quasi-steady heading and yaw rate there (None where none exists); None without one."""
    @property
    def current_m_s(self) -> FloatArray:
        """The true current now (NED, m/s); a new array."""
    @property
    def sampling(self) -> Literal["hold", "continuous"]:
        """``"hold"`` or ``"continuous"``."""
    @property
    def last_verdict(self) -> dict[str, Any] | None:
        """The verdict of the last ``run(..., criterion=...)`` (``judge_convergence``'s dict
        with ``settling_time_s`` and ``planned_steps``), judged on every step; None before."""
    def steps_for(self, duration_s: float) -> int:
        """Steps ``run(duration_s)`` takes: ``duration_s / dt_s`` rounded half away from zero,
        at least one."""
    def check(self, *, preflight_s: float | None = None) -> ConditionReport:
        """The conditions of the controller flown, in the mean current, for this simulator
        (sampled loop included); with ``preflight_s`` the start flown on a copy."""
    def run(
        self,
        duration_s: float,
        record_every: int = 1,
        progress: Callable[[float], object] | None = None,
        *,
        criterion: Mapping[str, float] | None = None,
    ) -> dict[str, FloatArray]:
        """Steps for ``duration_s`` (rounded to whole steps) with the GIL released; returns the
        samples this call produced, keyed by RUN_KEYS: every ``record_every``-th step (counted
        from step 0) and always the last. The start sample (step 0) comes only from a run that
        starts there, so consecutive runs concatenate with no time repeated.
        ``progress(fraction_done)`` is called about every 0.1 s and with 1.0 at the end; its
        exceptions, and Ctrl-C, stop the run and propagate carrying ``partial`` (the data so
        far). Raises ``MemoryError`` when the recording cannot be reserved, ``ConfigError``
        when it would exceed half of the memory the machine has."""
