"""ILOS gains by pole placement: lookahead, sigma and the loop gains for a specification.

``handpos tune`` places the slow poles of the hand-position controller at ``s^2 + 2 zeta w s
+ w^2``; :func:`ilos_gains` places those of ILOS (``crates/handpos-core/src/ilos.rs``: Borhaug,
Pavlov, Pettersen, CDC 2008; Caharija et al., IEEE TCST 24(5), 2016) at the same pair, so that
``handpos compare --tuned`` flies both tuned to one specification. :func:`ilos_poles` gives
the poles a set of gains has, for the figure of the poles.

# The linearised closed loop

In the frame of the line (course ``chi``; ``y_e`` the cross-track error of the pivot point,
``psi`` the heading relative to ``chi``), with the law of ilos.rs

* guidance: ``psi_d = -atan(z / Delta)``, ``z = y_e + sigma y_int``,
  ``y_int' = Delta y_e / (z^2 + Delta^2)``;
* surge: ``u_r' = -k_u (u_r - u_d)`` (feedback-linearizing, exact on the model);
* yaw: ``r' = -k_psi (psi - psi_d) - k_r (r - r_d)`` (exact on the model), with
  ``r_d = -Delta (y_e'_est + sigma y_int') / (z^2 + Delta^2)`` and the estimate
  ``y_e'_est = u_r sin psi + v_r cos psi + V_est(y_int)``, ``V_est(y_int) = u_d
  sin(atan(sigma y_int / Delta))`` the cross current ``y_int`` holds;
* kinematics: ``y_e' = u_r sin psi + v_r cos psi + V_perp``; sway (eq. 3, at the pivot point
  no rudder term): ``v_r' = X(u_r) r + Y(u_r) v_r``.

The equilibrium in a constant cross current ``V_perp`` (``|V_perp| < u_d``): ``y_e = 0``,
``u_r = u_d = U``, ``v_r = r = 0``, ``psi_0 = -asin(V_perp / U)``, ``sigma y_int_0 = -Delta tan
psi_0``. Write ``c = cos psi_0 = sqrt(1 - (V_perp / U)^2)``; then ``z_0^2 + Delta^2 = Delta^2 /
c^2``, and to first order, with ``g = c^2 / Delta``:

    dy_e'  = U c dpsi + sin(psi_0) du + c dv
    dy_int' = g dy_e
    dpsi_d = -g (dy_e + sigma dy_int)
    dr_d   = -g (U c dpsi + sin(psi_0) du + c dv + (U sigma c^3 / Delta) dy_int + sigma g dy_e)
    du'    = -k_u du
    dv'    = Y(U) dv + X(U) dr

(``dV_est / dy_int = U sigma Delta^2 / (z_0^2 + Delta^2)^(3/2) = U sigma c^3 / Delta``: the
estimate moves with ``y_int`` while the true current does not, so ``r_d`` is not ``psi_d'``.)
``u_r`` drives the rest but nothing drives it back: ``-k_u`` is a pole of its own, and
``k_u = surge_pole_1_s``. The along-track position enters nowhere (path following), which
is a zero eigenvalue of the full loop that no gain moves.

# The placement

Neglecting the sway (``dv = 0``: it is the one part that needs the vessel, see below), the
states ``(y_e, y_int, psi, r)`` have, with ``a = U c^3 / Delta`` and ``b = sigma c^2 / Delta``
(both 1/s), the characteristic polynomial (eliminate ``y_e = U c psi / s``, ``y_int = g y_e /
s``)

    P(s) = s^4 + k_r s^3 + (k_psi + k_r a) s^2 + a (k_psi + k_r b) s + a b (k_psi + k_r a).

A cascade design (guidance ``s^2 + a s + a b`` placed alone, the yaw loop ``s^2 + k_r s +
k_psi`` five times faster) misses: P is not the product of the two (ILOS leaves ``r_d'`` out,
and ``V_est`` moves with ``y_int``), and its slow pair lands 20 % faster and less damped than
placed, at any speed and any ``w`` (the error depends only on the ratio). So all four poles
are placed at once: ``P(s) = T(s) = (s^2 + 2 zeta w s + w^2)(s^2 + 2 zeta_h p s + p^2) = s^4 +
c3 s^3 + c2 s^2 + c1 s + c0``, with the yaw pair at ``p = n w`` damped at ``zeta_h = 1/sqrt 2``
(:data:`HEADING_DAMPING`). Matching coefficients:

    k_r = c3,   k_psi = c2 - c3 a,   a b = c0 / c2   (from the s^0 and s^2 rows),
    c3 a^2 - c2 a + (c1 - c3 c0 / c2) = 0   (the s^1 row),

so ``a = (c2 -+ sqrt(c2^2 - 4 c3 (c1 - c3 c0 / c2))) / (2 c3)``, ``b = c0 / (c2 a)``. Both
roots are positive and below ``c2 / c3`` (so ``k_psi > 0``) for every Hurwitz ``T`` (Routh:
``c3 (c1 c2 - c0 c3) > c1^2 > 0``), but they are real only if the yaw pair is fast enough,
``c2^3 - 4 c1 c2 c3 + 4 c0 c3^2 >= 0``: a polynomial of degree 6 in ``n`` whose largest real
root is the least separation ``n_min(zeta)`` (4.56 at ``zeta = 0.7``, 6.66 at ``zeta = 1``,
10.1 at 1.5). The separation is ``n = max(5, n_min)`` (:data:`HEADING_SEPARATION`): five times
the guidance's ``w``, to leave the neglected sway and the sampling room, or the least that
can be placed. Then

    Delta = U c^3 / a,   sigma = b Delta / c^2 = U c b / a,   k_psi, k_r as above,
    k_u = surge_pole_1_s.

``a``, ``b``, ``k_r`` scale as ``w`` and ``k_psi`` as ``w^2`` (``T`` is homogeneous), so
``sigma`` does not depend on ``w`` and ``Delta`` falls as ``1 / w``. At ``zeta = 0.7`` and no
current the two placements are

    - root "-": Delta = 0.61 U / w, sigma = 0.26 U, k_psi = 21.9 w^2, k_r = 8.47 w (the one
      that tends to the cascade's ``a = 2 zeta w`` as ``n`` grows; its yaw loop's own roots
      are complex, |s| = 4.7 w);
    - root "+": Delta = 0.39 U / w, sigma = 0.10 U, k_psi = 14.0 w^2, k_r = 8.47 w (its yaw
      loop's own roots are real, -2.2 w and -6.2 w),

and at ``n = n_min`` (``zeta > 0.762``, where ``n_min > 5``) they are one. Both place the
model exactly; they differ in what the model leaves out: the sway moves the slow pair of root "+" about half as
far (1 % against 2 % of ``w`` on the LAUV at ``w = 0.1``, 2 % against 4 % on the USV), so
:func:`ilos_gains` takes, of those within the bound below, the one whose slow pair the
vessel's sway (:func:`ilos_poles` with it) moves least (:func:`ilos_placements` gives
both). (Flown from (-10, 50) m at 45 deg and from (0, -30) m at 180 deg, in the paper's
current, both converge on the LAUV and the USV at ``w`` = 0.05 to 0.2, root "+" as fast or
faster.)

The yaw loop must not be faster than ``heading_pole_max_1_s`` (the bound the actuators' lag
and rate and the sampling allow): neither the placed pair (``|s| = p``) nor the yaw loop's
own roots, ``s^2 + k_r s + k_psi`` (what a heading step sees). Both scale as ``w``: the
fastest is ``F w``, ``F = 5`` for root "-" and 6.2 for root "+" at ``zeta = 0.7``. So the
largest ``w`` that fits is ``heading_pole_max_1_s / F`` with ``F`` the least of the two
(:func:`max_cross_omega_rad_s`); between that and the other's only root "-" is used, and a
``w`` above it is refused with a ValueError naming both.

# What is neglected

* The sway. ``v_r`` enters ``y_e'`` directly (``c dv``) and, quasi-statically (``v_r = -X(U) r
  / Y(U)``), adds a lead ``L psi'`` to ``y_e'`` beside ``U psi``, with ``L = -X(U) / Y(U)``
  (m; -0.31 m for the LAUV, -0.57 m for the shipped USV, at 1 m/s): of relative size ``|L| w
  / U`` at the pair's frequency, which bounds how far it moves the pair (times ``w``) at
  ``zeta = 0.7``. :func:`ilos_poles` with ``vessel`` gives the poles with it. A double pole
  (``zeta = 1``) splits as the square root of a perturbation: there the sway moves the pair
  by 10 to 50 % of ``w`` (LAUV and USV, ``w`` = 0.05 to 0.2); ``zeta`` below 1 is the
  better specification for ILOS.
* The current's along-track part (no pole depends on it) and everything of second order.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from handpos._handpos import Vessel

__all__ = ["HEADING_DAMPING", "HEADING_SEPARATION", "ILOS_KEYS", "SCENARIO_KEYS", "ilos_gains",
           "ilos_placements", "ilos_poles", "linearised_matrix", "max_cross_omega_rad_s"]

HEADING_SEPARATION = 5.0
"""The yaw pair at least this many times the guidance's ``w`` (more where the placement needs
it, see the module documentation)."""

HEADING_DAMPING = 1.0 / math.sqrt(2.0)
"""The damping ``zeta_h`` of the placed yaw pair."""

ILOS_KEYS = ("lookahead_m", "sigma_m_s", "surge_gain_1_s", "heading_gain_1_s2",
             "yaw_rate_gain_1_s")
"""The keys of ``IlosConfig`` (and of ``handpos.IlosController``'s gains)."""

SCENARIO_KEYS = {"lookahead_m": "lookahead", "sigma_m_s": "sigma", "surge_gain_1_s": "surge_gain",
                 "heading_gain_1_s2": "heading_gain", "yaw_rate_gain_1_s": "yaw_rate_gain"}
"""Each key of :data:`ILOS_KEYS` -> its name in a scenario's ``[controller]`` table."""

FloatArray = npt.NDArray[np.float64]


def _positive(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real number > 0, else a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
    return x


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} = {value!r}: expected a finite number")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} = {value!r}: expected a finite number")
    return x


def _crab_cosine(speed_m_s: float, cross_current_m_s: float) -> float:
    """``c = cos psi_0 = sqrt(1 - (V_perp / U)^2)``; a ValueError if ``|V_perp| >= U``."""
    ratio = cross_current_m_s / speed_m_s
    if not abs(ratio) < 1.0:
        raise ValueError(
            f"cross_current_m_s = {cross_current_m_s!r}: ILOS holds the line only against a "
            f"cross current smaller in magnitude than the speed, speed_m_s = {speed_m_s!r}")
    return math.sqrt(1.0 - ratio * ratio)


def _target(damping: float, n: float) -> tuple[float, float, float, float]:
    """``(c3, c2, c1, c0)`` of ``T(s)`` at ``w = 1`` with the yaw pair at ``p = n``."""
    z, zh = damping, HEADING_DAMPING
    return (2.0 * z + 2.0 * zh * n, 1.0 + 4.0 * z * zh * n + n * n,
            2.0 * z * n * n + 2.0 * zh * n, n * n)


def _least_separation(damping: float) -> float:
    """``n_min(zeta)``: the largest real root in ``n`` of ``c2^3 - 4 c1 c2 c3 + 4 c0 c3^2``
    (0 if it has none above 0: then every ``n`` can be placed)."""
    P = np.polynomial.Polynomial
    z, zh = damping, HEADING_DAMPING
    c3, c2 = P([2.0 * z, 2.0 * zh]), P([1.0, 4.0 * z * zh, 1.0])
    c1, c0 = P([0.0, 2.0 * zh, 2.0 * z]), P([0.0, 0.0, 1.0])
    roots = [complex(r) for r in (c2 ** 3 - 4.0 * c1 * c2 * c3 + 4.0 * c0 * c3 ** 2).roots()]
    real = [r.real for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r))]
    return max([0.0, *real])


def _placements(damping: float) -> list[tuple[float, float, float, float, float]]:
    """The exact placements at ``w = 1``, ``(n, a, b, k_psi, k_r)``: one per root ``a`` of
    the quadratic (one when it is double, at ``n = n_min``)."""
    n_min = _least_separation(damping)
    n = max(HEADING_SEPARATION, n_min)
    c3, c2, c1, c0 = _target(damping, n)
    if n_min >= HEADING_SEPARATION:  # the discriminant is 0 (to its rounding, of either sign)
        roots = [c2 / (2.0 * c3)]
    else:
        root = math.sqrt(c2 * c2 - 4.0 * c3 * (c1 - c3 * c0 / c2))
        roots = [(c2 - root) / (2.0 * c3), (c2 + root) / (2.0 * c3)]
    return [(n, a, c0 / (c2 * a), c2 - c3 * a, c3) for a in roots]


def _speed_factor(placement: tuple[float, float, float, float, float]) -> float:
    """``F``: the fastest of the yaw pair and the yaw loop's own roots, over ``w``."""
    n, _, _, k_psi, k_r = placement
    own = np.roots([1.0, k_r, k_psi])
    return max(n, float(np.max(np.abs(own))))


def max_cross_omega_rad_s(damping: float, heading_pole_max_1_s: float) -> float:
    """The largest guidance ``w`` (rad/s) that :func:`ilos_gains` can place with a yaw loop no
    faster than ``heading_pole_max_1_s``: ``heading_pole_max_1_s / F`` with ``F`` the least
    over the placements (the module documentation)."""
    zeta = _positive("damping", damping)
    bound = _positive("heading_pole_max_1_s", heading_pole_max_1_s)
    return bound / min(_speed_factor(p) for p in _placements(zeta))


def ilos_placements(speed_m_s: float, cross_omega_rad_s: float, damping: float,
                    heading_pole_max_1_s: float, surge_pole_1_s: float, *,
                    cross_current_m_s: float = 0.0) -> list[dict[str, float]]:
    """Every gain set (the keys of ``IlosConfig``) that places the linearised model without
    sway exactly (:func:`ilos_gains`; one or two, root "-" first) with a yaw loop no faster
    than ``heading_pole_max_1_s``. The ValueErrors of :func:`ilos_gains`."""
    speed = _positive("speed_m_s", speed_m_s)
    w = _positive("cross_omega_rad_s", cross_omega_rad_s)
    zeta = _positive("damping", damping)
    bound = _positive("heading_pole_max_1_s", heading_pole_max_1_s)
    k_u = _positive("surge_pole_1_s", surge_pole_1_s)
    c = _crab_cosine(speed, _finite("cross_current_m_s", cross_current_m_s))
    placements = _placements(zeta)
    fitting = [p for p in placements if _speed_factor(p) * w <= bound]
    if not fitting:
        least = min(_speed_factor(p) for p in placements)
        raise ValueError(
            f"cross_omega_rad_s = {cross_omega_rad_s!r} (damping {zeta:g}) needs a yaw loop "
            f"at {least * w:.4g} 1/s (the yaw pair at {placements[0][0]:.3g} w, the "
            f"separation that places the guidance's pair), faster than heading_pole_max_1_s "
            f"= {heading_pole_max_1_s!r}: the largest cross_omega_rad_s it allows is "
            f"{bound / least:.4g} rad/s")
    out = []
    for _, a1, b1, k_psi1, k_r1 in fitting:
        a, b = a1 * w, b1 * w
        delta = speed * c ** 3 / a
        out.append({
            "lookahead_m": delta,
            "sigma_m_s": b * delta / (c * c),
            "surge_gain_1_s": k_u,
            "heading_gain_1_s2": k_psi1 * w * w,
            "yaw_rate_gain_1_s": k_r1 * w,
        })
    return out


def ilos_gains(vessel: Vessel, speed_m_s: float, cross_omega_rad_s: float, damping: float,
               heading_pole_max_1_s: float, surge_pole_1_s: float, *,
               cross_current_m_s: float = 0.0) -> dict[str, float]:
    """The ILOS gains (the keys of ``IlosConfig``) that place the linearised closed loop's
    slow pair at ``s^2 + 2 zeta w s + w^2`` (``w = cross_omega_rad_s``, ``zeta = damping``)
    at the speed ``u_d = speed_m_s``, the yaw pair at ``max(5, n_min(zeta)) w`` and the surge
    pole at ``-surge_pole_1_s`` (the module documentation derives it). ``cross_current_m_s``
    is the current across the line the equilibrium is placed in (m/s, to starboard of the
    line, as ``IlosController.cross_current_estimate_m_s``; 0: none); the gains depend on it
    only through ``c = cos psi_0`` (``Delta`` as ``c^3``, ``sigma`` as ``c``: 0.97 and 0.99
    at the paper's 0.16 m/s at 1.062 m/s).

    Of the placements whose yaw loop is no faster than ``heading_pole_max_1_s``
    (:func:`ilos_placements`), the one whose slow pair ``vessel``'s sway, which the
    placement neglects, moves least (:func:`ilos_poles` with the vessel). A ValueError names
    a value that is not a finite number > 0, a cross current as fast as the speed, and a
    ``w`` for which every placement's yaw loop is faster than ``heading_pole_max_1_s`` (with
    the largest ``w`` that is not)."""
    if not isinstance(vessel, Vessel):
        raise ValueError(f"vessel = {vessel!r}: expected a handpos.Vessel")
    candidates = ilos_placements(speed_m_s, cross_omega_rad_s, damping, heading_pole_max_1_s,
                                 surge_pole_1_s, cross_current_m_s=cross_current_m_s)
    w, zeta = float(cross_omega_rad_s), float(damping)
    target = [complex(r) for r in np.roots([1.0, 2.0 * zeta * w, w * w])]

    def sway_shift(candidate: dict[str, float]) -> float:
        poles = ilos_poles(candidate, speed_m_s, cross_current_m_s=cross_current_m_s,
                           vessel=vessel)
        return max(min(abs(p - t) for p in poles) for t in target)

    return min(candidates, key=sway_shift)


def _gains(gains: Mapping[str, float]) -> tuple[float, float, float, float, float]:
    missing = [k for k in ILOS_KEYS if k not in gains]
    if missing:
        raise ValueError(f"gains: missing {', '.join(missing)} (expected the keys "
                         f"{', '.join(ILOS_KEYS)})")
    d, s, ku, kp, kr = (_positive(f"gains[{k!r}]", gains[k]) for k in ILOS_KEYS)
    return d, s, ku, kp, kr


def linearised_matrix(gains: Mapping[str, float], speed_m_s: float, *,
                      cross_current_m_s: float = 0.0, vessel: Vessel | None = None
                      ) -> FloatArray:
    """The matrix of the linearised closed loop (module documentation) in the states
    ``(y_e, y_int, psi, u_r, v_r, r)`` at the equilibrium on the line; without ``vessel``
    the sway is left out (``v_r`` held at 0: its row and column are zero but for a -1 on
    the diagonal, which :func:`ilos_poles` drops)."""
    delta, sigma, k_u, k_psi, k_r = _gains(gains)
    speed = _positive("speed_m_s", speed_m_s)
    c = _crab_cosine(speed, _finite("cross_current_m_s", cross_current_m_s))
    s0 = -_finite("cross_current_m_s", cross_current_m_s) / speed  # sin psi_0
    g = c * c / delta
    a = np.zeros((6, 6))
    a[0] = [0.0, 0.0, speed * c, s0, c, 0.0]
    a[1, 0] = g
    a[2, 5] = 1.0
    a[3, 3] = -k_u
    # dr_d / d(y_e, y_int, psi, u_r, v_r, r)
    r_d = -g * np.array([sigma * g, speed * sigma * c ** 3 / delta, speed * c, s0, c, 0.0])
    # dpsi_d
    psi_d = -g * np.array([1.0, sigma, 0.0, 0.0, 0.0, 0.0])
    a[5] = -k_psi * (np.eye(6)[2] - psi_d) - k_r * (np.eye(6)[5] - r_d)
    if vessel is None:
        a[0, 4] = a[5, 4] = 0.0
        a[4, 4] = -1.0
    else:
        if not isinstance(vessel, Vessel):
            raise ValueError(f"vessel = {vessel!r}: expected a handpos.Vessel or None")
        k = vessel.coefficients
        a[4, 4] = -k["Y1"] * speed - k["Y2"]  # Y(U)
        a[4, 5] = -k["X1"] * speed + k["X2"]  # X(U)
    return a


def ilos_poles(gains: Mapping[str, float], speed_m_s: float, *,
               cross_current_m_s: float = 0.0, vessel: Vessel | None = None
               ) -> list[complex]:
    """The poles of the linearised closed loop for ``gains`` at the speed ``speed_m_s``
    (slowest first): without ``vessel``, the model :func:`ilos_gains` places (its slow pair
    is the placed pair, the yaw pair, the surge pole ``-k_u``); with it, also the sway (one
    more pole, and the others move: the module documentation says why). The along-track
    position's zero eigenvalue is not listed."""
    a = linearised_matrix(gains, speed_m_s, cross_current_m_s=cross_current_m_s,
                          vessel=vessel)
    if vessel is None:
        keep = [0, 1, 2, 3, 5]
        a = a[np.ix_(keep, keep)]
    poles = [complex(p) for p in np.linalg.eigvals(a)]
    return sorted(poles, key=lambda p: (abs(p), p.imag))
