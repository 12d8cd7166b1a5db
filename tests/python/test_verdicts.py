"""Verdicts a user can trust (issue: the path-following forward condition, the sampled-data
condition, the convergence verdict, messages that help) and the controller in a real loop
(a line time origin, gaps, set_line, a bumpless start), from Python and the command line."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest

import handpos
from handpos import Scenario

from test_cli import run_cli, write_scenario

PAPER_CURRENT = (-0.05, 0.16)


def scenario(**tables: dict[str, Any]) -> Scenario:
    data = Scenario.paper().to_dict()
    for table, values in tables.items():
        data[table].update(values)
    return Scenario.from_dict(data)


def no_sway_damping(**tables: dict[str, Any]) -> Scenario:
    """Assumption 6 broken: m23 = 0 (Y1 = 0) and no sway damping (Y2 = 0); the rudder makes yaw
    only, so the origin is the pivot point."""
    vessel = {
        "mass": [[19.0, 0, 0], [0, 34.0, 0], [0, 0, 2.1]],
        "damping": [[2.4, 0, 0], [0, 0, 0], [0, 0, 9.7]],
        "actuation": [[1.0, 0], [0, 0], [0, -7.68]],
        "frame": "pivot",
    }
    data = Scenario.paper().to_dict()
    data["name"] = "no-sway-damping"
    data["vessel"] = vessel
    for table, values in tables.items():
        data[table].update(values)
    return Scenario.from_dict(data)


def verdict_by_hand(result: handpos.Result, predicted_heading_rad: float,
                    duration_s: float) -> bool:
    """The documented criterion, computed again with numpy: over the last 10 % of the planned
    run, |e| <= 0.1 m, heading within 1 deg of the prediction (wrapped), |r| <= 0.5 deg/s."""
    t = result["t"]
    window = t >= 0.9 * duration_s
    if not window.any():
        return False
    error = np.hypot(result["along_track_error"], result["cross_track_error"])[window]
    heading = np.remainder(result["psi"][window] - predicted_heading_rad + math.pi, math.tau) - math.pi
    rate = result["r"][window]
    return bool((error <= 0.1).all() and (np.abs(heading) <= math.radians(1)).all()
                and (np.abs(rate) <= math.radians(0.5)).all())


# ------------------------------------------------------------------------ the verdict
def test_the_paper_case_converges_and_the_spinning_vessel_does_not() -> None:
    paper = Scenario.paper()
    result = paper.run()
    predicted = paper.check()["steady_state"]["heading_rad"]
    assert result.converged is True and result.summary["converged"] is True
    assert verdict_by_hand(result, predicted, 600.0)
    assert result.summary["convergence"]["samples_judged"] == 6001  # t = 540 ... 600 s

    spinning = no_sway_damping()
    report = spinning.check()
    assert not report["ok"]
    result = spinning.run()
    assert not result.diverged
    assert result.converged is False and result.summary["converged"] is False
    assert not verdict_by_hand(result, report["steady_state"]["heading_rad"], 600.0)
    assert result.summary["convergence"]["failed"] in ("heading", "yaw_rate")
    # The hand position tracked the line all the same, while the heading spun.
    window = result["t"] >= 540.0
    assert np.abs(result["cross_track_error"][window]).max() < 0.1
    assert np.abs(result["r"][window]).max() > math.radians(20)
    assert abs(result["psi"][-1]) > 4 * math.tau


def test_the_run_table_prints_the_verdict_and_strict_fails_a_run_that_did_not_converge(
        tmp_path: Path) -> None:
    # u_d = 0.5: every condition holds (at dt = 0.01 s too), so only the verdict can fail.
    short = write_scenario(tmp_path / "short.toml", "short", trajectory={"speed": 0.5},
                           simulation={"duration": 30.0})
    assert run_cli(["check", str(short)]).code == 0
    lenient = run_cli(["run", str(short), "--out", str(tmp_path / "a")])
    assert lenient.code == 0, lenient.err
    assert "verdict: NOT converged" in lenient.out
    strict = run_cli(["run", str(short), "--out", str(tmp_path / "b"), "--strict"])
    assert strict.code == 1
    assert "did not converge (--strict)" in strict.err
    # Written all the same: the verdict is judged on the data.
    assert (tmp_path / "b" / "summary.json").is_file()
    full = write_scenario(tmp_path / "full.toml", "full", trajectory={"speed": 0.5})
    completed = run_cli(["run", str(full), "--out", str(tmp_path / "c"), "--strict"])
    assert completed.code == 0, completed.err
    assert "verdict: converged" in completed.out


def test_the_spinning_vessel_is_reported_not_converged_by_the_command(tmp_path: Path) -> None:
    path = tmp_path / "spin.toml"
    path.write_text(no_sway_damping().to_toml_str(), encoding="utf-8")
    completed = run_cli(["run", str(path), "--out", str(tmp_path / "out")])
    assert completed.code == 0, completed.err  # a warning, not --strict
    assert "verdict: NOT converged" in completed.out


# ------------------------------------------------------------------------ sampled loop
def test_the_sampled_condition_agrees_with_the_runs_on_both_sides_of_the_bound(
        tmp_path: Path) -> None:
    # The paper's gains at u_d = 0.5: every continuous-time condition holds; hold sampling
    # converges at dt = 0.15 s and diverges at dt = 0.2 s.
    for dt, holds in [(0.15, True), (0.2, False)]:
        s = scenario(trajectory={"speed": 0.5}, simulation={"dt": dt})
        report = s.check()
        continuous = [c for c in report["conditions"]
                      if not c["name"].startswith(("sampled_", "preflight_"))]
        assert all(c["holds"] for c in continuous)
        sampled = {c["name"]: c["holds"] for c in report["conditions"]
                   if c["name"].startswith("sampled_")}
        assert sampled == {"sampled_x": holds, "sampled_y": holds, "sampled_loop": holds}
        # The start flown: it stays inside at 0.15 s and leaves the envelope at 0.2 s.
        preflight = {c["name"]: c["holds"] for c in report["conditions"]
                     if c["name"].startswith("preflight_")}
        assert preflight == {"preflight_envelope": holds, "preflight_inputs": True}
        path = tmp_path / f"dt{dt}.toml"
        path.write_text(s.to_toml_str(), encoding="utf-8")
        check = run_cli(["check", str(path)])
        assert check.code == (0 if holds else 1)
        result = s.run()
        if holds:
            assert result.converged is True
        else:
            assert result.diverged and result.converged is False
            largest = report["largest_stable_dt_s"]
            assert largest is not None and 0.15 < largest < 0.2
            assert f"dt < {largest:.4g} s" in check.out
    # Continuous sampling: no outer-loop model of the hold; the whole loop (integrated by
    # RK4 over the step) and the pre-flight.
    names = [c["name"] for c in scenario(simulation={"sampling": "continuous"}).check()["conditions"]]
    assert len(names) == 15 and names[12:] == ["sampled_loop", "preflight_envelope", "preflight_inputs"]


# ------------------------------------------------------------------------ forward motion
@pytest.mark.parametrize("current, forward", [((-1.0, 0.1), False), ((0.6, 0.1), True)])
def test_path_following_forward_condition_matches_the_run(
        current: tuple[float, float], forward: bool) -> None:
    # Path following regulates the water-relative speed of h along the line to u_d, so over
    # ground h moves at u_d + V_x: -0.5 and +1.1 m/s here.
    s = scenario(controller={"mode": "path_following"}, trajectory={"speed": 0.5},
                 current={"velocity": list(current)})
    report = s.check()
    condition = next(c for c in report["conditions"] if c["name"] == "assumption7_path_following")
    assert condition["holds"] is forward
    result = s.run()
    t, hx = result["t"], result["hx"]
    late = t >= 500.0
    speed = np.polyfit(t[late], hx[late], 1)[0]  # the line is along NED x
    assert speed == pytest.approx(0.5 + current[0], abs=1e-3)
    assert bool(speed > 0) is forward


# ------------------------------------------------------------------------ messages
def test_a_failed_13_says_it_is_sufficient_and_gives_the_largest_speed(tmp_path: Path) -> None:
    vessel = handpos.Vessel.lauv()
    k = vessel.coefficients
    bound = k["Y2"] / k["Y1"]
    vx, vy = PAPER_CURRENT
    # (13): (u_d - V_x)^2 + V_y^2 < (Y2/Y1)^2, so u_d < V_x + sqrt((Y2/Y1)^2 - V_y^2).
    top = vx + math.sqrt(bound**2 - vy**2)
    report = Scenario.paper().check()
    assert report["eq13_max_speed_m_s"] == pytest.approx(top, rel=1e-12)
    completed = run_cli(["check"])
    assert completed.code == 1
    assert "sufficient, not necessary" in completed.out
    assert f"u_d < {top:.4g} m/s" in completed.out
    # A speed just below it makes (13) hold.
    below = scenario(trajectory={"speed": top * 0.999}).check()
    assert next(c for c in below["conditions"] if c["name"] == "eq13_speed")["holds"]


def test_sname_signed_damping_is_refused_with_a_hint() -> None:
    vessel = handpos.Vessel.lauv()
    mass = [[19.0, 0, 0], [0, 34.0, 0], [0, 0, 2.1]]
    sname = [[-2.4, 0, 0], [0, -23.0, 11.5], [0, -3.1, -9.7]]  # X_u, Y_v, Y_r, N_v, N_r
    actuation = [[1.0, 0], [0, 19.2], [0, -7.68]]
    with pytest.raises(handpos.ModelError, match=r"damping matrix entry \[0\]\[0\] = -2.4 is negative.*SNAME"):
        handpos.Vessel(mass, sname, actuation)
    with pytest.raises(handpos.ScenarioError, match=r"\[vessel\]: damping matrix entry"):
        no_sway_damping().__class__.from_dict({
            **Scenario.paper().to_dict(),
            "vessel": {"mass": mass, "damping": sname, "actuation": actuation},
        }).build()
    assert vessel.pivot_offset_m > 0  # the right signs still build


# ------------------------------------------------------------------------ a real loop
def at_start(hand_distance_m: float = 1.0) -> list[float]:
    """At rest, heading along the line (course 0), with h on the line's start (0, 0)."""
    return [-hand_distance_m, 0.0, 0.0, 0.0, 0.0, 0.0]


def paper_controller(line: handpos.Line,
                     mode: Literal["tracking", "path_following"] = "tracking") -> handpos.Controller:
    return handpos.Controller(handpos.Vessel.lauv(), line, 1.0, kp=[0.5, 0.5], kv=[10, 10],
                              ki=[0.007, 0.007], mode=mode)


def test_a_boot_clock_with_the_line_time_origin() -> None:
    naive = paper_controller(handpos.Line(speed_m_s=1.0))
    out = naive.update(3600.0, at_start())
    assert out["error_m"][0] == pytest.approx(-3600.0)
    assert out["f"][0] > 3e4  # tens of kN
    anchored = paper_controller(handpos.Line(speed_m_s=1.0, t0_s=3600.0))
    out = anchored.update(3600.0, at_start())
    assert list(out["error_m"]) == [0.0, 0.0]
    fresh = paper_controller(handpos.Line(speed_m_s=1.0)).update(0.0, at_start())
    assert list(out["f"]) == list(fresh["f"])
    assert handpos.Line(t0_s=3600.0).t0_s == 3600.0
    with pytest.raises(handpos.ConfigError, match="t0"):
        handpos.Line(t0_s=math.nan)


def converged_controller(mode: str = "tracking") -> tuple[handpos.Controller, handpos.Simulator]:
    s = scenario(controller={"mode": mode})
    _, controller, sim = s.build()
    sim.run(600.0)
    # The simulator works on its own copy; rebuild the controller's integral states from it.
    controller.set_integral_m_s(sim.output["integral_m_s"])
    return controller, sim


def test_a_late_sample_is_held_and_reported() -> None:
    controller, sim = converged_controller()
    before = controller.current_estimate_m_s
    assert before == pytest.approx(PAPER_CURRENT, abs=1e-3)
    controller.update(600.0, sim.state)
    out = controller.update(630.0, sim.state)  # 30 s late: the reference moved 30 m on
    assert out["gap_s"] == pytest.approx(30.0)
    assert list(out["current_estimate_m_s"]) == list(before)
    # With the policy off, the trapezoid across the gap moves V_x by k_I/k_v * 30 * -30 / 2.
    controller.max_gap_s = 1e9
    controller.set_integral_m_s(sim.output["integral_m_s"])
    controller.update(600.0, sim.state)
    out = controller.update(630.0, sim.state)
    assert out["gap_s"] is None
    assert out["current_estimate_m_s"][0] == pytest.approx(before[0] - 0.0007 * 450, abs=1e-3)
    with pytest.raises(handpos.ConfigError, match="largest integration gap"):
        controller.max_gap_s = 0.0


def test_set_line_keeps_the_ned_estimate_and_a_bumpless_start() -> None:
    controller, sim = converged_controller()
    before = controller.current_estimate_m_s
    chi = math.radians(30)
    controller.set_line(handpos.Line(sim.output["hand_position_m"], chi, 1.0, t0_s=sim.t_s), sim.t_s)
    assert controller.current_estimate_m_s == pytest.approx(before, abs=1e-12)
    # k_I int e = k_v R(chi)^T V, per axis of the new line.
    v_line = [math.cos(chi) * before[0] + math.sin(chi) * before[1],
              -math.sin(chi) * before[0] + math.cos(chi) * before[1]]
    assert controller.integral_m_s * 0.007 / 10 == pytest.approx(v_line, abs=1e-12)
    controller.update(sim.t_s, sim.state)
    with pytest.raises(handpos.ConfigError, match="earlier"):
        controller.set_line(handpos.Line(), sim.t_s - 1.0)
    fresh = paper_controller(handpos.Line(speed_m_s=1.0))
    fresh.set_current_estimate_m_s(PAPER_CURRENT)
    assert fresh.current_estimate_m_s == pytest.approx(PAPER_CURRENT, abs=1e-15)
    with pytest.raises(handpos.ConfigError, match="finite"):
        fresh.set_current_estimate_m_s([math.inf, 0.0])
