#!/usr/bin/env python3
"""How the paper's controller copes with missions: the shipped scenarios, measured.

Runs the shipped scenarios ``paper``, ``lauv-realistic`` and ``lauv-survey`` (or those named on
the command line) and prints, per scenario, from the Result's arrays and summary:

  * the time with an actuator at a limit (samples with thrust_sat or rudder_sat != 0, times the
    sample spacing);
  * the settling time: the first time after which |cross_track_error| stays below 0.5 m;
  * the final along- and cross-track errors;
  * the final current estimate (and its mean over the last 10 % of the run) against the mean of
    the true current (current_x, current_y);
  * for a waypoint path, per leg: the largest and the final |cross-track error|, and when it
    settled below 0.5 m on that leg;
  * the verdict (``result.converged``) and the run time of ``Scenario.run()`` (wall clock).

    .venv/bin/python benches/missions.py
    .venv/bin/python benches/missions.py lauv-survey --threshold 1.0
    .venv/bin/python benches/missions.py lauv-realistic --noise 0.5 0.5 0.02 0.2
    .venv/bin/python benches/missions.py lauv-realistic --without filter --without rates
    .venv/bin/python benches/missions.py lauv-realistic --navigation none

  * with ``--navigation none|kalman``, the scenarios' ``[navigation]`` filter replaced; and for
    every run how smooth the applied inputs are: the RMS of the step-to-step thrust change
    (N), the RMS and peak fin rate (deg/s), and the RMS of the true cross-track error over the
    last 90 s.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
import time

import numpy as np

import handpos
from machine import machine_info

DEFAULT = ("paper", "lauv-realistic", "lauv-survey")


def settling_time(t: np.ndarray, err: np.ndarray, threshold: float) -> float | None:
    """First time after which |err| stays below threshold; None if it is above at the end."""
    above = np.flatnonzero(np.abs(err) >= threshold)
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])


def fmt(value: float | None, spec: str = ".3g") -> str:
    return "never" if value is None else format(value, spec)


#: The parts of a world ``--without`` takes out, and the scenario keys each part is.
PARTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "filter": ("navigation", ()),  # the whole [navigation] table
    "rates": ("actuators", ("rudder_rate_deg_s", "thrust_rate_n_s", "rudder_time_constant_s",
                            "thrust_time_constant_s")),
    "shaping": ("controller", ("steerage_speed", "approach_speed", "wait_distance")),
}


def without(scenario: handpos.Scenario, parts: list[str]) -> handpos.Scenario:
    """``scenario`` with the keys of each of ``parts`` (:data:`PARTS`) removed."""
    data = scenario.to_dict()
    for part in parts:
        table, keys = PARTS[part]
        if not keys:
            data.pop(table, None)
        for key in keys:
            data.get(table, {}).pop(key, None)
    return handpos.Scenario.from_dict(data)


def report(name: str, threshold: float, noise: list[float] | None = None,
           navigation: str | None = None, parts_out: list[str] | None = None) -> None:
    scenario = handpos.Scenario.shipped(name)
    if parts_out:
        scenario = without(scenario, parts_out)
        name = f"{name} without {', '.join(parts_out)}"
    if noise is not None:
        data = scenario.to_dict()
        data["noise"] = {**data.get("noise", {}), "position_m": noise[0], "heading_deg": noise[1],
                         "speed_m_s": noise[2], "yaw_rate_deg_s": noise[3]}
        scenario = handpos.Scenario.from_dict(data)
        name = f"{name} with noise {noise}"
    if navigation is not None:
        data = scenario.to_dict()
        data["navigation"] = {**data.get("navigation", {}), "filter": navigation}
        if navigation == "none":
            data["navigation"] = {"filter": "none"}
        scenario = handpos.Scenario.from_dict(data)
        name = f"{name}, navigation filter {navigation}"
    start = time.perf_counter()
    result = scenario.run()
    run_s = time.perf_counter() - start
    t = result["t"]
    cte = result["cross_track_error"]
    ate = result["along_track_error"]
    spacing = float(np.median(np.diff(t)))
    sat = (result["thrust_sat"] != 0) | (result["rudder_sat"] != 0)
    thrust_sat = float(np.count_nonzero(result["thrust_sat"] != 0) * spacing)
    rudder_sat = float(np.count_nonzero(result["rudder_sat"] != 0) * spacing)
    true_mean = np.array([result["current_x"].mean(), result["current_y"].mean()])
    est = np.array([result["current_x_est"][-1], result["current_y_est"][-1]])
    tail = t >= t[0] + 0.9 * (t[-1] - t[0])
    est_tail = np.array([result["current_x_est"][tail].mean(), result["current_y_est"][tail].mean()])
    summary = result.summary
    print(f"{name}: {summary['steps']} steps of {summary['dt']} s (t = {t[-1]:g} s), "
          f"{summary['mode']}, run in {run_s:.2f} s")
    print(f"  time saturated: {sat.sum() * spacing:.2f} s "
          f"(thrust {thrust_sat:.2f} s, rudder {rudder_sat:.2f} s)")
    print(f"  settling time (|cross-track| < {threshold:g} m from then on): "
          f"{fmt(settling_time(t, cte, threshold), '.2f')} s")
    dt = np.diff(t)
    d_thrust = np.diff(result["thrust"])
    fin_rate = np.degrees(np.diff(result["rudder"])) / dt
    last90 = t >= t[-1] - 90.0
    print(f"  smoothness (applied inputs): RMS step-to-step thrust change "
          f"{np.sqrt(np.mean(d_thrust**2)):.4f} N; fin rate RMS "
          f"{np.sqrt(np.mean(fin_rate**2)):.2f} deg/s, peak {np.abs(fin_rate).max():.2f} deg/s; "
          f"true cross-track RMS over the last 90 s {np.sqrt(np.mean(cte[last90]**2)):.4f} m")
    print(f"  final errors: along {ate[-1]:+.4f} m, cross {cte[-1]:+.4f} m; largest |cross| "
          f"over the last 10 %: {np.abs(cte[tail]).max():.4f} m")
    if "cross_track_error_meas" in result.keys():
        # What the controller saw: the true error plus the navigation noise (the errors above,
        # and the verdict, are the vehicle's).
        meas = result["cross_track_error_meas"]
        print(f"  measured (noisy) cross-track error: largest |.| over the last 10 % "
              f"{np.abs(meas[tail]).max():.4f} m, settling "
              f"{fmt(settling_time(t, meas, threshold), '.2f')} s")
    print(f"  current estimate, final:          ({est[0]:+.4f}, {est[1]:+.4f}) m/s")
    print(f"  current estimate, last 10 % mean: ({est_tail[0]:+.4f}, {est_tail[1]:+.4f}) m/s")
    print(f"  true current, mean of the run:    ({true_mean[0]:+.4f}, {true_mean[1]:+.4f}) m/s"
          f" (true at the end ({result['current_x'][-1]:+.4f}, {result['current_y'][-1]:+.4f}))")
    true_tail = np.array([result["current_x"][tail].mean(), result["current_y"][tail].mean()])
    print(f"  true current, last 10 % mean:     ({true_tail[0]:+.4f}, {true_tail[1]:+.4f}) m/s")
    diff = est - true_mean
    print(f"  final estimate - mean true current: ({diff[0]:+.4f}, {diff[1]:+.4f}) m/s, "
          f"|.| = {np.hypot(*diff):.4f} m/s")
    diff = est_tail - true_tail
    print(f"  estimate - true, both over the last 10 %: ({diff[0]:+.4f}, {diff[1]:+.4f}) m/s, "
          f"|.| = {np.hypot(*diff):.4f} m/s")
    legs = result["leg"]
    if np.ptp(legs) > 0:
        print(f"  per leg: largest |cross| [m], final |cross| [m], settled below {threshold:g} m "
              "after [s from the leg's start]")
        for leg in np.unique(legs):
            on = legs == leg
            tl, cl = t[on], cte[on]
            settled = settling_time(tl, cl, threshold)
            print(f"    leg {int(leg):2d} ({tl[0]:7.1f} - {tl[-1]:7.1f} s): "
                  f"{np.abs(cl).max():7.3f} {abs(cl[-1]):7.3f}   "
                  f"{fmt(None if settled is None else settled - tl[0], '.1f')}")
    if np.ptp(legs) > 0:
        # The crab angle of the last leg (the reference goes on along it after the last
        # waypoint): phi = atan2(-V_cross, u_d - V_along) in that leg's frame.
        pts = scenario.trajectory.points_m
        (x0, y0), (x1, y1) = pts[-2], pts[-1]
        course = math.atan2(y1 - y0, x1 - x0)
        c, s_ = math.cos(course), math.sin(course)
        along = true_mean[0] * c + true_mean[1] * s_
        cross = -true_mean[0] * s_ + true_mean[1] * c
        u_d = scenario.trajectory.speeds_m_s[-1]
        predicted = course + math.atan2(-cross, u_d - along)
        wrap = lambda a: (math.degrees(a) + 180.0) % 360.0 - 180.0  # noqa: E731
        print(f"  final heading {wrap(float(result['psi'][-1])):.3f} deg; the last leg's "
              f"crab-angle heading {wrap(predicted):.3f} deg (the verdict predicts "
              f"{summary['predicted_heading_deg']:.3f} deg, the last leg's)")
    verdict = summary.get("convergence") or {}
    print(f"  verdict: {'converged' if result.converged else 'not converged'}"
          + ("" if result.converged else
             f" (failed: {verdict.get('failed')}; worst |e| "
             f"{verdict.get('worst_position_error_m', float('nan')):.3f} m, worst heading error "
             f"{math.degrees(verdict.get('worst_heading_error_rad', float('nan'))):.2f} deg, "
             f"worst |r| {math.degrees(verdict.get('worst_yaw_rate_rad_s', float('nan'))):.3f}"
             f" deg/s over the last 10 %)"))
    print()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", default=list(DEFAULT),
                    help="shipped scenario names (default: %(default)s)")
    ap.add_argument("--threshold", type=float, default=0.5,
                    help="cross-track error [m] that settling means staying below (0.5)")
    ap.add_argument("--noise", type=float, nargs=4, metavar=("POS_M", "HEAD_DEG", "SPEED_M_S", "RATE_DEG_S"),
                    help="replace the scenarios' [noise] sigmas (e.g. raw fixes: 0.5 0.5 0.02 0.2)")
    ap.add_argument("--navigation", choices=("none", "kalman"),
                    help="replace the scenarios' [navigation] filter")
    ap.add_argument("--without", action="append", choices=tuple(PARTS), default=[],
                    help="take a part of the world out (repeatable): filter ([navigation]), "
                         "rates (the [actuators] rate limits and lags), shaping (the "
                         "[controller] keys for getting under way)")
    args = ap.parse_args(argv)
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"# benches/missions.py, {now}, handpos {handpos.__version__}")
    print(f"# machine: {machine_info()}")
    print()
    for name in args.scenarios:
        report(name, args.threshold, args.noise, args.navigation, args.without)
    return 0


if __name__ == "__main__":
    sys.exit(main())
