"""Gains for a vessel of one's own: ``handpos tune`` (:func:`tune`).

The gains of the paper (k_p 0.5, k_v 10, k_I 0.007, l = 1 m) were chosen for the LAUV with
unlimited inputs. :func:`tune` chooses ``l``, ``k_v``, ``k_p`` and ``k_I`` of each axis for a
scenario's vessel, step and sampling, actuator limits and rates, current (its mean, and the
spread of a drifting one) and noise, from a derivation rather than a search, then verifies
the answer on the batch engine before it gives it.

# The derivation

**The loop to place.** With the feedback linearization of eq. (9) the hand position's velocity
relative to the water, ``xi_34``, obeys ``xi_34' = mu``, and the outer loop of eq. (12) (eq. (34)
for path following has the same form per axis) is ``mu = -k_v (xi_34 - [u_d, 0]) - k_p e -
k_I int e``. The error moves with the ground velocity, ``e' = xi_34 + V - [u_d, 0]``, so per axis

    e''' + k_v e'' + k_p e' + k_I e = V'' + k_v V',   E(s)/V(s) = s (s + k_v) / p(s),

with ``p(s) = s^3 + k_v s^2 + k_p s + k_I``, the polynomial of condition (15). It is placed as

    p(s) = (s + a) (s^2 + 2 zeta w s + w^2):
    k_v = a + 2 zeta w,   k_p = w^2 + 2 zeta w a,   k_I = a w^2          (:func:`place`)

with a fast real pole ``a`` (the velocity loop) and a dominant pair ``(w, zeta)`` (the position
loop and the current estimate). ``zeta`` = :data:`DAMPING` = 0.9 (the pair alone overshoots
by 0.15 %). The same pair on both axes, so a start's error shrinks along a straight line; the
fast pole per axis, because the along-track axis is flown by the thrust and the cross-track
axis by the rudder (at the crab angle, ``tau_u = c mu_x + s mu_y``, ``l tau_r = -s mu_x + c
mu_y``).

**The fast pole.** The velocity loop is an integrator ``k_v / s`` closed through what delays an
input: the zero-order hold (``dt/2`` on average), the actuator's lag ``T`` and the time its
rate limit ``R`` needs to slew the input's margin ``m`` at the steady state (``m / R``). With
that delay ``tau`` its phase margin is ``90 deg - k_v tau``; a margin of 60 deg gives

    a <= (pi / 6) / tau,   tau = dt/2 + T + m/R                            (:data:`PHASE_BUDGET_RAD`)

per axis. Measurement noise passed without a filter moves ``mu`` by
``sigma_mu = sqrt((k_v sigma_v)^2 + (k_p sigma_p)^2)`` a sample, ``sigma_v^2 = sigma_speed^2 +
(U_d sigma_psi)^2 + (l sigma_r)^2``; the input's jitter (``sigma_mu m11 / b11`` of thrust,
``sigma_mu / (l |tau_r per rad|)`` of rudder), at the fastest pair the pole allows, is kept
below :data:`NOISE_FRACTION` of its range. (With a filter the noise is the filter's; the runs
report the commands' jitter, ``thrust_cmd_jitter_n`` and ``rudder_cmd_jitter_deg``.)
``a`` is capped at :data:`FAST_POLE_CAP_1_S` (the paper's k_v): the settling time depends on
``w``, not on ``a`` (a faster velocity loop buys nothing the position loop needs, and asks for
forces). Last, the sampled-data condition with a margin: both fast poles are lowered until the
core's check of the hold-sampled loop (``largest_stable_dt_s``, the plant's loop of ``handpos
check`` and the controller's in every current of the spread) stays stable up to
:data:`SAMPLING_MARGIN` = 2 times the scenario's step.

**The dominant pair.** ``w <= a / SEPARATION`` on both axes (:data:`SEPARATION` = 5), so that the
position loop is slower than the velocity loop it commands, and ``w <= sqrt(c) / SEPARATION``,
``c = Y1 U_d^2 / l`` (the proof of Theorem 1): slower than the yaw dynamics the linearization
leaves, whose natural frequency about the crab angle that is: a position loop faster than the
heading can turn asks h to move sideways faster than the vessel can yaw. A drifting current needs ``w``
fast enough: a first-order Gauss-Markov current of correlation time ``tau_c`` and axis sigma
``sigma`` has the spectrum ``2 sigma^2 tau_c / (1 + (w tau_c)^2)``, so the error's variance is
``(1/pi) int_0^inf |E/V(jw)|^2 S(w) dw`` (:func:`drift_error_sigma_m`); ``3 sigma_e`` is kept
below half the verdict's position tolerance. Above that floor, ``w`` is what ``--settling-s``
asks for (a bisection on the scenario's own run: its settling time falls as ``w`` rises
until the approach at the approach speed dominates), or, without it, the scenario's own
gains' dominant pair: the tuned gains are at least as fast as those they start from.

**The rest.** ``l`` is kept unless condition (16) ``b = Y2 + X2/l > 0`` (or ``a > 0``) holds
with less than a factor :data:`HAND_DISTANCE_MARGIN` on ``l``. With actuator limits, no
shaping for getting under way, and a start that does not reach the line with the gains given,
the shaping is turned on (``steerage_speed = u_d / 2``, and ``wait_distance = 10 m`` for
tracking, README "Under way from every start"): from rest the paper's law asks for thrust
astern, which a propeller that does not reverse cannot give. Where the start converges it is
not added: a waiting reference delays a mission for the starts far behind it.
ILOS is tuned to the same pair (:mod:`handpos._tune_ilos`).

# What is refused

A specification no gains can meet raises :class:`TuneError` with the reason: a current of the
drift's spread as fast as the vessel at full thrust; a line speed that needs more thrust than
the limit (or less than its minimum) at the steady state, with the 10 % margin of
:data:`LIMIT_MARGIN`; a settling time below the time the vessel needs, at full thrust, to
reach the reference from its start.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from handpos import _tune_ilos
from handpos._format import float_text
from handpos._handpos import Vessel
from handpos.scenario import (ControllerConfig, GaussMarkovCurrentConfig, IlosConfig,
                              Scenario, ScenarioError, WaypointsConfig, curve_of)

__all__ = ["DAMPING", "FAST_POLE_CAP_1_S", "HAND_DISTANCE_MARGIN", "LIMIT_MARGIN",
           "NOISE_FRACTION", "PHASE_BUDGET_RAD", "SEPARATION", "AxisDesign", "TuneError",
           "TuneResult", "dominant_pair", "drift_error_sigma_m", "place", "poles", "tune"]

DAMPING = 0.9
"""zeta of the dominant pair: the pair alone overshoots by exp(-pi zeta / sqrt(1 - zeta^2)),
0.15 %."""
PHASE_BUDGET_RAD = math.pi / 6
"""The phase the velocity loop's delay may take at its crossover: a phase margin of 60 deg."""
SEPARATION = 5.0
"""The fast pole at least this many times the dominant pair's w."""
FAST_POLE_CAP_1_S = 10.0
"""The fast pole at most the paper's k_v (1/s)."""
HAND_DISTANCE_MARGIN = 2.0
"""l at least this factor above the smallest l of condition (16)."""
LIMIT_MARGIN = 0.1
"""The steady inputs stay this fraction of the range inside the limits."""
NOISE_FRACTION = 0.05
"""Unfiltered noise may move an input by this fraction of its range (RMS, per sample)."""
DRIFT_SIGMAS = 3.0
DRIFT_FRACTION = 0.5
"""A drifting current's error: DRIFT_SIGMAS sigma within DRIFT_FRACTION of the tolerance."""
WAIT_DISTANCE_M = 10.0
"""The waiting reference's distance the tune turns on (as the shipped usv and lauv-realistic)."""
SAMPLING_MARGIN = 2.0
"""The sampled loop stays stable up to this many times the scenario's step."""
SEARCH_POINTS = 9
"""Grid points of the search for ``--settling-s`` before the bisection."""
SWITCH_STEPS = 5
"""An input that goes from one limit to the other within this many steps switched (the rule
of the pre-flight's ``preflight_inputs``)."""

FloatArray = npt.NDArray[np.float64]


class TuneError(ScenarioError):
    """A specification no gains can meet; the message says why."""


# ------------------------------------------------------------------------------ the loop
def place(a_1_s: float, omega_rad_s: float, zeta: float = DAMPING) -> tuple[float, float, float]:
    """``(k_v, k_p, k_I)`` with ``s^3 + k_v s^2 + k_p s + k_I = (s + a)(s^2 + 2 zeta w s +
    w^2)``."""
    for name, value in (("a_1_s", a_1_s), ("omega_rad_s", omega_rad_s), ("zeta", zeta)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
    w = omega_rad_s
    return a_1_s + 2.0 * zeta * w, w * w + 2.0 * zeta * w * a_1_s, a_1_s * w * w


def poles(kv: float, kp: float, ki: float) -> list[complex]:
    """The roots of ``s^3 + k_v s^2 + k_p s + k_I`` (condition (15)'s polynomial), slowest
    first."""
    roots = np.roots([1.0, kv, kp, ki])
    return sorted((complex(r) for r in roots), key=lambda r: (abs(r.real), r.imag))


def dominant_pair(kv: float, kp: float, ki: float) -> tuple[float, float]:
    """``(w, zeta)`` of the two slowest poles (``w^2`` their product, ``2 zeta w`` minus their
    sum), as :func:`place` would have placed them."""
    r1, r2 = poles(kv, kp, ki)[:2]
    product = (r1 * r2).real
    total = -(r1 + r2).real
    w = math.sqrt(max(product, 0.0))
    return w, (total / (2.0 * w) if w > 0.0 else math.inf)


def drift_error_sigma_m(kv: float, kp: float, ki: float, sigma_m_s: float,
                        time_constant_s: float) -> float:
    """The standard deviation of one axis's error (m) in a first-order Gauss-Markov current of
    that axis's ``sigma_m_s`` and correlation time ``time_constant_s``: ``sqrt((1/pi) int_0^inf
    |E/V(jw)|^2 2 sigma^2 tau / (1 + (w tau)^2) dw)`` with ``E/V = s (s + k_v) / p(s)``, on a
    logarithmic grid (the trapezoid in ``log w``)."""
    if sigma_m_s == 0.0:
        return 0.0
    w = np.logspace(-7, 4, 6000)
    s = 1j * w
    h = s * (s + kv) / (s ** 3 + kv * s ** 2 + kp * s + ki)
    spectrum = 2.0 * sigma_m_s ** 2 * time_constant_s / (1.0 + (w * time_constant_s) ** 2)
    integrand = np.abs(h) ** 2 * spectrum * w  # d w = w d(log w)
    log_w = np.log(w)
    variance = float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(log_w))) / math.pi
    return math.sqrt(variance)


# ------------------------------------------------------------------------------ the design
@dataclasses.dataclass(frozen=True)
class AxisDesign:
    """One axis's placement: the fast pole, the dominant pair, the gains, and the bounds on the
    fast pole (name -> 1/s) with the one that binds."""

    axis: str
    a_1_s: float
    omega_rad_s: float
    zeta: float
    kv: float
    kp: float
    ki: float
    bounds_1_s: dict[str, float]

    @property
    def binding(self) -> str:
        return min(self.bounds_1_s, key=lambda k: self.bounds_1_s[k])

    @property
    def poles(self) -> list[complex]:
        return poles(self.kv, self.kp, self.ki)

    def to_json(self) -> dict[str, Any]:
        return {"axis": self.axis, "fast_pole_1_s": self.a_1_s,
                "omega_rad_s": self.omega_rad_s, "zeta": self.zeta,
                "kv": self.kv, "kp": self.kp, "ki": self.ki,
                "fast_pole_bounds_1_s": self.bounds_1_s, "fast_pole_bound": self.binding,
                "poles": [[p.real, p.imag] for p in self.poles]}


@dataclasses.dataclass
class _World:
    """What the derivation reads of a scenario."""

    scenario: Scenario
    vessel: Vessel  # the controller's model
    plant: Vessel
    dt_s: float
    hold: bool
    legs: list[tuple[float, float]]  # (course rad, speed m/s)
    currents: list[tuple[float, float]]  # the mean, and the corners of a drift's spread
    drift: GaussMarkovCurrentConfig | None
    quadratic: tuple[float, float, float]

    @property
    def mean_current(self) -> tuple[float, float]:
        return self.currents[0]


def _world(scenario: Scenario) -> _World:
    vessel, _, simulator = scenario.build()
    trajectory = scenario.trajectory
    if isinstance(trajectory, WaypointsConfig):
        legs = []
        for i in range(len(trajectory.points_m) - 1):
            (x0, y0), (x1, y1) = trajectory.points_m[i], trajectory.points_m[i + 1]
            legs.append((math.atan2(y1 - y0, x1 - x0), trajectory.speeds_m_s[i]))
    else:
        legs = [(trajectory.course_rad, trajectory.speed_m_s)]
    current = scenario.current
    mean = (float(current.velocity_m_s[0]), float(current.velocity_m_s[1]))
    currents = [mean]
    drift = current if isinstance(current, GaussMarkovCurrentConfig) else None
    if drift is not None:  # the corners of the spread: speed and direction at +-3 sigma
        speed = math.hypot(*mean)
        direction = math.atan2(mean[1], mean[0])
        for ds in (-DRIFT_SIGMAS, DRIFT_SIGMAS):
            for dd in (-DRIFT_SIGMAS, DRIFT_SIGMAS):
                s = max(0.0, speed + ds * drift.speed_sigma_m_s)
                d = direction + dd * drift.direction_sigma_rad
                currents.append((s * math.cos(d), s * math.sin(d)))
    return _World(scenario=scenario, vessel=vessel, plant=simulator.vessel,
                  dt_s=scenario.simulation.dt_s, hold=scenario.simulation.sampling == "hold",
                  legs=legs, currents=currents, drift=drift,
                  quadratic=tuple(scenario.plant.quadratic_damping))  # type: ignore[arg-type]


def _line_frame(v: tuple[float, float], course_rad: float) -> tuple[float, float]:
    c, s = math.cos(course_rad), math.sin(course_rad)
    return c * v[0] + s * v[1], -s * v[0] + c * v[1]


def _relative_speed(course_rad: float, speed_m_s: float, current: tuple[float, float]) -> float:
    """U_d: the speed through the water that holds h at u_d over ground (tracking)."""
    vx, vy = _line_frame(current, course_rad)
    return math.hypot(speed_m_s - vx, vy)


def max_speed_m_s(plant: Vessel, thrust_max_n: float, x_uu: float) -> float:
    """The speed through the water the plant reaches at full thrust: the root of
    ``d11 U + (-X_uu) U^2 = b11 T_max`` (the surge of eq. (1) at rest in yaw and sway)."""
    k = plant.coefficients
    d11, b11 = k["d11"], k["b11"]
    quad = -x_uu
    force = b11 * thrust_max_n
    if force <= 0.0:
        return 0.0
    if quad <= 0.0:
        return force / d11
    return (-d11 + math.sqrt(d11 * d11 + 4.0 * quad * force)) / (2.0 * quad)


def _steady_thrust_n(plant: Vessel, speed_m_s: float, x_uu: float) -> float:
    k = plant.coefficients
    return (k["d11"] * speed_m_s - x_uu * speed_m_s * abs(speed_m_s)) / k["b11"]


def _refuse(scenario: Scenario, message: str) -> TuneError:
    return TuneError(f"{scenario.source}: handpos tune: {message}", source=scenario.source)


def _feasible(world: _World, settling_s: float | None) -> dict[str, Any]:
    """The refusals of the module doc; returns what they computed (for the report)."""
    sc = world.scenario
    out: dict[str, Any] = {}
    thrust = sc.actuators.thrust_n
    x_uu = world.quadratic[0]
    u_max = max_speed_m_s(world.plant, thrust[1], x_uu) if thrust is not None else math.inf
    out["max_speed_m_s"] = u_max if math.isfinite(u_max) else None
    fastest = max(math.hypot(*v) for v in world.currents)
    if fastest >= u_max:
        raise _refuse(sc, f"a current of {fastest:.3g} m/s (the drift's spread included) is as "
                          f"fast as the vessel: the thrust limit {thrust[1] if thrust else 0:g} N "
                          f"gives at most {u_max:.3g} m/s through the water")
    worst_u = 0.0
    for course, speed in world.legs:
        for v in world.currents:
            vx, _ = _line_frame(v, course)
            if speed <= vx:
                raise _refuse(sc, f"u_d = {speed:g} m/s is not faster than the current along the "
                                  f"line ({vx:.3g} m/s): h cannot move ahead at u_d (Assumption 7)")
            worst_u = max(worst_u, _relative_speed(course, speed, v))
    out["worst_relative_speed_m_s"] = worst_u
    if thrust is not None:
        lo, hi = thrust
        margin = LIMIT_MARGIN * (hi - lo)
        needed = _steady_thrust_n(world.plant, worst_u, x_uu)
        out["worst_steady_thrust_n"] = needed
        if needed > hi - margin:
            raise _refuse(sc, f"the steady state needs {needed:.3g} N of thrust (U_d = "
                              f"{worst_u:.3g} m/s in the worst current of the spread), more than "
                              f"the limit {hi:g} N less its {LIMIT_MARGIN:.0%} margin: no gains "
                              "can hold the line at this speed; lower [trajectory] speed")
        least = min(_steady_thrust_n(world.plant, _relative_speed(c, s, v), x_uu)
                    for c, s in world.legs for v in world.currents)
        if least < lo + margin:
            raise _refuse(sc, f"the steady state needs {least:.3g} N of thrust, less than the "
                              f"limit {lo:g} N plus its {LIMIT_MARGIN:.0%} margin")
    rudder = sc.actuators.rudder_rad
    if rudder is not None:
        margin = LIMIT_MARGIN * (rudder[1] - rudder[0])
        if not rudder[0] + margin < 0.0 < rudder[1] - margin:
            raise _refuse(sc, f"the steady state needs the rudder at 0 deg (r = v_r = 0), not "
                              f"{LIMIT_MARGIN:.0%} of the range inside [actuators] rudder_deg = "
                              f"{[round(math.degrees(x), 6) for x in rudder]}")
    # The fastest the start can reach the reference: h at most U_max + |V| over ground.
    h0 = _start_hand(sc)
    reach = u_max + fastest
    t_min = _reach_time_s(sc, h0, reach)
    out["least_settling_s"] = t_min
    if settling_s is not None and math.isfinite(t_min) and settling_s < t_min:
        raise _refuse(sc, f"--settling-s {settling_s:g}: the thrust limit allows no less than "
                          f"{t_min:.3g} s from this start (h moves at most {reach:.3g} m/s over "
                          "ground: the vessel's top speed plus the current)")
    return out


def _start_hand(sc: Scenario) -> tuple[float, float]:
    initial = sc.initial
    if initial.hand_position_m is not None:
        return initial.hand_position_m
    l = sc.controller.hand_distance_m  # 0 for ILOS, which steers the pivot point
    x, y = initial.position_m or (0.0, 0.0)
    return x + l * math.cos(initial.heading_rad), y + l * math.sin(initial.heading_rad)


def _reach_time_s(sc: Scenario, h0: tuple[float, float], speed_m_s: float) -> float:
    """The least t at which a point leaving h0 at ``speed_m_s`` meets the reference (tracking)
    or the line (path following) of the first leg."""
    if not math.isfinite(speed_m_s):
        return 0.0
    trajectory = sc.trajectory
    if isinstance(trajectory, WaypointsConfig):
        start, (x1, y1) = trajectory.points_m[0], trajectory.points_m[1]
        course = math.atan2(y1 - start[1], x1 - start[0])
        ref_speed, t0 = trajectory.speeds_m_s[0], trajectory.t0_s
    else:
        start, course = trajectory.start_m, trajectory.course_rad
        ref_speed, t0 = trajectory.speed_m_s, 0.0
    dx, dy = h0[0] - start[0], h0[1] - start[1]
    along, cross = _line_frame((dx, dy), course)
    mode = sc.controller.mode
    if mode != "tracking":
        return abs(cross) / speed_m_s
    if speed_m_s <= ref_speed:
        return math.inf
    # |(ref_speed (t - t0) - along, -cross)| = speed t: the positive root.
    a = speed_m_s ** 2 - ref_speed ** 2
    b = 2.0 * ref_speed * (ref_speed * t0 + along)
    c = -((ref_speed * t0 + along) ** 2 + cross ** 2)
    return (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)


def _hand_distance(world: _World, given_m: float) -> tuple[float, str]:
    """l: the scenario's, unless (16) holds with less than HAND_DISTANCE_MARGIN on it."""
    k = world.vessel.coefficients
    least = 0.0
    if k["X2"] < 0.0:  # b = Y2 + X2 / l > 0
        least = max(least, -k["X2"] / k["Y2"])
    if k["X1"] > 1.0:  # a = (Y1 - (X1 - 1)/l) U_d > 0
        least = max(least, (k["X1"] - 1.0) / k["Y1"])
    wanted = HAND_DISTANCE_MARGIN * least
    if given_m >= wanted:
        return given_m, f"kept: (16) needs l > {least:.3g} m"
    chosen = math.ceil(wanted / 0.05) * 0.05
    return chosen, f"raised from {given_m:g} m: (16) needs l > {least:.3g} m, x{HAND_DISTANCE_MARGIN:g}"


def _noise_sigma_v(sc: Scenario, l_m: float, speed_m_s: float) -> tuple[float, float] | None:
    """(sigma_v, sigma_p) the controller sees a sample, without a filter; None with a filter or
    no noise."""
    n = sc.noise
    if not n.active or sc.navigation.filter != "none":
        return None
    sigma_v = math.sqrt(n.speed_m_s ** 2 + (speed_m_s * n.heading_rad) ** 2
                        + (l_m * n.yaw_rate_rad_s) ** 2)
    return sigma_v, n.position_m


def _noise_bound_1_s(sigma_v: float, sigma_p: float, jitter_m_s2: float) -> float:
    """The largest fast pole ``a`` whose loop, at the fastest pair it allows (``w = a /
    SEPARATION``), moves mu by at most ``jitter_m_s2`` a sample (RMS) from white measurement
    noise: ``sqrt((k_v sigma_v)^2 + (k_p sigma_p)^2)``, increasing in ``a`` (bisection)."""
    def jitter(a: float) -> float:
        kv, kp, _ = place(a, a / SEPARATION)
        return math.hypot(kv * sigma_v, kp * sigma_p)

    lo, hi = 0.0, FAST_POLE_CAP_1_S
    if jitter(hi) <= jitter_m_s2:
        return math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if jitter(mid) <= jitter_m_s2 else (lo, mid)
    return lo


def _fast_pole_bounds(world: _World, l_m: float) -> dict[str, dict[str, float]]:
    """Per axis ("along": thrust, "cross": rudder), the bounds of the module doc (1/s)."""
    sc = world.scenario
    act = sc.actuators
    k = world.vessel.coefficients
    hold_s = world.dt_s / 2.0 if world.hold else 0.0
    u_ref = max(s for _, s in world.legs)
    worst_u = max(_relative_speed(c, s, v) for c, s in world.legs for v in world.currents)
    steady_thrust = _steady_thrust_n(world.plant, worst_u, world.quadratic[0])
    noise = _noise_sigma_v(sc, l_m, u_ref)
    out: dict[str, dict[str, float]] = {}
    for axis in ("along", "cross"):
        if axis == "along":
            lag = act.thrust_time_constant_s or 0.0
            limits, rate = act.thrust_n, act.thrust_rate_n_s
            margin = (min(limits[1] - steady_thrust, steady_thrust - limits[0])
                      if limits is not None else None)
            per_input = k["tau_u_per_thrust"]  # m/s^2 of h per N
        else:
            lag = act.rudder_time_constant_s or 0.0
            limits = act.rudder_rad
            rate = None if act.rudder_rate_deg_s is None else math.radians(act.rudder_rate_deg_s)
            margin = min(limits[1], -limits[0]) if limits is not None else None
            per_input = l_m * abs(k["tau_r_per_rudder"])  # m/s^2 of h per rad
        # The rate limit as the delay of slewing the whole margin: conservative for small
        # signals, which it does not limit, it keeps a large swing out of a limit cycle and
        # the velocity loop slow against the noise a navigation filter still passes.
        slew = margin / rate if (rate is not None and margin is not None) else 0.0
        delay = hold_s + lag + slew
        bounds = {"cap": FAST_POLE_CAP_1_S}
        if delay > 0.0:
            name = "rate" if slew >= max(lag, hold_s) else "lag" if lag >= hold_s else "hold"
            bounds[name] = PHASE_BUDGET_RAD / delay
        if noise is not None and limits is not None:
            jitter_allowed = NOISE_FRACTION * (limits[1] - limits[0]) * per_input  # m/s^2
            bounds["noise"] = _noise_bound_1_s(*noise, jitter_allowed)
        out[axis] = bounds
    return out


def _sampled_bound(sc: Scenario, world: _World, l_m: float, fast: dict[str, float],
                   bounds: dict[str, dict[str, float]]) -> None:
    """A first guess of the sampled loop's bound on the fast poles, at the fastest pair they
    allow (no runs needed): :func:`_sampled_margin_ok` until it holds."""
    if not isinstance(sc.controller, ControllerConfig):
        return
    for _ in range(12):
        w = min(min(fast.values()), _zero_dynamics_rad_s(world, l_m)) / SEPARATION
        designs = {axis: AxisDesign(axis, fast[axis], w, DAMPING, *place(fast[axis], w),
                                    bounds[axis]) for axis in fast}
        if _sampled_margin_ok(_tuned_scenario(sc, l_m, designs, None, {}), world, fast, bounds):
            return


def _sampled_margin_ok(tuned: Scenario, world: _World, fast: dict[str, float],
                       bounds: dict[str, dict[str, float]]) -> bool:
    """Whether the tuned loop's sampled check holds up to SAMPLING_MARGIN times the step; if
    not, both fast poles are lowered by the shortfall (``bounds[axis]["sampled_loop"]``)."""
    if not world.hold or not isinstance(tuned.controller, ControllerConfig):
        return True
    _, controller, simulator = tuned.build()
    # The simulator's check is handpos check's (the plant's loop); the corners of a drift's
    # spread are the controller's.
    largest = min([simulator.check()["largest_stable_dt_s"] or math.inf]
                  + [controller.check(list(v), world.dt_s)["largest_stable_dt_s"] or math.inf
                     for v in world.currents])
    if largest >= SAMPLING_MARGIN * world.dt_s:
        return True
    factor = 0.95 * largest / (SAMPLING_MARGIN * world.dt_s)
    for axis in fast:
        fast[axis] *= factor
        bounds[axis]["sampled_loop"] = fast[axis]
    return False


def _zero_dynamics_rad_s(world: _World, l_m: float) -> float:
    """sqrt(c), c = Y1 U_d^2 / l (the proof of Theorem 1; the slowest over the legs and the
    currents): the natural frequency of the yaw dynamics the linearization leaves, about the
    crab angle."""
    y1 = world.vessel.coefficients["Y1"]
    slowest = min(_relative_speed(c, s, v) for c, s in world.legs for v in world.currents)
    return math.sqrt(max(y1, 0.0) * slowest ** 2 / l_m)


def _axis_sigmas(world: _World) -> list[tuple[float, float]]:
    """Per leg, the (along, cross) sigma of a drifting current in the line frame (m/s)."""
    drift = world.drift
    if drift is None:
        return []
    mean = world.mean_current
    speed = math.hypot(*mean)
    out = []
    for course, _ in world.legs:
        vx, vy = _line_frame(mean, course)
        ux, uy = (vx / speed, vy / speed) if speed > 0 else (math.sqrt(0.5), math.sqrt(0.5))
        turn = speed * drift.direction_sigma_rad
        out.append((math.hypot(drift.speed_sigma_m_s * ux, turn * uy),
                    math.hypot(drift.speed_sigma_m_s * uy, turn * ux)))
    return out


def _drift_floor(world: _World, fast: Mapping[str, float], tolerance_m: float,
                 omega_max: float) -> tuple[float, float]:
    """The least w whose drift error (3 sigma) is within DRIFT_FRACTION of the tolerance on
    every leg and axis, and that error at w; (0, 0) without a drift."""
    sigmas = _axis_sigmas(world)
    if not sigmas:
        return 0.0, 0.0
    tau = world.drift.time_constant_s  # type: ignore[union-attr]

    def error(w: float) -> float:
        worst = 0.0
        for along, cross in sigmas:
            for axis, sigma in (("along", along), ("cross", cross)):
                kv, kp, ki = place(fast[axis], w)
                worst = max(worst, DRIFT_SIGMAS * drift_error_sigma_m(kv, kp, ki, sigma, tau))
        return worst

    goal = DRIFT_FRACTION * tolerance_m
    if error(omega_max) > goal:
        return omega_max, error(omega_max)
    lo, hi = omega_max * 1e-4, omega_max
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if error(mid) <= goal else (mid, hi)
    return hi, error(hi)


# ------------------------------------------------------------------------------ scenarios
def _tuned_scenario(sc: Scenario, l_m: float, designs: Mapping[str, AxisDesign],
                    ilos: Mapping[str, float] | None, shaping: Mapping[str, float],
                    name: str | None = None) -> Scenario:
    data = sc.to_dict()
    ctl = data["controller"]
    if ctl["mode"] == "ilos":
        assert ilos is not None
        ctl.update({_tune_ilos.SCENARIO_KEYS[k]: _round(v) for k, v in ilos.items()})
    else:
        ctl.update({"hand_distance": _round(l_m),
                    "kv": [_round(designs["along"].kv), _round(designs["cross"].kv)],
                    "kp": [_round(designs["along"].kp), _round(designs["cross"].kp)],
                    "ki": [_round(designs["along"].ki), _round(designs["cross"].ki)]})
        ctl.update(shaping)
    gains = {"hand_distance": _round(l_m),
             "kv": [_round(designs["along"].kv), _round(designs["cross"].kv)],
             "kp": [_round(designs["along"].kp), _round(designs["cross"].kp)],
             "ki": [_round(designs["along"].ki), _round(designs["cross"].ki)]}
    compare: dict[str, Any] = {"tracking": dict(gains), "path_following": dict(gains)}
    if ilos is not None:
        compare["ilos"] = {_tune_ilos.SCENARIO_KEYS[k]: _round(v) for k, v in ilos.items()}
    data["compare"] = compare
    data["name"] = name or f"{sc.name}-tuned"
    base = sc.description or sc.name
    suffix = "; gains from handpos tune"
    data["description"] = base if base.endswith(suffix) else base + suffix
    return Scenario.from_dict(data, source=f"{data['name']} (tuned)")


def _round(value: float) -> float:
    """Four significant digits: the file says what was placed, not the float noise."""
    return float(f"{value:.4g}")


# ------------------------------------------------------------------------------ verifying
def _switches(x: FloatArray, limits: Sequence[float] | None) -> int:
    """How often ``x`` goes from one limit to the other within SWITCH_STEPS samples."""
    if limits is None or len(x) == 0:
        return 0
    lo, hi = limits
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    side = np.where(x >= hi - tol, 1, np.where(x <= lo + tol, -1, 0))
    idx = np.flatnonzero(side)
    if len(idx) < 2:
        return 0
    s = side[idx]
    flips = (s[1:] != s[:-1]) & (np.diff(idx) <= SWITCH_STEPS)
    return int(np.count_nonzero(flips))


def _jitter(x: Any) -> float:
    return float(np.sqrt(np.mean(np.diff(np.asarray(x, dtype=np.float64)) ** 2) / 2.0))


def _own_run(sc: Scenario) -> dict[str, Any]:
    """The scenario's run from its own start, as ``handpos run`` flies it."""
    result = sc.run()
    s = result.summary
    n = len(result["t"])
    half = slice(n // 2, None)
    thrust_limits = sc.actuators.thrust_n
    rudder_limits = sc.actuators.rudder_rad
    window = slice(int(n * 0.9), None)
    e = np.hypot(result["cross_track_error"], result["along_track_error"])
    judged = n - int(n * 0.9) > 2
    return {
        "converged": bool(result.converged),
        "failed": (s.get("convergence") or {}).get("failed"),
        "settling_time_s": s.get("settling_time_s"),
        "saturated_time_s": s.get("saturated_time_s"),
        "worst_position_error_m": float(np.max(e[window])) if judged else None,
        "thrust_switches": _switches(np.asarray(result["thrust"][half]), thrust_limits),
        "rudder_switches": _switches(np.asarray(result["rudder"][half]), rudder_limits),
        # The commands' step-to-step change in the window, over sqrt(2): the per-sample jitter
        # of a white one, what measurement noise does to them (the actuators smooth it).
        "thrust_cmd_jitter_n": _jitter(result["thrust_cmd"][window]) if judged else None,
        "rudder_cmd_jitter_deg": math.degrees(_jitter(result["rudder_cmd"][window]))
        if judged else None,
    }


def _settling(sc: Scenario) -> float:
    """The own run's settling time (s), inf when it does not converge."""
    run = _own_run(sc)
    t = run["settling_time_s"]
    return float(t) if run["converged"] and t is not None else math.inf


def _verify(scenarios: Mapping[str, Scenario], headings: int, positions: int, radius_m: float,
            workers: int | None,
            progress: Callable[[str, int, int], object] | None) -> dict[str, Any]:
    """The sweep of starts of every scenario given: ``headings`` initial headings all around x
    ``positions`` hand positions drawn uniformly in a disk of ``radius_m`` about the start of
    the first leg, from the scenario's initial velocity; a drifting current draws its own
    realisation (its seed) for every run. Returns name -> (summary, table)."""
    from handpos import sweeps

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="handpos-tune-") as folder:
        for name, sc in scenarios.items():
            path = Path(folder) / f"{name}.toml"
            path.write_text(sc.to_toml_str(), encoding="utf-8")
            centre = _first_point(sc)
            spec: dict[str, Any] = {
                "base": os.fspath(path), "seed": 1, "samples": positions,
                "description": f"handpos tune: verification of {name}",
                "vary": {"initial.heading_deg": {"grid": [0.0, 360.0 - 360.0 / headings,
                                                          headings]},
                         "initial.hand_position": {"disk": {"centre": list(centre),
                                                            "radius": radius_m}}}}
            if sc.initial.hand_position_m is None:
                spec["vary"]["initial.position"] = spec["vary"].pop("initial.hand_position")
            done = (lambda d, t, n=name: progress(n, d, t)) if progress is not None else None
            result = sweeps.sweep(spec, workers=workers, figures=False, progress=done)
            out[name] = {"summary": result.summary, "table": result.table}
    return out


def _first_point(sc: Scenario) -> tuple[float, float]:
    t = sc.trajectory
    return t.points_m[0] if isinstance(t, WaypointsConfig) else t.start_m


def _sweep_digest(verified: Mapping[str, Any]) -> dict[str, Any]:
    s = verified["summary"]
    table = verified["table"]
    worst: dict[str, Any] | None = None
    converged = np.asarray(table["converged"], dtype=bool)
    error = np.asarray(table["worst_position_error_m"], dtype=np.float64)
    if len(error):
        score = np.where(np.isfinite(error), error, np.inf)
        i = int(np.argmax(np.where(~converged, np.inf, score))) if (~converged).any() \
            else int(np.argmax(score))
        worst = {"run": int(table["run"][i]), "converged": bool(converged[i]),
                 "failed": table["failed"][i],
                 "heading_deg": float(table["initial.heading_deg"][i]),
                 "worst_position_error_m": float(error[i]),
                 "settling_time_s": float(table["settling_time_s"][i])}
        for key in ("initial.hand_position[0]", "initial.hand_position[1]",
                    "initial.position[0]", "initial.position[1]"):
            if key in table:
                worst[key] = float(table[key][i])
    return {"runs": s["runs"], "converged": s["converged"],
            "fraction_converged": s["fraction_converged"],
            "not_converged_because": s.get("not_converged_because", {}),
            "settling_time_s": s["settling_time_s"],
            "saturated_time_s": s["peaks"].get("saturated_time_s"),
            "worst": worst}


# ------------------------------------------------------------------------------ the result
@dataclasses.dataclass
class TuneResult:
    """What :func:`tune` gives: the tuned scenario, the design, and the checks of both."""

    scenario: Scenario
    original: Scenario
    settling_s: float | None
    hand_distance_m: float
    hand_distance_reason: str
    designs: dict[str, AxisDesign]
    ilos: dict[str, float] | None
    shaping: dict[str, float]
    feasibility: dict[str, Any]
    drift: dict[str, Any]
    limited_by: list[str]
    conditions: list[dict[str, Any]]
    vessel_conditions: list[str]
    own_run: dict[str, dict[str, Any]]
    verification: dict[str, dict[str, Any]] | None
    verification_settings: dict[str, Any]
    settling_before: FloatArray = dataclasses.field(repr=False, default_factory=lambda: np.empty(0))
    settling_after: FloatArray = dataclasses.field(repr=False, default_factory=lambda: np.empty(0))
    elapsed_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        before = self.original.controller
        return {
            "scenario": self.original.name,
            "tuned_scenario": self.scenario.name,
            "settling_s_asked": self.settling_s,
            "hand_distance_m": self.hand_distance_m,
            "hand_distance": self.hand_distance_reason,
            "axes": {k: d.to_json() for k, d in self.designs.items()},
            "gains_before": _gains(before),
            "gains_after": _gains(self.scenario.controller),
            "ilos": self.ilos,
            "shaping_added": self.shaping,
            "feasibility": self.feasibility,
            "drift": self.drift,
            "limited_by": self.limited_by,
            "conditions": self.conditions,
            "vessel_conditions_failing": self.vessel_conditions,
            "own_run": self.own_run,
            "verification": self.verification,
            "verification_settings": self.verification_settings,
        }

    def poles_before(self, axis: str) -> list[complex] | None:
        """The poles of ``axis`` ("along", "cross") with the gains the scenario had; None for
        ILOS."""
        c = self.original.controller
        if not isinstance(c, ControllerConfig):
            return None
        i = 0 if axis == "along" else 1
        return poles(c.kv[i], c.kp[i], c.ki[i])

    def write(self, folder: str | os.PathLike[str], *, figures: bool = True) -> list[Path]:
        """``tune.json`` and (``figures``) ``poles.png`` and ``settling.png`` in ``folder``
        (created if needed); the paths written."""
        return write_report(self, folder, figures=figures)

    def toml_text(self, command: str) -> str:
        """The tuned scenario file, with a header saying how it was tuned."""
        a, c = self.designs["along"], self.designs["cross"]
        lines = [f"# {self.scenario.name}: {self.original.name} with gains from `{command}`",
                 "# (handpos.tuning: pole placement, s^3 + kv s^2 + kp s + kI = "
                 "(s + a)(s^2 + 2 zeta w s + w^2)).",
                 f"# Dominant pair w = {a.omega_rad_s:.4g} rad/s, zeta = {a.zeta:g}; fast pole "
                 f"a = {a.a_1_s:.4g} 1/s along the line (bound: {a.binding}), "
                 f"{c.a_1_s:.4g} 1/s across (bound: {c.binding}).",
                 f"# l: {self.hand_distance_reason}."]
        if self.shaping:
            lines.append("# Shaping for getting under way added: "
                         + ", ".join(f"{k} = {v:g}" for k, v in self.shaping.items()) + ".")
        if self.limited_by:
            lines.append("# Limited by: " + "; ".join(self.limited_by) + ".")
        if self.verification:
            b, t = self.verification["before"], self.verification["after"]
            lines.append(f"# Verified over {t['runs']} starts: converged {b['converged']} before, "
                         f"{t['converged']} after.")
        lines.append("")
        return "\n".join(lines) + self.scenario.to_toml_str()

    def table(self) -> list[str]:
        """The before/after table ``handpos tune`` prints."""
        from handpos._format import table

        own_b, own_a = self.own_run["before"], self.own_run["after"]
        rows = [["", "before", "after"]]
        gb, ga = _gains(self.original.controller), _gains(self.scenario.controller)
        for key in dict.fromkeys([*gb, *ga]):  # the keys of either controller, in order
            rows.append([key, _gain_text(gb.get(key)), _gain_text(ga.get(key))])
        for key, label in (("converged", "own start: converged"),
                           ("settling_time_s", "own start: settling [s]"),
                           ("saturated_time_s", "own start: at a limit [s]"),
                           ("worst_position_error_m", "own start: worst |e| in window [m]"),
                           ("thrust_switches", "own start: thrust limit-to-limit switches"),
                           ("rudder_switches", "own start: rudder limit-to-limit switches"),
                           ("thrust_cmd_jitter_n", "own start: thrust command jitter [N]"),
                           ("rudder_cmd_jitter_deg", "own start: rudder command jitter [deg]")):
            rows.append([label, _cell(own_b.get(key)), _cell(own_a.get(key))])
        if self.verification:
            b, t = self.verification["before"], self.verification["after"]
            rows.append(["sweep: converged", f"{b['converged']}/{b['runs']}",
                         f"{t['converged']}/{t['runs']}"])
            for p in ("p50", "p95", "max"):
                rows.append([f"sweep: settling {p} [s]", _pct(b["settling_time_s"], p),
                             _pct(t["settling_time_s"], p)])
            rows.append(["sweep: at a limit p95 [s]", _pct(b["saturated_time_s"], "p95"),
                         _pct(t["saturated_time_s"], "p95")])
        return table(rows, [False, True, True])


def _gains(c: Any) -> dict[str, Any]:
    if isinstance(c, IlosConfig):
        return {k: getattr(c, f) for k, f in (("lookahead", "lookahead_m"), ("sigma", "sigma_m_s"),
                                              ("surge_gain", "surge_gain_1_s"),
                                              ("heading_gain", "heading_gain_1_s2"),
                                              ("yaw_rate_gain", "yaw_rate_gain_1_s"))}
    return {"hand_distance": c.hand_distance_m, "kv": list(c.kv), "kp": list(c.kp),
            "ki": list(c.ki)}


def _gain_text(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, (list, tuple)):
        return ", ".join(float_text(float(v)) for v in value)
    return float_text(float(value))


def _cell(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, int):
        return str(value)
    return f"{float(value):.4g}" if math.isfinite(float(value)) else "n/a"


def _pct(stats: Mapping[str, Any] | None, key: str) -> str:
    if not stats or stats.get(key) is None:
        return "n/a"
    return f"{float(stats[key]):.4g}"


# ------------------------------------------------------------------------------ tune
def tune(scenario: Scenario | str | os.PathLike[str], *, settling_s: float | None = None,
         verify: bool = True, headings: int = 12, positions: int = 8,
         radius_m: float | None = None, workers: int | None = None,
         name: str | None = None,
         progress: Callable[[str, int, int], object] | None = None) -> TuneResult:
    """Gains for ``scenario`` (a :class:`Scenario`, a file or a shipped name) by the derivation
    of the module doc, checked by ``Controller.check`` in the mean current and every corner of
    a drift's spread, flown from the scenario's own start before and after, and (``verify``)
    over a sweep of ``headings`` x ``positions`` starts in a disk of ``radius_m`` (default:
    50 m, or 1.2 times the start's distance to the reference if larger) with the gains before
    and after. ``settling_s``: the settling time asked of the run from the scenario's start.
    Raises :class:`TuneError` for a specification no gains can meet."""
    started = time.monotonic()
    sc = scenario if isinstance(scenario, Scenario) else Scenario.from_name(scenario)
    if settling_s is not None and not (math.isfinite(settling_s) and settling_s > 0.0):
        raise _refuse(sc, f"--settling-s must be a finite time > 0 s, got {settling_s!r}")
    for label, count in (("headings", headings), ("positions", positions)):
        if not (isinstance(count, int) and count >= 1):
            raise _refuse(sc, f"{label} must be a whole number >= 1, got {count!r}")
    if curve_of(sc.trajectory) is not None:
        # The placement is per axis of a line's frame (fast poles along and across differ),
        # and a curved path needs the same gains on both axes (handpos_core::curve): the
        # tune would write gains the run refuses, or tune a circle as its start's tangent.
        raise _refuse(sc, f"[trajectory] kind = {sc.trajectory.kind!r}"
                          f"{' with turn_radius' if sc.trajectory.kind == 'waypoints' else ''}: "
                          "a curved path is not tuned yet (its tracking needs one set of gains "
                          "for both axes); tune the scenario on a line and use the slower axis' "
                          "gains on both")
    world = _world(sc)
    feasibility = _feasible(world, settling_s)
    own = sc.controller
    given_l = own.hand_distance_m if isinstance(own, ControllerConfig) else 1.0
    l_m, l_reason = _hand_distance(world, given_l)
    bounds = _fast_pole_bounds(world, l_m)
    fast = {axis: min(b.values()) for axis, b in bounds.items()}
    _sampled_bound(sc, world, l_m, fast, bounds)
    tolerance = 0.1  # m: the verdict's default position tolerance
    if isinstance(own, ControllerConfig):
        omega_own, _ = dominant_pair(min(own.kv), min(own.kp), min(own.ki))
    else:
        omega_own = 0.0
    own_run_before = _own_run(sc)
    shaping: dict[str, float] = {}
    if (isinstance(own, ControllerConfig) and own.steerage_speed_m_s is None
            and sc.actuators.limited and not own_run_before["converged"]):
        # Limits, and the scenario's start does not get to the line: the shaping for getting
        # under way (a waiting reference delays a mission that converges without it, so it is
        # not added where the start converges already).
        shaping["steerage_speed"] = _round(0.5 * min(s for _, s in world.legs))
        if own.mode == "tracking":
            shaping["wait_distance"] = WAIT_DISTANCE_M

    def design(w: float) -> dict[str, AxisDesign]:
        out = {}
        for axis in ("along", "cross"):
            kv, kp, ki = place(fast[axis], w)
            out[axis] = AxisDesign(axis, fast[axis], w, DAMPING, kv, kp, ki, dict(bounds[axis]))
        return out

    ilos_notes: list[str] = []

    def ilos_for(w: float) -> dict[str, float]:
        # The same pair for ILOS (handpos._tune_ilos), as fast as its yaw loop may go under
        # the rudder's bound (its yaw pair sits at least 5 w).
        course, u = min(world.legs, key=lambda leg: leg[1])
        cross = _line_frame(world.mean_current, course)[1]
        w_ilos = min(w, 0.999 * _tune_ilos.max_cross_omega_rad_s(DAMPING, fast["cross"]))
        ilos_notes[:] = [] if w_ilos >= w else [
            f"ILOS: its yaw loop under the rudder's bound ({fast['cross']:.3g} 1/s) allows its "
            f"slow pair no faster than w = {w_ilos:.3g} rad/s (hand position: {w:.3g})"]
        return _tune_ilos.ilos_gains(world.vessel, u, w_ilos, DAMPING, fast["cross"],
                                     fast["along"], cross_current_m_s=cross)

    def build(w: float) -> Scenario:
        return _tuned_scenario(sc, l_m, design(w), ilos_for(w), shaping, name)

    goal_s = settling_s
    if goal_s is None and own_run_before["converged"]:
        # At least as fast as the gains the scenario has, from its own start.
        goal_s = float(own_run_before["settling_time_s"])
    for _ in range(4):  # the sampled loop's margin at the chosen pair may lower the fast poles
        limited: list[str] = []
        slow_axis = min(fast, key=lambda k: fast[k])
        omega_fast = fast[slow_axis] / SEPARATION
        omega_zero = _zero_dynamics_rad_s(world, l_m) / SEPARATION
        omega_max = min(omega_fast, omega_zero)
        bound_name = min(bounds[slow_axis], key=lambda k: bounds[slow_axis][k])
        why_max = (f"the yaw the feedback linearization leaves (w <= sqrt(c) / {SEPARATION:g} "
                   f"= {omega_zero:.3g} rad/s, c = Y1 U_d^2 / l of Theorem 1's proof)"
                   if omega_zero <= omega_fast else
                   f"the {slow_axis}-track fast pole's bound '{bound_name}' "
                   f"({fast[slow_axis]:.3g} 1/s; w <= a / {SEPARATION:g} = {omega_fast:.3g} "
                   "rad/s)")
        omega_drift, drift_error = _drift_floor(world, fast, tolerance, omega_max)
        if omega_drift >= omega_max and drift_error > DRIFT_FRACTION * tolerance:
            limited.append(f"the drift: at the fastest pair allowed (w = {omega_max:.3g} rad/s, "
                           f"by {why_max}) the drift's error is {drift_error:.3g} m (3 sigma), "
                           f"more than {DRIFT_FRACTION * tolerance:.3g} m")
        floor = max(omega_drift, 1e-6)
        if goal_s is None:
            omega = min(max(omega_own, floor), omega_max)
            if omega_own > omega_max:
                limited.append(f"the scenario's own pair (w = {omega_own:.3g} rad/s) is faster "
                               f"than allowed (w <= {omega_max:.3g} rad/s, by {why_max})")
        else:
            omega = _search(build, goal_s, floor, omega_max, limited, why_max,
                            asked=settling_s is not None)
        if _sampled_margin_ok(build(omega), world, fast, bounds):
            break
    designs = design(omega)
    tuned = build(omega)
    ilos = ilos_for(omega)
    limited += ilos_notes
    conditions, vessel_failing = _conditions(tuned, world)
    own_run = {"before": own_run_before, "after": _own_run(tuned)}
    verification = None
    settings: dict[str, Any] = {}
    before_t = after_t = np.empty(0)
    if verify:
        start = _start_hand(sc)
        first = _first_point(sc)
        distance = math.hypot(start[0] - first[0], start[1] - first[1])
        radius = radius_m if radius_m is not None else max(50.0, 1.2 * distance)
        settings = {"headings": headings, "positions": positions, "radius_m": radius,
                    "centre_m": list(first), "runs_each": headings * positions}
        checked = _verify({"before": sc, "after": tuned}, headings, positions, radius, workers,
                          progress)
        verification = {k: _sweep_digest(v) for k, v in checked.items()}
        before_t = np.asarray(checked["before"]["table"]["settling_time_s"], dtype=np.float64)
        after_t = np.asarray(checked["after"]["table"]["settling_time_s"], dtype=np.float64)
        before_t[~np.asarray(checked["before"]["table"]["converged"], dtype=bool)] = np.inf
        after_t[~np.asarray(checked["after"]["table"]["converged"], dtype=bool)] = np.inf
    return TuneResult(
        scenario=tuned, original=sc, settling_s=settling_s, hand_distance_m=l_m,
        hand_distance_reason=l_reason, designs=designs, ilos=ilos, shaping=shaping,
        feasibility=feasibility,
        drift={"omega_floor_rad_s": omega_drift, "error_3sigma_m": drift_error,
               "axis_sigmas_m_s": _axis_sigmas(world)} if world.drift is not None else {},
        limited_by=limited, conditions=conditions, vessel_conditions=vessel_failing,
        own_run=own_run, verification=verification, verification_settings=settings,
        settling_before=before_t, settling_after=after_t,
        elapsed_s=time.monotonic() - started)


def _search(build: Callable[[float], Scenario], settling_s: float, floor: float,
            omega_max: float, limited: list[str], why_max: str, asked: bool = True) -> float:
    """The gentlest w in [floor, omega_max] whose own run settles within ``settling_s``: the
    runs on a logarithmic grid, then a bisection in log w between the last grid point that
    does not and the first that does (the settling time falls as w rises, down to the
    approach's, and a pair too fast for the vessel may not converge at all)."""
    lower = max(floor, omega_max * 1e-3)
    grid = [float(w) for w in np.geomspace(lower, omega_max, SEARCH_POINTS)]
    times = [_settling(build(w)) for w in grid]
    meeting = [i for i, t in enumerate(times) if t <= settling_s]
    if not meeting:
        best = int(np.argmin(times))
        what = f"--settling-s {settling_s:g}" if asked else \
            f"the scenario's own settling time ({settling_s:.4g} s)"
        if not math.isfinite(times[best]):
            limited.append(f"{what} is not met: no w up to {omega_max:.3g} rad/s converges from "
                           "the scenario's start")
            return grid[-1]
        why = (why_max if best == len(grid) - 1 else
               "the approach from this start (the settling time no longer falls with w): the "
               "shaping's approach speed and the thrust limit")
        limited.append(f"{what} is not met: {times[best]:.4g} s at best (w = {grid[best]:.3g} "
                       f"rad/s), limited by {why}")
        return grid[best]
    i = meeting[0]
    if i == 0:
        return grid[0]
    lo, hi = grid[i - 1], grid[i]
    while hi / lo > 1.05:
        mid = math.sqrt(lo * hi)
        if _settling(build(mid)) <= settling_s:
            hi = mid
        else:
            lo = mid
    return hi


def _conditions(tuned: Scenario, world: _World) -> tuple[list[dict[str, Any]], list[str]]:
    """The tuned controller's conditions in the mean current and each corner of the spread
    (each condition the worst case over them), and those that fail whatever the gains."""
    _, controller, simulator = tuned.build()
    act = tuned.actuators
    limits = {"thrust_n": act.thrust_n, "rudder_rad": act.rudder_rad}
    merged: dict[str, dict[str, Any]] = {}
    for v in world.currents:
        report = controller.check(list(v), world.dt_s if world.hold else None, limits=limits,
                                  plant_vessel=simulator.vessel,
                                  quadratic_damping=list(world.quadratic))
        for c in report["conditions"]:
            entry = dict(c)
            entry["current_m_s"] = list(v)
            old = merged.get(c["name"])
            if old is None or (old["holds"] and not entry["holds"]):
                merged[c["name"]] = entry
    vessel_only = {"assumption6_y1", "assumption6_y2", "assumption7_tracking",
                   "assumption7_path_following", "eq13_speed", "eq35_speed"}
    failing = [name for name, c in merged.items() if not c["holds"] and name in vessel_only]
    return list(merged.values()), failing


# ------------------------------------------------------------------------------ writing
def write_report(result: TuneResult, folder: str | os.PathLike[str], *,
                 figures: bool = True) -> list[Path]:
    """``tune.json``, ``tune.txt`` (the table ``handpos tune`` prints) and (``figures``)
    ``poles.png`` and ``settling.png`` in ``folder`` (created if needed); the paths written."""
    from handpos._atomic import atomic_write_text
    from handpos.result import to_json_safe

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "tune.json", out / "tune.txt"]
    atomic_write_text(written[0], json.dumps(to_json_safe(result.to_json()), indent=2) + "\n")
    atomic_write_text(written[1], "\n".join([*result.limited_by, *result.table()]) + "\n")
    if figures:
        from handpos import _tune_plots

        written += _tune_plots.draw(result, out)
    return written
