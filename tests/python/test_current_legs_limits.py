"""Issue 17, section 4: the true (drifting) current in the summary and the figures; the check
of a waypoint path leg by leg, and the leg a run's prediction is of; the steady thrust and
rudder against the actuator limits. Each against a value computed here from its definition."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handpos import Scenario, Vessel, cli, plots
from handpos._format import run_table

from test_cli import run_cli

CURRENT = (-0.05, 0.16)


def paper(duration_s: float = 60.0, dt_s: float = 0.05, **tables: dict[str, Any]) -> Scenario:
    data = Scenario.paper().to_dict()
    data["simulation"].update({"duration": duration_s, "dt": dt_s})
    for table, values in tables.items():
        # A new kind of trajectory or current replaces the table; otherwise keys change.
        data[table] = dict(values) if "kind" in values else {**data.get(table, {}), **values}
    return Scenario.from_dict(data)


def crab_heading_deg(course_deg: float, u_d: float, current: tuple[float, float]) -> float:
    """Theorem 1's steady heading on a line of course ``course_deg`` (tracking), from the
    current in the line frame."""
    c = math.radians(course_deg)
    vx = current[0] * math.cos(c) + current[1] * math.sin(c)
    vy = -current[0] * math.sin(c) + current[1] * math.cos(c)
    return course_deg + math.degrees(math.atan2(-vy, u_d - vx))


# ------------------------------------------------------------------------------ true current
@pytest.fixture(scope="module")
def drifting() -> Any:
    return paper(120.0, current={"kind": "gauss_markov", "velocity": list(CURRENT),
                                 "time_constant_s": 20.0, "speed_sigma_m_s": 0.05,
                                 "direction_sigma_deg": 30.0, "seed": 3}).run()


def test_the_summary_s_true_current_is_the_drifted_one_at_the_end(drifting: Any) -> None:
    s = drifting.summary
    final = [float(drifting["current_x"][-1]), float(drifting["current_y"][-1])]
    assert s["true_current"] == final
    assert math.dist(final, CURRENT) > 0.01  # it did drift away from the configured mean
    assert s["true_current_varied"] is True
    # The estimate's error is against the current the vehicle was in then.
    assert s["current_estimate_error_m_s"] == pytest.approx(
        [drifting["current_x_est"][-1] - final[0], drifting["current_y_est"][-1] - final[1]],
        rel=1e-12)
    assert "true current at the end" in "\n".join(run_table(s))


def test_the_errors_figure_draws_the_true_current_as_it_drifted(drifting: Any) -> None:
    figure = plots.errors_figure(drifting)
    lines = {line.get_label(): line for line in figure.axes[1].get_lines()}
    drawn = lines["true $V_x$"].get_ydata()
    np.testing.assert_allclose(np.unique(drawn), np.unique(drifting["current_x"]))


def test_a_constant_current_keeps_its_summary_and_table() -> None:
    result = paper(20.0).run()
    assert result.summary["true_current"] == list(CURRENT)
    assert result.summary["true_current_varied"] is False
    assert "(predicted current = the true current, which" in "\n".join(
        run_table(result.summary))


# ------------------------------------------------------------------------------ legs
# Leg 0 north at 0.5 m/s: (13) holds (U_d = |(0.55, -0.16)| = 0.573 < Y2/Y1 = 0.82); leg 1 east
# at 1 m/s: it does not (U_d = |(1 - 0.16, -0.05)| = 0.841).
POINTS = [[0.0, 0.0], [50.0, 0.0], [50.0, 200.0]]
LEGS = {"kind": "waypoints", "points": POINTS, "speeds": [0.5, 1.0]}


def test_check_reports_every_leg_and_fails_on_the_leg_that_fails() -> None:
    report: Any = paper(trajectory=LEGS).check()
    legs = report["legs"]
    assert [entry["leg"] for entry in legs] == [0, 1]
    assert legs[0]["ok"] and not legs[1]["ok"]
    assert not report["ok"]  # leg 0 alone held everything
    eq13 = next(c for c in report["conditions"] if c["name"] == "eq13_speed")
    assert eq13["leg"] == 1 and not eq13["holds"]
    assert eq13["value"] == pytest.approx(math.hypot(1 - 0.16, 0.05), rel=1e-12)
    for entry, course, u_d in ((legs[0], 0.0, 0.5), (legs[1], 90.0, 1.0)):
        assert entry["course_deg"] == pytest.approx(course)
        assert entry["speed_m_s"] == u_d
        assert math.degrees(entry["steady_state"]["heading_rad"]) == pytest.approx(
            crab_heading_deg(course, u_d, CURRENT), rel=1e-12)
    assert report["steady_state"]["leg"] == 0
    # A line: one leg, the report's own.
    line: Any = paper().check()
    assert len(line["legs"]) == 1 and line["legs"][0]["conditions"] == line["conditions"]


def test_handpos_check_prints_each_leg_and_names_the_failing_one(tmp_path: Path) -> None:
    path = tmp_path / "legs.toml"
    path.write_text(paper(trajectory=LEGS).to_toml_str(), encoding="utf-8")
    done = run_cli(["check", str(path)])
    assert done.code == cli.EXIT_FAILED
    assert "eq13_speed (leg 1)" in done.out
    assert "leg 0 of 2: (0, 0) -> (50, 0) m, course 0 deg, u_d 0.5 m/s: all" in done.out
    assert "leg 1 (the last): (50, 0) -> (50, 200) m" in done.out
    heading_1 = crab_heading_deg(90.0, 1.0, CURRENT)
    assert f"heading {heading_1:.6g} deg" in done.out


def test_a_waypoint_run_names_the_leg_its_predicted_heading_is_of() -> None:
    # 50 m at 0.5 m/s: on leg 1 (the last) from 100 s.
    result = paper(160.0, trajectory=LEGS).run()
    s = result.summary
    assert s["predicted_leg"] == 1 == int(result["leg"][-1])
    assert s["predicted_heading_deg"] == pytest.approx(crab_heading_deg(90.0, 1.0, CURRENT))
    assert "heading of leg 1 (the last)" in "\n".join(run_table(s))
    # Stopped on leg 0, the prediction is leg 0's, and says so.
    early = paper(60.0, trajectory=LEGS).run().summary
    assert early["predicted_leg"] == 0
    assert early["predicted_heading_deg"] == pytest.approx(crab_heading_deg(0.0, 0.5, CURRENT))
    assert "heading of leg 0 of 2" in "\n".join(run_table(early))


# ------------------------------------------------------------------------------ limits
LAUV_QUADRATIC = [-2.4, -80.0, -9.1]


def steady_thrust(quadratic: list[float] | None = None) -> float:
    """The thrust at which the LAUV's surge is in equilibrium at the paper's U_d, r = v = 0,
    rudder 0: the root of the plant's u' (eq. 1, plus X_uu |u| u / m11), found by bisection on
    Vessel.derivative."""
    vessel = Vessel.lauv()
    u = math.hypot(1.0 - CURRENT[0], CURRENT[1])
    m11 = float(vessel.mass[0][0])

    def surge(thrust: float) -> float:
        state = [0.0, 0.0, 0.0, u, 0.0, 0.0]
        du = float(vessel.derivative(state, [thrust, 0.0], [0.0, 0.0])[3])
        return du + (quadratic[0] * u * abs(u) / m11 if quadratic else 0.0)

    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if surge(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_a_steady_thrust_beyond_the_limit_fails_check_by_name() -> None:
    needed = steady_thrust()
    report: Any = paper(actuators={"thrust": [0.0, 0.9 * needed]}).check()
    thrust = next(c for c in report["conditions"] if "thrust" in c["name"])
    assert thrust["name"] == "steady_thrust_within_limits" and not thrust["holds"]
    assert thrust["value"] == pytest.approx(needed, rel=1e-9)
    assert thrust["bound"] == pytest.approx(0.9 * needed)
    assert not report["ok"]
    assert not any("rudder" in c["name"] for c in report["conditions"])  # rudder not limited
    roomy: Any = paper(actuators={"thrust": [0.0, 1.1 * needed], "rudder_deg": [-25, 25]}).check()
    names = {c["name"]: c["holds"] for c in roomy["conditions"]}
    assert names["steady_thrust_within_limits"] and names["steady_rudder_within_limits"]
    # No [actuators]: no such condition, the paper's report as it was.
    assert not any("steady" in c["name"] for c in paper().check()["conditions"])


def test_the_steady_thrust_includes_the_plant_s_quadratic_drag() -> None:
    linear, quadratic = steady_thrust(), steady_thrust(LAUV_QUADRATIC)
    assert quadratic > 1.5 * linear
    limit = 0.5 * (linear + quadratic)  # enough for the model, not for the plant
    scenario = paper(actuators={"thrust": [0.0, limit]},
                     plant={"quadratic_damping": LAUV_QUADRATIC})
    report: Any = scenario.check()
    thrust = next(c for c in report["conditions"] if c["name"] == "steady_thrust_within_limits")
    assert not thrust["holds"] and thrust["value"] == pytest.approx(quadratic, rel=1e-9)
    assert "quadratic" in thrust["description"]


def test_handpos_run_warns_of_the_steady_thrust_with_value_and_bound(tmp_path: Path) -> None:
    needed = steady_thrust()
    path = tmp_path / "weak.toml"
    path.write_text(paper(5.0, actuators={"thrust": [0.0, 2.0]}).to_toml_str(), encoding="utf-8")
    done = run_cli(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    line = next(x for x in done.err.splitlines() if "steady_thrust_within_limits" in x)
    assert f"value {needed:.6g}" in line and "bound 2" in line


def test_check_refuses_bad_limits_and_plants_by_name() -> None:
    from handpos import ConfigError, Controller, Line

    controller = Controller(Vessel.lauv(), Line(speed_m_s=1.0), 1.0, kp=[0.5, 0.5],
                            kv=[10, 10], ki=[0.007, 0.007])
    for kwargs, words in (
        ({"limits": {"thrust_n": [1.0, 0.0]}}, "thrust limits (N)"),
        ({"limits": {"thrust_n": [0.0, math.nan]}}, "thrust limits (N) must be finite"),
        ({"limits": {"thrust": [0.0, 1.0]}}, 'unknown key "thrust"'),
        ({"limits": {"thrust_n": [0.0, 1.0]}, "plant_vessel": 3}, "plant_vessel"),
        ({"limits": {"thrust_n": [0.0, 1.0]}, "quadratic_damping": [1.0, 0.0, 0.0]}, "X_uu"),
    ):
        with pytest.raises(ConfigError, match=re.escape(words)):
            controller.check(CURRENT, **kwargs)
