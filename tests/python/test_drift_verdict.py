"""The verdict's heading in a drifting current: each judged sample against the steady heading
of the true current at that sample (the recorded current_x, current_y), not of the mean one;
run_batch and a single run agree; a constant current is judged as before."""

from __future__ import annotations

import math

import numpy as np
import pytest

import handpos
from handpos import Scenario
from handpos import _handpos as native
from handpos._format import verdict_line

MEAN_CURRENT = (-0.05, 0.16)
DURATION_S = 600.0


def drifting(duration_s: float = DURATION_S) -> Scenario:
    """The paper's case with faster outer-loop poles (kp 2, kv 10, kI 0.2: Hurwitz, kv kp > kI)
    in a current drifting slowly and widely about the paper's (3000 s, 5 cm/s, 20 deg): the
    vehicle follows the moving equilibrium within centimetres, while the crab angle moves by
    degrees."""
    data = Scenario.paper().to_dict()
    data["name"] = "paper-drifting"
    data["current"] = {"kind": "gauss_markov", "velocity": list(MEAN_CURRENT), "time_constant_s": 3000.0,
                       "speed_sigma_m_s": 0.05, "direction_sigma_deg": 20.0, "seed": 1}
    data["controller"].update(kp=[2.0, 2.0], kv=[10.0, 10.0], ki=[0.2, 0.2])
    data["simulation"].update(dt=0.05, duration=duration_s)
    return Scenario.from_dict(data)


def wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + math.pi, math.tau) - math.pi


def crab_heading(vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """ERRATA.md's steady state of Theorem 1 on the line along north (course 0, u_d = 1 m/s,
    so the line frame is NED): psi = atan2(-V_y, u_d - V_x)."""
    return np.arctan2(-vy, 1.0 - vx)


def test_a_run_following_a_drifting_current_converges_and_the_mean_currents_heading_would_fail_it() -> None:
    result = drifting().run()
    summary = result.summary
    t, psi = result["t"], result["psi"]
    window = t >= 0.9 * DURATION_S
    own = crab_heading(result["current_x"], result["current_y"])
    mean = math.atan2(-MEAN_CURRENT[1], 1.0 - MEAN_CURRENT[0])
    assert math.degrees(np.ptp(own)) > 2.0, "the crab angle moves by degrees over the run"
    worst_own = float(np.abs(wrap(psi - own))[window].max())
    worst_mean = float(np.abs(wrap(psi - mean))[window].max())
    # Judged against each sample's own current: within 1 deg, and converged.
    verdict = summary["convergence"]
    assert summary["converged"] is True, verdict
    assert abs(verdict["worst_heading_error_rad"] - worst_own) < 1e-12
    assert worst_own < math.radians(1.0)
    assert "for each sample's current" in verdict_line(summary)
    # The summary's prediction stays the mean current's, and against it the run fails.
    assert abs(math.radians(summary["predicted_heading_deg"]) - mean) < 1e-12
    assert worst_mean > math.radians(1.0)
    # judge_convergence on the recorded arrays: one heading (the old reference) fails on the
    # heading test, one heading per sample gives the run's verdict.
    arrays = (t, result["along_track_error"], result["cross_track_error"], psi, result["r"])
    old = handpos.judge_convergence(*arrays, mode="tracking", predicted_heading_rad=mean,
                                    t_start_s=0.0, t_end_s=DURATION_S)
    assert old["converged"] is False and old["failed"] == "heading", old
    new = handpos.judge_convergence(*arrays, mode="tracking", predicted_heading_rad=own,
                                    t_start_s=0.0, t_end_s=DURATION_S)
    assert new["converged"] is True and new["worst_heading_error_rad"] == verdict["worst_heading_error_rad"]


def test_run_batch_and_the_single_run_agree_in_a_drifting_current() -> None:
    realistic = Scenario.shipped("lauv-realistic")
    shorter = Scenario.from_dict({**realistic.to_dict(),
                                  "simulation": {**realistic.to_dict()["simulation"], "duration": 300.0}})
    for scenario in (drifting(), shorter):
        duration = scenario.simulation.duration_s
        summary = scenario.run().summary
        table = native.run_batch([scenario.build()[2]], duration, workers=1)
        verdict = summary["convergence"]
        assert bool(table["converged"][0]) is summary["converged"], (scenario.name, verdict)
        assert table["failed"][0] == verdict["failed"]
        assert table["samples_judged"][0] == verdict["samples_judged"]
        assert table["worst_heading_error_deg"][0] == math.degrees(verdict["worst_heading_error_rad"])
        assert table["worst_position_error_m"][0] == verdict["worst_position_error_m"]
    assert summary["true_current_varied"]


def test_a_constant_current_is_judged_against_the_one_predicted_heading_as_before() -> None:
    # The paper's case: the run's verdict is judge_convergence's with the one heading of the
    # report, value for value.
    scenario = Scenario.paper()
    result = scenario.run()
    predicted = scenario.check()["steady_state"]["heading_rad"]
    arrays = (result["t"], result["along_track_error"], result["cross_track_error"], result["psi"], result["r"])
    constant = handpos.judge_convergence(*arrays, mode="tracking", predicted_heading_rad=predicted,
                                         t_start_s=0.0, t_end_s=600.0)
    verdict = result.summary["convergence"]
    for key in ("converged", "failed", "samples_judged", "worst_position_error_m",
                "worst_heading_error_rad", "worst_yaw_rate_rad_s", "window_start_s"):
        assert verdict[key] == constant[key], key
    assert not result.summary["true_current_varied"]
    assert "for each sample's current" not in verdict_line(result.summary)


def test_a_per_sample_heading_of_the_wrong_length_or_kind_is_refused() -> None:
    t = np.linspace(0.0, 10.0, 11)
    zeros = np.zeros_like(t)

    def judge(heading: object) -> native.Verdict:
        return handpos.judge_convergence(t, zeros, zeros, zeros, zeros, mode="tracking",
                                         predicted_heading_rad=heading,  # type: ignore[arg-type]
                                         t_start_s=0.0, t_end_s=10.0)

    with pytest.raises(handpos.HandposError, match=r"predicted_heading_rad must have as many samples as t_s \(11\), got 3"):
        judge(np.zeros(3))
    with pytest.raises(handpos.HandposError, match="predicted_heading_rad must be a number or .*north"):
        judge("north")
    # A non-finite heading of one sample fails the run as a non-finite value does.
    heading = np.zeros_like(t)
    heading[-1] = math.nan
    v = judge(heading)
    assert v["converged"] is False and v["failed"] == "non_finite"
