"""ILOS gains by pole placement (handpos._tune_ilos), checked against the loop the core flies:
the finite-difference Jacobian of ``IlosController`` closed with ``Vessel.derivative`` at the
equilibrium on the line, and a run's decay rate."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import handpos
from handpos import Scenario
from handpos._tune_ilos import (HEADING_DAMPING, HEADING_SEPARATION, ILOS_KEYS, SCENARIO_KEYS,
                                ilos_gains, ilos_placements, ilos_poles, max_cross_omega_rad_s)

FloatArray = npt.NDArray[np.float64]
PAPER_CURRENT = (-0.05, 0.16)
DT = 0.5  # s, below the controller's max_gap_s (1 s)
LAUV = handpos.Vessel.lauv()
USV = Scenario.shipped("usv").build()[0]
# Sway decoupled from yaw at 1 m/s: m23 = 0 and d23 = -m11 U make X(U) = (-m11 U - d23) / m22
# = 0 (eq. 42), so v_r stays 0 and the model ilos_gains places is the whole loop.
DECOUPLED = handpos.Vessel([[20, 0, 0], [0, 30, 0], [0, 0, 5]],
                           [[4, 0, 0], [0, 30, -20], [0, 0, 20]],
                           [[1, 0], [0, 0], [0, -5]], frame="pivot")
VESSELS = {"lauv": LAUV, "usv": USV, "decoupled": DECOUPLED}


def cross_current(course_deg: float, current: tuple[float, float]) -> float:
    chi = math.radians(course_deg)
    return -math.sin(chi) * current[0] + math.cos(chi) * current[1]


def closed_loop_jacobian(vessel: handpos.Vessel, gains: dict[str, float], speed: float,
                         course_deg: float, current: tuple[float, float]
                         ) -> tuple[FloatArray, FloatArray]:
    """The equilibrium on the line and the Jacobian there of the loop the core flies, in the
    state (x, y, psi, u_r, v_r, r, y_int): the law (IlosController.update at y_int, with no
    previous update so nothing is integrated) and eq. (1) (Vessel.derivative), by central
    differences. y_int' is the controller's own: a second update at the same state DT later
    integrates it by the trapezoid between two equal rates, y_int + y_int' DT."""
    line = handpos.Line([0.0, 0.0], course_deg=course_deg, speed_m_s=speed)
    controller = handpos.IlosController(vessel, line, **gains)
    controller.set_current_estimate_m_s(current)
    y_int = controller.integral_s
    heading = math.radians(course_deg) - math.asin(cross_current(course_deg, current) / speed)
    # A point on the line 20 m along it (the Jacobian does not depend on where).
    chi = math.radians(course_deg)
    z0 = np.array([20 * math.cos(chi), 20 * math.sin(chi), heading, speed, 0.0, 0.0, y_int])

    def f(z: FloatArray) -> FloatArray:
        controller.set_integral_s(float(z[6]))
        out = controller.update(0.0, z[:6])
        d = vessel.derivative(z[:6], out["f"], current)
        controller.update(DT, z[:6])
        return np.append(d, (controller.integral_s - z[6]) / DT)

    # The equilibrium is a steady motion along the line: every rate 0 but the position's
    # along the line (which nothing depends on).
    residual = f(z0)
    along = residual[0] * math.cos(chi) + residual[1] * math.sin(chi)
    residual[:2] -= along * np.array([math.cos(chi), math.sin(chi)])
    assert np.max(np.abs(residual)) < 1e-12, residual
    jac = np.empty((7, 7))
    for j in range(7):
        h = 1e-6 * max(1.0, abs(z0[j]))
        e = np.zeros(7)
        e[j] = h
        jac[:, j] = (f(z0 + e) - f(z0 - e)) / (2 * h)
    return z0, jac


def matching(got: list[complex], want: list[complex]) -> tuple[float, list[int]]:
    """Each of ``want`` paired with one of ``got``, none twice, so that the largest distance
    is least: that distance and the indices in ``got`` (by trying every pairing)."""
    assert len(got) >= len(want)
    return min((max((abs(got[i] - t) for i, t in zip(chosen, want)), default=0.0), list(chosen))
               for chosen in itertools.permutations(range(len(got)), len(want)))


def matched_distance(got: list[complex], want: list[complex]) -> float:
    """The largest distance between ``want`` and ``got`` paired one to one (the best pairing)."""
    return matching(got, want)[0]


def flown_poles(vessel: handpos.Vessel, gains: dict[str, float], speed: float,
                course_deg: float, current: tuple[float, float]) -> list[complex]:
    """The Jacobian's eigenvalues without the along-track zero (path following: nothing
    depends on the position along the line), slowest first."""
    _, jac = closed_loop_jacobian(vessel, gains, speed, course_deg, current)
    eig = sorted((complex(e) for e in np.linalg.eigvals(jac)), key=abs)
    assert abs(eig[0]) < 1e-7, eig
    return eig[1:]


def placed_pair(w: float, zeta: float) -> list[complex]:
    return [complex(r) for r in np.roots([1.0, 2 * zeta * w, w * w])]


def sway_lead_m(vessel: handpos.Vessel, speed: float) -> float:
    """L = -X(U) / Y(U) (m): quasi-statically v_r = L r, the lead the design leaves out."""
    k = vessel.coefficients
    return -(-k["X1"] * speed + k["X2"]) / (-k["Y1"] * speed - k["Y2"])


# ----------------------------------------------------------------------------- the model
@pytest.mark.parametrize("zeta", [0.5, 0.7, 1.0, 1.5])
@pytest.mark.parametrize("v_perp", [0.0, 0.16, -0.5])
def test_the_placed_model_has_the_placed_poles(zeta: float, v_perp: float) -> None:
    """Without sway the linearised loop's poles are exactly the target: the pair, the yaw
    pair at n w (n = 5 or the least that places) damped 1/sqrt 2, the surge pole."""
    w, speed = 0.1, 1.062
    gains = ilos_gains(LAUV, speed, w, zeta, 10.0, 0.4, cross_current_m_s=v_perp)
    assert set(gains) == set(ILOS_KEYS) == set(SCENARIO_KEYS)
    placements = ilos_placements(speed, w, zeta, 10.0, 0.4, cross_current_m_s=v_perp)
    assert gains in placements
    assert len(placements) == (2 if zeta <= 0.7 else 1)  # one where n_min > 5: a double root
    for candidate in placements:
        check_placed(candidate, speed, w, zeta, v_perp)


def check_placed(gains: dict[str, float], speed: float, w: float, zeta: float,
                 v_perp: float) -> None:
    poles = ilos_poles(gains, speed, cross_current_m_s=v_perp)
    assert len(poles) == 5
    distance, paired = matching(poles, placed_pair(w, zeta) + [-0.4])
    assert distance < 1e-5 * w
    yaw = [p for i, p in enumerate(poles) if i not in paired]
    # the yaw pair: damped 1/sqrt 2, at |s| = 5 w where that places (zeta <= 0.7), further
    # out where it does not
    assert yaw[0] == pytest.approx(yaw[1].conjugate(), abs=1e-9 * w)
    assert -yaw[0].real / abs(yaw[0]) == pytest.approx(HEADING_DAMPING, rel=1e-6)
    if zeta <= 0.7:
        assert abs(yaw[0]) == pytest.approx(HEADING_SEPARATION * w, rel=1e-6)
    else:
        assert abs(yaw[0]) > HEADING_SEPARATION * w * 1.05


@pytest.mark.parametrize("vessel", ["lauv", "usv", "decoupled"])
@pytest.mark.parametrize(("course_deg", "current"), [(0.0, (0.0, 0.0)), (0.0, PAPER_CURRENT),
                                                     (30.0, PAPER_CURRENT)])
def test_the_flown_loop_is_the_linearised_model(vessel: str, course_deg: float,
                                                current: tuple[float, float]) -> None:
    """The Jacobian of the loop the core flies has the poles of the linearised model with the
    sway (ilos_poles with the vessel), along-track zero aside: the model the placement rests
    on is that of the law in ilos.rs, the current's cos psi_0 and the learnt current's
    dependence on y_int included. Central differences at h = 1e-6: error ~ 1e-10."""
    v, speed = VESSELS[vessel], 1.0
    v_perp = cross_current(course_deg, current)
    gains = ilos_gains(v, speed, 0.15, 0.7, 10.0, 0.5, cross_current_m_s=v_perp)
    got = flown_poles(v, gains, speed, course_deg, current)
    want = ilos_poles(gains, speed, cross_current_m_s=v_perp, vessel=v)
    assert len(got) == len(want) == 6
    assert matched_distance(got, want) < 1e-6
    assert all(p.real < 0 for p in got)


@pytest.mark.parametrize("zeta", [0.5, 0.7])
@pytest.mark.parametrize(("course_deg", "current"), [(0.0, (0.0, 0.0)), (30.0, PAPER_CURRENT),
                                                     (-60.0, (0.3, 0.4))])
def test_with_the_sway_decoupled_the_flown_slow_pair_is_the_placed_pair(
        zeta: float, course_deg: float, current: tuple[float, float]) -> None:
    """A vessel whose sway the yaw rate does not drive at u_d (X(u_d) = 0): what ilos_gains
    neglects is absent, so the flown loop's slow pair must be the placed one to the finite
    differences' precision, in a current as without."""
    w, speed = 0.2, 1.0
    v_perp = cross_current(course_deg, current)
    gains = ilos_gains(DECOUPLED, speed, w, zeta, 10.0, 0.5, cross_current_m_s=v_perp)
    got = flown_poles(DECOUPLED, gains, speed, course_deg, current)
    assert matched_distance(got[:2], placed_pair(w, zeta)) < 1e-6
    p = HEADING_SEPARATION * w
    yaw = [complex(r) for r in np.roots([1.0, 2 * HEADING_DAMPING * p, p * p])]
    assert matched_distance(got, placed_pair(w, zeta) + yaw + [-0.5, -1.0]) < 1e-6  # Y(U) = -1


@pytest.mark.parametrize("vessel", ["lauv", "usv"])
@pytest.mark.parametrize("w", [0.1, 0.2])
@pytest.mark.parametrize("current", [(0.0, 0.0), PAPER_CURRENT])
def test_the_flown_slow_pair_is_near_the_placed_pair(vessel: str, w: float,
                                                     current: tuple[float, float]) -> None:
    """On the real vessels the sway the design neglects moves the pair: quasi-statically
    v_r = L r with L = -X(U)/Y(U) (LAUV -0.31 m, USV -0.57 m), a lead L psi' beside U psi in
    y_e', of relative size |L| w / U at the pair's frequency (3 % and 6 % at w = 0.1, twice
    that at 0.2). The pair must lie within that distance (times w) of the placed one, which a
    cascade design (20 % off at any w) does not. All poles in the left half plane."""
    v, speed, zeta = VESSELS[vessel], 1.0, 0.7
    v_perp = cross_current(0.0, current)
    gains = ilos_gains(v, speed, w, zeta, 10.0, 0.5, cross_current_m_s=v_perp)
    got = flown_poles(v, gains, speed, 0.0, current)
    assert all(p.real < 0 for p in got)
    tolerance = abs(sway_lead_m(v, speed)) * w / speed
    distance = matched_distance(got[:2], placed_pair(w, zeta))
    assert distance < tolerance * w, (got[:2], distance / w, tolerance)


@pytest.mark.parametrize("vessel", ["lauv", "usv"])
@pytest.mark.parametrize(("w", "zeta"), [(0.1, 0.5), (0.1, 0.7), (0.2, 0.7)])
def test_the_placement_taken_is_the_one_the_flown_sway_moves_least(vessel: str, w: float,
                                                                   zeta: float) -> None:
    """Both roots place the model without sway; ilos_gains picks by its model with the sway.
    Flown (the Jacobian), the one it picks must have the slow pair nearer the placed one."""
    v, speed = VESSELS[vessel], 1.0
    gains = ilos_gains(v, speed, w, zeta, 10.0, 0.5, cross_current_m_s=0.16)
    placements = ilos_placements(speed, w, zeta, 10.0, 0.5, cross_current_m_s=0.16)
    assert len(placements) == 2

    def flown_shift(candidate: dict[str, float]) -> float:
        got = flown_poles(v, candidate, speed, 0.0, PAPER_CURRENT)
        return matched_distance(got[:2], placed_pair(w, zeta))

    shifts = [flown_shift(p) for p in placements]
    assert flown_shift(gains) == min(shifts) < 0.8 * max(shifts), shifts


# ----------------------------------------------------------------------------- a run
def ilos_run(vessel: str, gains: dict[str, float], offset_m: float) -> Any:
    data: dict[str, Any] = {
        "name": "tuned-ilos",
        "controller": {"mode": "ilos", **{SCENARIO_KEYS[k]: v for k, v in gains.items()}},
        "trajectory": {"kind": "line", "start": [0.0, 0.0], "course_deg": 0.0, "speed": 1.0},
        "current": {"velocity": list(PAPER_CURRENT)},
        "initial": {"position": [0.0, offset_m], "heading_deg": 0.0, "velocity": [1.0, 0.0, 0.0]},
        "simulation": {"dt": 0.1, "duration": 400.0, "sampling": "hold"},
    }
    if vessel == "usv":  # the shipped USV: its matrices, limits and speed-squared rudder lift
        usv = Scenario.shipped("usv").to_dict()
        data.update(vessel=usv["vessel"], actuators=usv["actuators"], plant=usv["plant"])
    else:
        data["vessel"] = {"preset": "lauv"}
    return Scenario.from_dict(data).run()


@pytest.mark.parametrize("vessel", ["lauv", "usv"])
def test_a_run_from_an_offset_decays_at_the_placed_rate(vessel: str) -> None:
    """From 3 m off the line (not knowing the current: y_int starts at 0), sampled at 10 Hz,
    the cross-track error's envelope (the peaks of |y_e|, one per half period of the pair)
    falls at the rate zeta w. Tolerance: the sway's shift of the pair (|L| w / U, 3 % and 6 %
    here, see above) plus 2 % for the fit (the yaw pair at 5 w and the surge pole have decayed
    by e^-7 and e^-10 at the first peak fitted, t > 20 s; the hold delays by dt / 2 = 0.05 s
    against 1 / (zeta w) = 20 s)."""
    w, zeta = 0.1, 0.5
    v = VESSELS[vessel]
    gains = ilos_gains(v, 1.0, w, zeta, 10.0, 0.5, cross_current_m_s=PAPER_CURRENT[1])
    result = ilos_run(vessel, gains, 3.0)
    t, e = result["t"], np.abs(result["cross_track_error"])
    assert not result.diverged
    assert e[-1] < 1e-4 and result.converged
    peaks = [i for i in range(1, len(e) - 1) if e[i] >= e[i - 1] and e[i] > e[i + 1]
             and t[i] > 20.0 and e[i] > 1e-7]
    assert len(peaks) >= 4, (len(peaks), [t[i] for i in peaks])
    slope = np.polyfit(t[peaks], np.log(e[peaks]), 1)[0]
    tolerance = abs(sway_lead_m(v, 1.0)) * w + 0.02
    assert -slope == pytest.approx(zeta * w, rel=tolerance), (slope, t[peaks])
    # The peaks are half a damped period apart, pi / (w sqrt(1 - zeta^2)) = 36 s.
    spacing = np.diff(t[peaks]).mean()
    assert spacing == pytest.approx(math.pi / (w * math.sqrt(1 - zeta ** 2)), rel=tolerance)


# ----------------------------------------------------------------------------- the bounds
@pytest.mark.parametrize("zeta", [0.5, 0.7, 1.0])
def test_the_yaw_loop_is_no_faster_than_the_bound_and_w_above_it_is_refused(zeta: float) -> None:
    bound = 0.8
    w_max = max_cross_omega_rad_s(zeta, bound)
    gains = ilos_gains(LAUV, 1.0, w_max, zeta, bound, 0.5)
    own = np.roots([1.0, gains["yaw_rate_gain_1_s"], gains["heading_gain_1_s2"]])
    kinematic = ilos_poles(gains, 1.0)
    assert max(np.abs(own)) <= bound * (1 + 1e-9)
    assert max(abs(p) for p in kinematic if abs(p + 0.5) > 1e-9) <= bound * (1 + 1e-9)
    # ... and it is the bound that binds: one of them is at it.
    assert max(max(np.abs(own)), max(abs(p) for p in kinematic if abs(p + 0.5) > 1e-9)) \
        == pytest.approx(bound, rel=1e-9)
    with pytest.raises(ValueError, match=r"cross_omega_rad_s = .*heading_pole_max_1_s = 0\.8"):
        ilos_gains(LAUV, 1.0, w_max * 1.01, zeta, bound, 0.5)


# ----------------------------------------------------------------------------- bad input
GOOD: dict[str, Any] = {"speed_m_s": 1.0, "cross_omega_rad_s": 0.1, "damping": 0.7,
                        "heading_pole_max_1_s": 2.0, "surge_pole_1_s": 0.5}


@pytest.mark.parametrize("name", list(GOOD))
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "1", None, True])
def test_bad_input_is_refused_by_name(name: str, bad: object) -> None:
    with pytest.raises(ValueError, match=rf"^{name} = "):
        ilos_gains(LAUV, **{**GOOD, name: bad})


def test_other_bad_input_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"^vessel = "):
        ilos_gains("lauv", **GOOD)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^cross_current_m_s = 1\.0: .*speed_m_s = 1\.0"):
        ilos_gains(LAUV, **GOOD, cross_current_m_s=1.0)
    with pytest.raises(ValueError, match=r"^cross_current_m_s = nan"):
        ilos_gains(LAUV, **GOOD, cross_current_m_s=math.nan)
    gains = ilos_gains(LAUV, **GOOD)
    with pytest.raises(ValueError, match=r"^gains: missing sigma_m_s"):
        ilos_poles({k: v for k, v in gains.items() if k != "sigma_m_s"}, 1.0)
    with pytest.raises(ValueError, match=r"^gains\['lookahead_m'\] = -1"):
        ilos_poles({**gains, "lookahead_m": -1.0}, 1.0)
    with pytest.raises(ValueError, match=r"^speed_m_s = 0"):
        ilos_poles(gains, 0.0)
    with pytest.raises(ValueError, match=r"^damping = "):
        max_cross_omega_rad_s(-0.7, 1.0)
