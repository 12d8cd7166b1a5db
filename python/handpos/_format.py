"""Text for people: numbers without rounding noise, aligned tables, and the table a run
prints (``handpos run``, :meth:`handpos.Result.table`). Pure Python, no native calls."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["MAX_DIGITS", "float_text", "number", "run_table", "table", "tidy", "time_text",
           "verdict_line"]

MAX_DIGITS = 12
"""Significant digits kept of a float printed in full: enough for any value a user typed or a
step count times dt, and 4 fewer than a float's 16-17, which only carry rounding noise."""
_RELATIVE_NOISE = 1e-12  # two floats this close (relative) print the same


def float_text(value: float) -> str:
    """``value`` with the fewest significant digits (at most MAX_DIGITS) that stay within 1e-12
    of it, relative: ``1.2000000000000002`` prints as ``1.2``, ``1.0000001`` stays as it is,
    ``600.0`` prints as ``600`` and ``50000.01`` as it is (``:.6g`` would print ``50000``)."""
    if not math.isfinite(value) or value == 0.0:
        return repr(value)
    digits = next((d for d in range(1, MAX_DIGITS)
                   if abs(float(format(value, f".{d}g")) - value) <= _RELATIVE_NOISE * abs(value)),
                  MAX_DIGITS)
    text = repr(float(format(value, f".{digits}g")))  # positional from 1e-4 to 1e16
    return text[:-2] if text.endswith(".0") else text


_LONG_FLOAT = re.compile(r"(?<![\w.])-?\d+\.\d+(?:[eE][+-]?\d+)?(?![\w.])")


def tidy(message: str) -> str:
    """``message`` with every float written with more than MAX_DIGITS significant digits (the
    native core prints ``{:?}``, e.g. ``t = 0.30000000000000004 s``) shortened by
    :func:`float_text`; shorter numbers, as a user typed them, are left alone."""

    def shorten(match: re.Match[str]) -> str:
        text = match.group(0)
        mantissa = re.split(r"[eE]", text)[0].lstrip("-").replace(".", "").lstrip("0")
        return float_text(float(text)) if len(mantissa) > MAX_DIGITS else text

    return _LONG_FLOAT.sub(shorten, message)


def number(value: Any, spec: str = ".6g") -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return format(value, spec)
    return "n/a"


def time_text(value: Any) -> str:
    """A time (or a step) in seconds for printing, by :func:`float_text`; ``n/a`` if not finite."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float_text(float(value))
    return "n/a"


def table(rows: Sequence[Sequence[str]], right: Sequence[bool]) -> list[str]:
    """Align ``rows`` (the first is the header) in columns; ``right`` per column."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = []
    for row in rows:
        cells = [
            cell.rjust(width) if align else cell.ljust(width)
            for cell, width, align in zip(row, widths, right)
        ]
        lines.append("  ".join(cells).rstrip())
    return lines


def verdict_line(summary: Mapping[str, Any]) -> str:
    """One line: the verdict of the convergence criterion and what it rests on."""
    verdict = summary.get("convergence")
    if not isinstance(verdict, Mapping):
        return "verdict: none"
    crit = verdict["criterion"]
    # In a drifting current each sample is judged against the steady heading of its own current.
    prediction = "prediction for each sample's current" if summary.get("true_current_varied") else "prediction"
    # On a curved path each sample is judged against the quasi-steady state at its point.
    on_path = summary.get("path") is not None
    if on_path:
        prediction = "quasi-steady state at each sample's point of the path"
    rate = "|r - r_qs|" if on_path else "|r|"
    tolerances = (f"|e| <= {number(crit['position_tolerance_m'], 'g')} m, heading within "
                  f"{number(math.degrees(crit['heading_tolerance_rad']), 'g')} deg of the "
                  f"{prediction}, {rate} <= {number(math.degrees(crit['yaw_rate_tolerance_rad_s']), 'g')} deg/s")
    window = f"over the last {number(float(summary['duration']) - float(verdict['window_start_s']), 'g')} s"
    if summary.get("converged"):
        return f"verdict: converged ({tolerances} {window})"
    failed = verdict.get("failed")
    worst = {
        "position": f"worst |e| {number(verdict['worst_position_error_m'], '.3g')} m",
        "heading": f"worst heading error {number(math.degrees(verdict['worst_heading_error_rad']), '.3g')} deg",
        "yaw_rate": f"worst {rate} {number(math.degrees(verdict['worst_yaw_rate_rad_s']), '.3g')} deg/s",
        "no_samples_in_window": "the run ended before the window",
        "non_finite": "a value became non-finite",
    }.get(str(failed), str(failed))
    return f"verdict: NOT converged: {worst} (needs {tolerances} {window})"


def _cross_current(summary: Mapping[str, Any]) -> float:
    """The true current's part across the line (to starboard), the line's course being the
    predicted heading minus the crab angle; NaN where the summary does not tell."""
    try:
        report = summary["report"]["steady_state"]
        course = float(report["heading_rad"]) - float(report["crab_angle_rad"])
        vx, vy = (float(v) for v in summary["true_current"])
    except (KeyError, TypeError, ValueError):
        return math.nan
    return -vx * math.sin(course) + vy * math.cos(course)


def leg_name(leg: int, legs: int | None) -> str:
    """``"leg 3 (the last)"``, ``"leg 0 of 4"``: a leg of a waypoint path, by its index."""
    if legs is not None and leg == legs - 1:
        return f"leg {leg} (the last)"
    return f"leg {leg}" + ("" if legs is None else f" of {legs}")


def _leg_text(summary: Mapping[str, Any]) -> str:
    """`` of leg 3 (the last)`` when the summary's prediction is of one leg of a path."""
    leg = summary.get("predicted_leg")
    if leg is None:
        return ""
    points = summary.get("waypoints_m")
    return " of " + leg_name(int(leg), len(points) - 1 if points else None)


def path_text(path: Mapping[str, Any]) -> str:
    """A curved path dict (``summary["path"]``, ``World.path["path"]``) in words: ``"circle
    of radius 30 m about (0, 0) m, counter-clockwise"``, ``"12 waypoints, corners rounded
    with radius 10 m"``, ``"centripetal Catmull-Rom spline through 4 points"``."""
    kind = path.get("kind")
    points = path.get("points_m") or []

    def at(p: Sequence[float]) -> str:
        return f"({number(p[0])}, {number(p[1])}) m"

    turn = "clockwise" if path.get("clockwise") else "counter-clockwise"
    if kind == "circle":
        return f"circle of radius {number(path['radius_m'])} m about {at(path['centre_m'])}, {turn}"
    if kind == "arc":
        return (f"arc of radius {number(path['radius_m'])} m about {at(path['centre_m'])}, "
                f"{number(math.degrees(abs(float(path['sweep_rad']))))} deg {turn}")
    if kind == "rounded":
        return (f"{len(points)} waypoints, corners rounded with radius "
                f"{number(path['turn_radius_m'])} m")
    if kind == "spline":
        return f"{path.get('catmull_rom', 'centripetal')} Catmull-Rom spline through {len(points)} points"
    if kind == "segment":
        return f"segment {at(path['start_m'])} -> {at(path['end_m'])}"
    return str(kind)


def run_table(summary: Mapping[str, Any]) -> list[str]:
    """The lines ``handpos run`` prints for a run with this summary (summary.json's content):
    what it was, the predicted steady state next to the reached one, and the verdict."""
    estimate = summary["current_estimate"]
    true_current = summary["true_current"]
    tracking = summary.get("mode") == "tracking"
    ilos = summary.get("mode") == "ilos"
    lines = [
        f"{summary.get('name', '')}: {summary['steps']} steps of {time_text(summary['dt'])} s "
        f"(t = {time_text(summary['final_time_s'])} s), sampling {summary['sampling']}, "
        f"{summary.get('mode', '')}"
    ]
    path = summary.get("path")
    if isinstance(path, Mapping):
        lines.append(f"reference: {path_text(path)}")
    rows = [
        ["", "predicted", "reached"],
        [f"heading{_leg_text(summary)} (course + crab angle {number(summary['crab_angle_deg'])}) "
         "[deg]", number(summary["predicted_heading_deg"]), number(summary["final_heading_deg"])],
        *([["current across the line [m/s]", number(_cross_current(summary)),
            number(summary.get("cross_current_estimate_m_s"))]] if ilos else [
            ["current V_x [m/s]", number(true_current[0]), number(estimate[0])],
            ["current V_y [m/s]", number(true_current[1]), number(estimate[1])]]),
        # Path following (eq. 34) leaves the along-track position free.
        ["along-track error [m]", "0" if tracking else "free",
         number(summary["final_along_track_error_m"])],
        ["cross-track error [m]", "0", number(summary["final_cross_track_error_m"])],
    ]
    # Mission rows: only when they say something (limits given; a settling time recorded).
    if summary.get("actuators") is not None:
        rows.append(["time at an actuator limit [s]", "", number(summary.get("saturated_time_s"))])
    if summary.get("schedule_delay_s"):  # a reference that waited (wait_distance)
        rows.append(["behind schedule (the reference waited) [s]", "0",
                     number(summary["schedule_delay_s"])])
    if "settling_time_s" in summary:
        # None: the errors did not stay below 0.5 m for the verdict's window before the end.
        settling = summary.get("settling_time_s")
        rows.append(["settling time (errors < 0.5 m) [s]", "",
                     "never" if settling is None else number(settling)])
    lines.extend("  " + line for line in table(rows, [False, True, True]))
    if ilos:  # ILOS learns the current across the line only, in its integral state
        lines.append("  (ILOS steers the pivot point; the current across the line is what its "
                     "integral state learns)")
    elif summary.get("true_current_varied"):
        lines.append("  (predicted current = the true current at the end; it drifted over the "
                     "run, and the estimate lags it)")
    else:
        lines.append("  (predicted current = the true current, which the estimate should reach)")
    lines.append("  " + verdict_line(summary))
    return lines
