"""What an autopilot written in Python needs (issue 18, part 4): Controller.set_saturation,
handpos.Mission over waypoints, and the navigation state at another point of the centre line.
Plants here are the LAUV's model (Vessel.derivative) integrated by RK4 in this file, in the
case study's current (-0.05, 0.16) m/s; gains kp 0.5, kv 10, kI 0.007, l = 1 m."""

from __future__ import annotations

import math

import numpy as np
import pytest

import handpos
from handpos import ConfigError, Controller, Line, Mission, Vessel

CURRENT = np.array([-0.05, 0.16])
GAINS = dict(kp=[0.5, 0.5], kv=[10.0, 10.0], ki=[0.007, 0.007])


def rk4(vessel: Vessel, y: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
    d = lambda s: vessel.derivative(s, f, CURRENT)  # noqa: E731
    k1 = d(y)
    k2 = d(y + 0.5 * dt * k1)
    k3 = d(y + 0.5 * dt * k2)
    k4 = d(y + dt * k3)
    return y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def state_with_hand_at(x: float, y: float, psi: float, u: float) -> np.ndarray:
    return np.array([x - math.cos(psi), y - math.sin(psi), psi, u, 0.0, 0.0])


# ------------------------------------------------------------------------ set_saturation
def two_updates(controller: Controller) -> np.ndarray:
    """h 10 m behind the reference, heading along the line at its speed: e_x < 0 and growing
    more negative, which asks for more thrust through the along-track integral (eq. 9:
    d tau_u = -cos(psi - chi) k_Ix d int e_x)."""
    state = state_with_hand_at(-10.0, 0.0, 0.0, 1.0)
    controller.update(0.0, state)
    controller.update(0.1, state)
    return controller.integral_m_s


def fresh() -> Controller:
    return Controller(Vessel.lauv(), Line([0.0, 0.0], 0.0, 1.0), 1.0, **GAINS)


def test_set_saturation_drops_the_increment_that_pushes_a_held_input_further() -> None:
    # The trapezoid of e_x = -10 at t = 0 and -10.1 at t = 0.1 (the reference moved 0.1 m).
    trapezoid = 0.5 * (-10.0 + -10.1) * 0.1
    free = two_updates(fresh())
    assert free[0] == pytest.approx(trapezoid, rel=1e-12)
    held_up = fresh()
    held_up.set_saturation(thrust="upper", rudder="free")
    assert two_updates(held_up)[0] == 0.0, "more thrust at the upper limit: not integrated"
    held_low = fresh()
    held_low.set_saturation(thrust="lower", rudder="free")
    assert two_updates(held_low)[0] == pytest.approx(trapezoid, rel=1e-12), "it moves thrust off the lower limit"
    assert held_up.saturation == {"thrust": "upper", "rudder": "free"}
    assert fresh().saturation == {"thrust": "free", "rudder": "free"}


@pytest.mark.parametrize("kwargs, name", [
    (dict(thrust="up", rudder="free"), "thrust"),
    (dict(thrust="free", rudder=1), "rudder"),
    (dict(thrust=None, rudder="free"), "thrust"),
    (dict(thrust="free", rudder="Lower"), "rudder"),
])
def test_set_saturation_refuses_a_bad_side_by_name(kwargs: dict, name: str) -> None:
    c = fresh()
    with pytest.raises(ConfigError, match=f"{name} must be one of 'free', 'upper', 'lower'"):
        c.set_saturation(**kwargs)
    assert c.saturation == {"thrust": "free", "rudder": "free"}
    with pytest.raises(TypeError):
        c.set_saturation("upper", "free")  # type: ignore[misc]


# ------------------------------------------------------------------------------ Mission
def fly(mission: Mission, initial: np.ndarray, duration_s: float, dt: float = 0.1,
        limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
        anti_windup: bool = False) -> list[dict]:
    """A 10 Hz autopilot loop, the plant integrated at 0.1 s with the input held."""
    vessel, y, log = Vessel.lauv(), initial.copy(), []
    for k in range(int(round(duration_s / dt))):
        out = mission.update(k * dt, y)
        f = out["f"].copy()
        if limits is not None:
            sides = []
            for i, (lo, hi) in enumerate(limits):
                sides.append("upper" if f[i] > hi else "lower" if f[i] < lo else "free")
                f[i] = min(max(f[i], lo), hi)
            if anti_windup:
                mission.set_saturation(thrust=sides[0], rudder=sides[1])
        log.append(dict(out, t_s=k * dt, applied=f))
        y = rk4(vessel, y, f, dt)
    return log


def test_a_tracking_mission_switches_and_completes_on_the_schedule_of_its_legs() -> None:
    # Legs of 60 m at 1 m/s and 50 m (30 north, 40 east) at 1.25 m/s: the reference passes
    # the middle waypoint at 60 s and reaches the last at 60 + 50 / 1.25 = 100 s.
    waypoints = {"points_m": [[0, 0], [60, 0], [90, 40]], "speeds_m_s": [1.0, 1.25]}
    mission = Mission(Vessel.lauv(), waypoints, 1.0, **GAINS)
    assert (mission.leg, mission.leg_count, mission.mode, mission.is_complete()) == (0, 2, "tracking", False)
    log = fly(mission, state_with_hand_at(0.0, 0.0, 0.0, 1.0), 120.0)
    for row in log:
        assert row["leg"] == (1 if row["t_s"] >= 60.0 else 0), row["t_s"]
        assert row["complete"] == (row["t_s"] >= 60.0 + 50.0 / 1.25), row["t_s"]
        assert set(row) >= {"tau", "f", "error_m", "integral_m_s", "current_estimate_m_s", "gap_s"}
    assert mission.is_complete() and mission.leg == 1
    assert "complete=True" in repr(mission)


def test_a_path_following_mission_completes_at_the_last_finish_line() -> None:
    # The rule, from the hand position computed here: complete from the first update at which
    # h is within switch_distance_m of the last waypoint along the last leg.
    waypoints = {"points_m": [[0, 0], [80, 0], [80, 80]], "speeds_m_s": 1.0, "switch_distance_m": 5.0}
    mission = Mission(Vessel.lauv(), waypoints, 1.0, **GAINS, mode="path_following")
    log = fly(mission, state_with_hand_at(0.0, 0.0, 0.0, 1.0), 200.0)
    completed = [row["t_s"] for row in log if row["complete"]]
    assert completed, "the mission completes"
    first = next(i for i, row in enumerate(log) if row["complete"])
    along_last = log[first]["hand_position_m"][1]
    before = log[first - 1]["hand_position_m"][1]
    assert log[first]["leg"] == 1 and along_last >= 75.0 > before
    assert all(row["complete"] for row in log[first:]), "latched"


def test_a_single_leg_mission_is_the_controller_on_that_line() -> None:
    waypoints = {"points_m": [[5, -3], [5 + 300 * math.cos(0.4), -3 + 300 * math.sin(0.4)]], "speeds_m_s": 0.9, "t0_s": 2.0}
    mission = Mission(Vessel.lauv(), waypoints, 1.0, **GAINS)
    controller = Controller(Vessel.lauv(), Line([5, -3], 0.4, 0.9, t0_s=2.0), 1.0, **GAINS)
    y = state_with_hand_at(-20.0, 30.0, 2.0, 0.0)
    for k in range(200):
        a, b = mission.update(2.0 + 0.1 * k, y), controller.update(2.0 + 0.1 * k, y)
        for key, value in b.items():
            if value is None:
                assert a[key] is None, key
            else:
                np.testing.assert_allclose(a[key], value, rtol=1e-12, atol=1e-12, err_msg=key)
        y = rk4(Vessel.lauv(), y, a["f"], 0.1)


def test_anti_windup_through_a_python_mission_keeps_the_estimate_near_the_unlimited_one() -> None:
    # Started at rest 40 m behind the path heading away from it, through the LAUV's limits
    # (0 to 10 N, +-25 deg): without the saturation fed back the current estimate winds up past
    # anything the unlimited loop's estimate reaches; with it, it stays within it. All three
    # end on the true current.
    waypoints = {"points_m": [[0, 0], [150, 0], [150, 150]], "speeds_m_s": 1.0}
    initial = state_with_hand_at(-40.0, 0.0, math.pi, 0.0)
    limits = ((0.0, 10.0), (-math.radians(25), math.radians(25)))

    def peak(**kw: object) -> tuple[float, np.ndarray]:
        mission = Mission(Vessel.lauv(), waypoints, 1.0, **GAINS)
        log = fly(mission, initial, 600.0, **kw)  # type: ignore[arg-type]
        return max(float(np.linalg.norm(r["current_estimate_m_s"])) for r in log), mission.current_estimate_m_s

    ideal, ideal_end = peak()
    wound, wound_end = peak(limits=limits)
    held, held_end = peak(limits=limits, anti_windup=True)
    assert wound > 1.5 * ideal, (wound, ideal)
    assert held < 1.1 * ideal, (held, ideal)
    for end in (ideal_end, wound_end, held_end):
        np.testing.assert_allclose(end, CURRENT, atol=2e-3)


def test_a_mission_refuses_bad_input_by_name() -> None:
    lauv = Vessel.lauv()
    with pytest.raises(ConfigError, match="previous waypoint .* at index 1"):
        Mission(lauv, {"points_m": [[0, 0], [0, 0]], "speeds_m_s": 1.0}, 1.0, **GAINS)
    with pytest.raises(ConfigError, match="points_m"):
        Mission(lauv, {"speeds_m_s": 1.0}, 1.0, **GAINS)
    with pytest.raises(ConfigError, match="mode"):
        Mission(lauv, {"points_m": [[0, 0], [10, 0]], "speeds_m_s": 1.0}, 1.0, **GAINS, mode="loiter")
    mission = Mission(lauv, {"points_m": [[0, 0], [10, 0]], "speeds_m_s": 1.0}, 1.0, **GAINS)
    with pytest.raises(ConfigError, match="rudder"):
        mission.set_saturation(thrust="free", rudder="stuck")
    mission.update(1.0, state_with_hand_at(0, 0, 0, 1))
    with pytest.raises(handpos.HandposError):
        mission.update(0.5, state_with_hand_at(0, 0, 0, 1))
    with pytest.raises(ConfigError, match="state"):
        mission.update(2.0, [0.0] * 5)


# ------------------------------------------------------------------ the state at a point
def test_point_and_pivot_states_are_inverse_and_follow_rigid_body_kinematics() -> None:
    rng = np.random.default_rng(18)
    for _ in range(200):
        s = np.concatenate([rng.uniform(-500, 500, 2), rng.uniform(-7, 7, 1), rng.uniform(-1, 1, 3)])
        d = float(rng.uniform(-5, 5))
        a = handpos.point_state_from_pivot(s, d)
        # The definition, written here: p + d (cos psi, sin psi), sway + d r.
        np.testing.assert_allclose(a[:2], s[:2] + d * np.array([math.cos(s[2]), math.sin(s[2])]), atol=1e-12)
        assert (a[2], a[3], a[5]) == (s[2], s[3], s[5])
        assert a[4] == pytest.approx(s[4] + d * s[5], abs=1e-15)
        np.testing.assert_allclose(handpos.pivot_state_from_point(a, d), s, atol=1e-9)


def test_the_point_velocity_is_the_derivative_of_its_position_along_a_turn() -> None:
    # A hard turn (10 N, 20 deg) of the LAUV: the ground velocity of the antenna 1.5 m ahead of
    # the pivot from its state, R(psi) [u, v_A] + V, against the central difference of its
    # position (O(dt^2), well under the d r term of about 0.1 m/s here).
    lauv, dt, d = Vessel.lauv(), 0.01, 1.5
    ys = [np.array([0.0, 0.0, 0.3, 1.0, 0.0, 0.0])]
    for _ in range(3000):
        ys.append(rk4(lauv, ys[-1], np.array([10.0, math.radians(20)]), dt))
    points = [handpos.point_state_from_pivot(y, d) for y in ys]
    worst, largest_dr = 0.0, 0.0
    for k in range(1, len(ys) - 1):
        fd = (points[k + 1][:2] - points[k - 1][:2]) / (2 * dt)
        psi, u, v = points[k][2], points[k][3], points[k][4]
        ground = np.array([math.cos(psi) * u - math.sin(psi) * v, math.sin(psi) * u + math.cos(psi) * v]) + CURRENT
        worst = max(worst, float(np.linalg.norm(fd - ground)))
        largest_dr = max(largest_dr, abs(d * ys[k][5]))
    assert worst < 3e-4 and largest_dr > 0.05, (worst, largest_dr)


def test_a_centre_of_gravity_state_through_the_vessels_pivot_offset() -> None:
    lauv = Vessel.lauv()
    assert lauv.offset_from_pivot_m(0.0) == -lauv.pivot_offset_m
    assert lauv.offset_from_pivot_m(0.4) == pytest.approx(0.4 - lauv.pivot_offset_m, abs=1e-15)
    pivot = np.array([10.0, 20.0, -2.0, 1.2, -0.1, 0.3])
    cg = handpos.point_state_from_pivot(pivot, lauv.offset_from_pivot_m(0.0))
    # nu_O = T nu_P with T = [[1, 0, 0], [0, 1, -x_P], [0, 0, 1]] (Vessel's move to its pivot).
    assert cg[4] == pytest.approx(pivot[4] - lauv.pivot_offset_m * pivot[5], abs=1e-15)
    with pytest.raises(ConfigError, match="x_m"):
        lauv.offset_from_pivot_m(float("nan"))
    with pytest.raises(ConfigError, match="offset_m"):
        handpos.pivot_state_from_point(pivot, float("inf"))
    with pytest.raises(ConfigError, match="offset_m"):
        handpos.pivot_state_from_point(pivot, "1.0")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="state"):
        handpos.point_state_from_pivot(pivot[:4], 1.0)


def test_the_readme_mission_example_runs() -> None:
    from pathlib import Path
    import re

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "handpos.Mission(" in b]
    assert len(blocks) == 1
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own README
    assert namespace["out"]["leg"] == 0  # type: ignore[index]
