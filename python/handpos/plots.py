"""Figures of a run, drawn with matplotlib's Agg canvas (no display, no pyplot state).

* ``path.png``   - paths of the hand position h and of the pivot point, the reference line and
  the hull outline at intervals, equal aspect; NED with east (y) horizontal and north (x) up;
* ``states.png`` - heading with the predicted crab angle, yaw rate, surge and sway velocities
  relative to the water (the paper's Fig. 3);
* ``errors.png`` - along/cross-track errors and the current estimate against the true current
  (Fig. 4); in path following (eq. 34) the along-track position is free, so only the
  cross-track error is drawn, and the estimate is that of the current across the line, the
  only part path following estimates;
* ``inputs.png`` - model inputs tau_u, tau_r of eq. (3d, 3f) and the physical inputs thrust and
  rudder (Fig. 5); with actuator limits, the limits, the commands beside the applied inputs
  and the time at a limit shaded.

A run that followed waypoints has them (and its legs) on ``path.png``.

Each ``*_figure`` function takes a recorded run (:class:`RecordedRun`: a
:class:`~handpos.result.Result`, which this module does not import: it draws, the Result
writes itself with it) and returns a Figure;
:func:`write_figures` saves all four atomically. A line never gets more than about
:data:`MAX_POINTS` points: longer series are thinned by :func:`envelope_indices`, which keeps
the smallest and largest sample of every bin, so that no spike is lost.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from handpos._atomic import atomic_write_bytes

__all__ = [
    "FIGURES",
    "MAX_POINTS",
    "decimate",
    "envelope_indices",
    "errors_figure",
    "figure_png",
    "hull_outline",
    "inputs_figure",
    "path_figure",
    "saturation_intervals",
    "states_figure",
    "write_figures",
]

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.intp]


class RecordedRun(Protocol):
    """What the figures read of a run: its recorded columns by key and its summary (the
    content of ``summary.json``), as :class:`handpos.Result` has them."""

    def __getitem__(self, key: str) -> FloatArray: ...

    def __contains__(self, key: object) -> bool: ...

    def __len__(self) -> int: ...

    @property
    def summary(self) -> dict[str, Any]: ...


Result = RecordedRun
"""The annotation of the drawing functions: a recorded run (:class:`RecordedRun`), of which
:class:`handpos.Result` is one."""

DPI = 150
OUTLINES = 12  # hull outlines drawn along the path
HULL_FRACTION = 0.04  # hull length drawn, as a fraction of the larger side of the plot
TRANSIENT_S = 10.0  # inputs.png shows at most this much of the start separately
MAX_SPANS = 200
"""Shaded intervals of saturation per axes, at most: closer ones are merged."""
MAX_POINTS = 4000
"""Points per plotted line, at most (about): twice the pixel columns of the widest axes at DPI
(12 in at 150 dpi is 1800 px), as a min/max pair per column."""

# Torpedo-like hull in body axes (x forward, y starboard), length 1, centred on the origin.
_HULL_X = np.array([0.50, 0.44, 0.30, -0.38, -0.50, -0.50, -0.38, 0.30, 0.44])
_HULL_Y = np.array([0.00, 0.06, 0.09, 0.09, 0.05, -0.05, -0.09, -0.09, -0.06])


def _new_figure(width_in: float, height_in: float) -> Figure:
    figure = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _finish(ax: Axes, xlabel: str | None, ylabel: str, legend: bool = True) -> None:
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    if legend:
        ax.legend(loc="upper right", fontsize="small")


def _float_or_nan(value: object) -> float:
    return float(value) if isinstance(value, (int, float)) else math.nan


def envelope_indices(*series: npt.ArrayLike, max_points: int = MAX_POINTS) -> IndexArray:
    """Indices, increasing, of the samples to draw of one or more series of equal length (the
    coordinates of one line) so that a line has about ``max_points`` points at most.

    A series no longer than ``max_points`` is kept whole. A longer one is cut into equal bins
    of consecutive samples, and each bin keeps, for every series, its smallest and its largest
    value (a min/max envelope: a spike one sample wide survives, which plain striding would
    drop) and its first NaN (so that a gap stays a gap); the first and the last sample are
    always kept. The global minimum and maximum of every series are among the kept samples.
    """
    arrays = [np.asarray(values, dtype=np.float64) for values in series]
    n = len(arrays[0])
    if any(len(a) != n for a in arrays):
        raise ValueError(f"series of different lengths: {[len(a) for a in arrays]}")
    if n <= max_points:
        return np.arange(n)
    bins = max(1, max_points // (2 * len(arrays)))
    size = -(-n // bins)  # samples per bin, rounded up
    bins = -(-n // size)
    pad = bins * size - n
    start = np.arange(bins) * size
    picks = [np.array([0, n - 1])]
    for values in arrays:
        block = np.concatenate([values, np.full(pad, np.nan)]).reshape(bins, size)
        nan = np.isnan(block)
        picks.append(start + np.where(nan, np.inf, block).argmin(axis=1))
        picks.append(start + np.where(nan, -np.inf, block).argmax(axis=1))
        if pad:
            nan[-1, size - pad:] = False  # the padding is no gap
        gaps = nan.any(axis=1)
        picks.append((start + nan.argmax(axis=1))[gaps])
    kept = np.unique(np.concatenate(picks))
    return kept[kept < n]


def decimate(
    t: npt.ArrayLike, values: npt.ArrayLike, max_points: int = MAX_POINTS
) -> tuple[FloatArray, FloatArray]:
    """``(t, values)`` thinned for plotting by :func:`envelope_indices` on ``values``."""
    t_array, v_array = np.asarray(t, dtype=np.float64), np.asarray(values, dtype=np.float64)
    keep = envelope_indices(v_array, max_points=max_points)
    return t_array[keep], v_array[keep]


def _plot(ax: Axes, t: npt.ArrayLike, values: npt.ArrayLike, **style: object) -> None:
    """``ax.plot(t, values)`` of at most about MAX_POINTS points."""
    ax.plot(*decimate(t, values), **style)  # type: ignore[arg-type]


def _steady_state(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The predicted steady state of the run's condition report (``summary["report"]``), or
    an empty dict for a summary without one."""
    report = summary.get("report")
    steady = report.get("steady_state") if isinstance(report, Mapping) else None
    return dict(steady) if isinstance(steady, Mapping) else {}


def _course_rad(summary: dict[str, object]) -> float:
    """The line's course: the predicted heading minus the crab angle relative to the line."""
    steady = _steady_state(summary)
    if not steady:
        return math.nan
    return _float_or_nan(steady.get("heading_rad")) - _float_or_nan(steady.get("crab_angle_rad"))


def hull_outline(
    north_m: float, east_m: float, heading_rad: float, length_m: float
) -> tuple[FloatArray, FloatArray]:
    """Closed hull polygon ``(east, north)`` for a vessel at a NED position and heading.

    Body to NED is the rotation R(psi) of eq. (1a): north = x cos(psi) - y sin(psi),
    east = x sin(psi) + y cos(psi)."""
    bx = np.append(_HULL_X, _HULL_X[0]) * length_m
    by = np.append(_HULL_Y, _HULL_Y[0]) * length_m
    cos_psi, sin_psi = math.cos(heading_rad), math.sin(heading_rad)
    north = north_m + bx * cos_psi - by * sin_psi
    east = east_m + bx * sin_psi + by * cos_psi
    return east, north


def _draw_waypoints(ax: Axes, summary: Mapping[str, Any]) -> None:
    """The waypoints of ``summary["waypoints_m"]`` (markers) and the legs between them."""
    points = summary.get("waypoints_m")
    if not isinstance(points, list) or not points:
        return
    north = np.array([_float_or_nan(p[0]) for p in points])
    east = np.array([_float_or_nan(p[1]) for p in points])
    ax.plot(east, north, color="tab:green", linewidth=0.8, zorder=1, label="legs")
    ax.plot(east, north, linestyle="none", marker="D", markersize=6, color="tab:green",
            markeredgecolor="black", zorder=4, label="waypoints")
    for i, (e, nn) in enumerate(zip(east, north)):
        ax.annotate(f"WP{i}", (e, nn), textcoords="offset points", xytext=(5, 5),
                    fontsize="small", color="tab:green")


#: Points per full turn where a circle or an arc is drawn from its equation.
CURVE_POINTS_PER_TURN = 360


def curve_points(path: Mapping[str, Any]) -> tuple[FloatArray, FloatArray] | None:
    """``(north, east)`` of a circle, an arc or a segment drawn from its own equation (the
    point at position angle ``theta`` about the centre is ``c + R (cos theta, sin theta)``,
    ``theta`` from north clockwise; clockwise ``theta`` grows from ``start_angle_rad``, else it
    falls: the core's path.rs), or None for a path given by points (rounded, spline), which
    the recorded reference draws."""
    kind = path.get("kind")
    if kind == "segment":
        (x0, y0), (x1, y1) = path["start_m"], path["end_m"]
        return np.array([x0, x1], dtype=np.float64), np.array([y0, y1], dtype=np.float64)
    if kind not in ("circle", "arc"):
        return None
    sweep = math.tau if kind == "circle" else abs(float(path["sweep_rad"]))
    count = max(int(math.ceil(CURVE_POINTS_PER_TURN * sweep / math.tau)), 2) + 1
    sign = 1.0 if path.get("clockwise") else -1.0
    theta = float(path.get("start_angle_rad", 0.0)) + sign * np.linspace(0.0, sweep, count)
    (cx, cy), radius = path["centre_m"], float(path["radius_m"])
    return cx + radius * np.cos(theta), cy + radius * np.sin(theta)


def _draw_curve(ax: Axes, summary: Mapping[str, Any]) -> bool:
    """The curved path of ``summary["path"]``: a circle, arc or segment from its equation,
    with the centre of a circle or arc marked; the points of a rounded path or a spline as
    markers (the recorded reference draws the curve through them). False without a path."""
    path = summary.get("path")
    if not isinstance(path, Mapping):
        return False
    drawn = curve_points(path)
    kind = path.get("kind")
    if drawn is not None:
        north, east = drawn
        label = (f"{kind} (R = {float(path['radius_m']):.4g} m)" if kind != "segment"
                 else "segment")
        ax.plot(east, north, color="tab:green", linewidth=0.8, zorder=1, label=label)
        if kind != "segment":
            cx, cy = path["centre_m"]
            ax.plot([cy], [cx], linestyle="none", marker="+", markersize=9, color="tab:green",
                    label="centre")
    points = path.get("points_m")
    if isinstance(points, list) and points:
        north = np.array([_float_or_nan(p[0]) for p in points])
        east = np.array([_float_or_nan(p[1]) for p in points])
        if kind == "rounded":  # the legs whose corners the arcs round
            ax.plot(east, north, color="tab:green", linewidth=0.6, linestyle=":", zorder=1,
                    label=f"legs (corners rounded, R = {float(path['turn_radius_m']):.4g} m)")
        ax.plot(east, north, linestyle="none", marker="D", markersize=6, color="tab:green",
                markeredgecolor="black", zorder=4,
                label="waypoints" if kind == "rounded" else "spline points")
    return True


def _draw_path(ax: Axes, result: Result, stop: int, title: str) -> None:
    """Paths up to sample ``stop`` (exclusive) on east/north axes with hull outlines."""
    _draw_waypoints(ax, result.summary)
    curved = _draw_curve(ax, result.summary)
    x, y, psi = result["x"][:stop], result["y"][:stop], result["psi"][:stop]
    hx, hy = result["hx"][:stop], result["hy"][:stop]
    ref_x, ref_y = result["ref_x"][:stop], result["ref_y"][:stop]
    keep = envelope_indices(ref_x, ref_y)
    ax.plot(ref_y[keep], ref_x[keep], color="0.45", linestyle="--", linewidth=1.2,
            label="reference path" if curved else "reference line")
    ilos = result.summary.get("mode") == "ilos"
    if ilos:  # ILOS steers the pivot point itself (h = p, l = 0): one path
        keep = envelope_indices(x, y)
        ax.plot(y[keep], x[keep], color="tab:red", linewidth=1.6, zorder=3,
                label="pivot point $(x, y)$ (ILOS steers it)")
    else:
        keep = envelope_indices(hx, hy)
        ax.plot(hy[keep], hx[keep], color="tab:blue", linewidth=2.4, alpha=0.8, zorder=2,
                label="hand position $\\mathbf{h}$")
        # The pivot point is l behind h: at the scale of the run the two paths coincide, so
        # the pivot's is drawn thin and dashed on top of h's, and the legend says how close.
        distance = np.hypot(hx - x, hy - y)
        distance = distance[np.isfinite(distance)]
        within = (f", within {float(distance.max()):.3g} m of $\\mathbf{{h}}$"
                  if distance.size else "")
        keep = envelope_indices(x, y)
        ax.plot(y[keep], x[keep], color="tab:red", linestyle=(0, (4, 2)), linewidth=0.9,
                zorder=3, label=f"pivot point $(x, y)${within}")
    if stop > 0:
        if ilos:
            ax.plot(y[:1], x[:1], "o", color="tab:red", label="start of the pivot point")
        else:
            ax.plot(hy[:1], hx[:1], "o", color="tab:blue", label="start of $\\mathbf{h}$")
        finite = np.isfinite(x) & np.isfinite(y)
        extent = 1.0
        if finite.any():
            extent = max(float(np.ptp(x[finite])), float(np.ptp(y[finite])), 1.0)
        length_m = HULL_FRACTION * extent
        indices = np.unique(np.linspace(0, stop - 1, OUTLINES).round().astype(int))
        labelled = False
        for i in indices:
            if not (math.isfinite(x[i]) and math.isfinite(y[i]) and math.isfinite(psi[i])):
                continue
            east, north = hull_outline(float(x[i]), float(y[i]), float(psi[i]), length_m)
            ax.fill(east, north, facecolor="tab:gray", edgecolor="black", linewidth=0.6,
                    alpha=0.6, label=None if labelled else "vessel outline (enlarged)")
            labelled = True
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    _finish(ax, "east y [m]", "north x [m]")


def path_figure(result: Result) -> Figure:
    """Paths in the horizontal plane, NED drawn with east (y) to the right and north (x) up,
    equal aspect: the whole run, and its first quarter (the approach) enlarged."""
    n = len(result)
    t = result["t"]
    approach = max(n // 4, min(n, 2))
    figure = _new_figure(12.0, 6.5)
    full_ax, approach_ax = figure.subplots(1, 2)
    _draw_path(full_ax, result, n, "whole run")
    end_s = f"{float(t[approach - 1]):.4g} s" if n else "start"
    _draw_path(approach_ax, result, approach, f"approach: t = 0 to {end_s}")
    figure.suptitle(f"{result.summary.get('name', '')}: path in the horizontal plane "
                    "(NED: north up, east right)")
    return figure


def states_figure(result: Result) -> Figure:
    """Heading, yaw rate and relative velocities versus time (the paper's Fig. 3)."""
    t = result["t"]
    summary = result.summary
    # The predicted heading on the branch of the (unwrapped) recorded psi.
    predicted_rad = math.radians(_float_or_nan(summary.get("predicted_heading_deg")))
    psi_end = float(result["psi"][-1]) if len(result) else 0.0
    heading_deg = math.degrees(psi_end + math.remainder(predicted_rad - psi_end, math.tau))
    crab_deg = _float_or_nan(summary.get("crab_angle_deg"))
    steady = _steady_state(summary)
    u_ss = _float_or_nan(steady.get("relative_speed_m_s"))
    figure = _new_figure(8.0, 9.0)
    axes = figure.subplots(4, 1, sharex=True)
    _plot(axes[0], t, np.degrees(result["psi"]), label="heading $\\psi$")
    # The label gives the value the line is drawn at (the crab angle is relative to the line).
    axes[0].axhline(heading_deg, color="black", linestyle="--", linewidth=1.0,
                    label=f"predicted heading (course + crab angle {crab_deg:.3f} deg) "
                          f"= {heading_deg:.3f} deg")
    _finish(axes[0], None, "$\\psi$ [deg]")
    _plot(axes[1], t, np.degrees(result["r"]), label="yaw rate $r$")
    axes[1].axhline(0.0, color="black", linestyle="--", linewidth=1.0, label="steady state 0")
    _finish(axes[1], None, "$r$ [deg/s]")
    _plot(axes[2], t, result["u_r"], label="relative surge $u_r$")
    axes[2].axhline(u_ss, color="black", linestyle="--", linewidth=1.0,
                    label=f"predicted $U_d$ = {u_ss:.4f} m/s")
    _finish(axes[2], None, "$u_r$ [m/s]")
    _plot(axes[3], t, result["v_r"], label="relative sway $v_r$")
    axes[3].axhline(0.0, color="black", linestyle="--", linewidth=1.0, label="steady state 0")
    _finish(axes[3], "time t [s]", "$v_r$ [m/s]")
    figure.suptitle(f"{summary.get('name', '')}: heading and velocities relative to the water")
    return figure


def _true_current(result: Result) -> tuple[Any, Any]:
    """The true current's NED components: the recorded ``current_x``, ``current_y`` per sample
    when they vary (a drifting current), else the summary's ``true_current`` as numbers."""
    if "current_x" in result and "current_y" in result:
        vx, vy = result["current_x"], result["current_y"]
        if len(vx) and (np.ptp(vx) > 0 or np.ptp(vy) > 0):
            return vx, vy
    true_current = result.summary.get("true_current") or [None, None]
    return _float_or_nan(true_current[0]), _float_or_nan(true_current[1])


def errors_figure(result: Result) -> Figure:
    """Tracking errors of h in the line frame and the current estimate (the paper's Fig. 4).

    Tracking: the along- and cross-track errors, and the NED current estimate against the true
    current. Path following (eq. 34) leaves the along-track position free (h runs at u_d
    relative to the water, not behind a reference point), so only the cross-track error is an
    error; and it estimates only the current across the line, ``current_cross_est`` =
    ``k_Iy int e_y dt / k_vy`` (to starboard of the line), drawn against the true current's
    part across the line, ``-V_x sin(course) + V_y cos(course)``."""
    t = result["t"]
    summary = result.summary
    ilos = summary.get("mode") == "ilos"
    path_following = summary.get("mode") in ("path_following", "ilos")
    point = "the pivot point" if ilos else "$\\mathbf{h}$"
    figure = _new_figure(8.0, 6.5)
    axes = figure.subplots(2, 1, sharex=True)
    if not path_following:
        _plot(axes[0], t, result["along_track_error"], label="along-track error")
    _plot(axes[0], t, result["cross_track_error"], color="tab:orange", label="cross-track error")
    axes[0].axhline(0.0, color="black", linewidth=0.8)
    _finish(axes[0], None, f"error of {point} [m]")
    if path_following:
        axes[0].set_title("cross-track error of the pivot point (ILOS path following: the "
                          "position along the line is free)" if ilos else
                          "cross-track error of $\\mathbf{h}$ (path following: the position "
                          "along the line is free, eq. 34)")
        course = _course_rad(summary)
        true_x, true_y = _true_current(result)
        true_cross = -true_x * math.sin(course) + true_y * math.cos(course)
        if "current_cross_est" in result:
            _plot(axes[1], t, result["current_cross_est"], color="tab:orange",
                  label="estimate $\\hat V_{cross}$")
        else:  # a Result with the CSV columns only: the estimate was not recorded
            axes[1].text(0.5, 0.5, "estimate across the line not recorded",
                         transform=axes[1].transAxes, ha="center", va="center")
        if np.ndim(true_cross) == 0:
            axes[1].axhline(float(true_cross), color="tab:orange", linestyle="--",
                            linewidth=1.0, label=f"true $V_{{cross}}$ = {true_cross:.4g} m/s")
        else:  # the true current as it drifted
            _plot(axes[1], t, true_cross, color="tab:orange", linestyle="--", linewidth=1.0,
                  label="true $V_{cross}$")
        _finish(axes[1], "time t [s]", "current across the line [m/s]")
        axes[1].set_title(
            "learnt by ILOS, $u_d \\sin(\\arctan(\\sigma y_{int} / \\Delta))$, versus the "
            "true one (across the line)" if ilos else
            "current across the line (to starboard) $k_{Iy} \\int e_y\\,dt / "
            "k_{vy}$ versus the true one")
    else:
        axes[0].set_title("hand position minus reference, line frame")
        for column, value, color, axis in (
            ("current_x_est", _true_current(result)[0], "tab:blue", "x"),
            ("current_y_est", _true_current(result)[1], "tab:orange", "y"),
        ):
            _plot(axes[1], t, result[column], color=color, label=f"estimate $\\hat V_{axis}$")
            if np.ndim(value) == 0:
                axes[1].axhline(float(value), color=color, linestyle="--", linewidth=1.0,
                                label=f"true $V_{axis}$")
            else:  # the true current as it drifted
                _plot(axes[1], t, value, color=color, linestyle="--", linewidth=1.0,
                      label=f"true $V_{axis}$")
        _finish(axes[1], "time t [s]", "current (NED) [m/s]")
        axes[1].set_title("current estimate $k_I \\int e\\,dt / k_v$ versus the true current")
    figure.suptitle(f"{summary.get('name', '')}: tracking errors and current estimate")
    return figure


def _transient_end(t: FloatArray) -> int:
    """Index splitting the run into the first min(10 s, 5 % of the run) and the rest."""
    if len(t) < 4 or not math.isfinite(float(t[-1] - t[0])):
        return len(t)
    window_s = min(TRANSIENT_S, 0.05 * float(t[-1] - t[0]))
    return max(2, min(int(np.searchsorted(t, t[0] + window_s, side="right")), len(t) - 1))


def saturation_intervals(
    t: npt.ArrayLike, saturated: npt.ArrayLike, max_spans: int = MAX_SPANS
) -> list[tuple[float, float]]:
    """The runs of consecutive ``saturated`` samples as intervals ``(start, end)`` of ``t``,
    increasing: a run spans from its first sample to the sample after its last (to its last
    sample at the end of the run). Intervals closer than 0.2 % of the run are merged, and then
    the closest ones until at most ``max_spans`` are left (so a chattering input is one
    shaded stretch, not thousands of slivers)."""
    times = np.asarray(t, dtype=np.float64)
    flags = np.asarray(saturated, dtype=bool)
    n = len(times)
    if n == 0 or not flags.any():
        return []
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    first = np.flatnonzero(edges == 1)
    after = np.flatnonzero(edges == -1)  # index after the run's last sample
    starts = times[first]
    ends = times[np.minimum(after, n - 1)]
    gaps = starts[1:] - ends[:-1]
    separators = np.flatnonzero(gaps >= 0.002 * float(times[-1] - times[0]))
    if len(separators) >= max_spans:  # keep the max_spans - 1 widest gaps
        widest = np.argsort(gaps[separators], kind="stable")[::-1][:max_spans - 1]
        separators = np.sort(separators[widest])
    keep = separators
    span_starts = np.concatenate([[starts[0]], starts[keep + 1]])
    span_ends = np.concatenate([ends[keep], [ends[-1]]])
    return [(float(a), float(b)) for a, b in zip(span_starts, span_ends)]


def _differs(applied: FloatArray, commanded: FloatArray) -> bool:
    return not np.array_equal(applied, commanded, equal_nan=True)


def inputs_figure(result: Result) -> Figure:
    """Model inputs tau (eq. 3d, 3f) and physical inputs f = [thrust, rudder] (Fig. 5).

    Left column: the initial transient (its peaks dwarf the rest); right column: the rest of
    the run with the predicted steady state. With actuator limits (``summary["actuators"]``)
    the thrust and rudder panels draw them, the commands (thin, dashed) where they differ
    from the inputs applied, and shade the time that input was at a limit (the tau panels:
    the time any input was)."""
    t = result["t"]
    summary = result.summary
    actuators = summary.get("actuators")
    limits = actuators if isinstance(actuators, Mapping) else {}
    sat: dict[str, Any] = {}
    if "thrust_sat" in result and "rudder_sat" in result:
        sat["thrust"] = result["thrust_sat"] != 0
        sat["rudder"] = result["rudder_sat"] != 0
        sat["tau_u"] = sat["tau_r"] = sat["thrust"] | sat["rudder"]
    steady = _steady_state(summary)
    split = _transient_end(t)
    figure = _new_figure(11.0, 10.0)
    axes = figure.subplots(4, 2, sharex="col")
    panels = (
        ("tau_u", steady.get("tau_u"), 1.0, "$\\tau_u$", "$\\tau_u$ [m/s$^2$]", None),
        ("tau_r", steady.get("tau_r"), 1.0, "$\\tau_r$", "$\\tau_r$ [rad/s$^2$]", None),
        ("thrust", steady.get("thrust_N"), 1.0, "thrust $T_u$", "$T_u$ [N]", "thrust_n"),
        ("rudder", steady.get("rudder_rad"), math.degrees(1.0), "rudder $T_r$", "$T_r$ [deg]",
         "rudder_rad"),
    )
    for row, (column, predicted, scale, label, ylabel, limit_key) in enumerate(panels):
        values = result[column] * scale
        level = _float_or_nan(predicted) * scale
        commanded = None
        if limit_key is not None and f"{column}_cmd" in result:
            commanded = result[f"{column}_cmd"] * scale
            if not _differs(values, commanded):
                commanded = None
        limit = limits.get(limit_key) if limit_key is not None else None
        for col, part in enumerate((slice(0, split), slice(max(split - 1, 0), len(t)))):
            ax = axes[row, col]
            if column in sat:
                spans = saturation_intervals(t[part], sat[column][part])
                for i, (start, end) in enumerate(spans):
                    ax.axvspan(start, end, color="tab:red", alpha=0.15, linewidth=0,
                               label=None if i else "at a limit" if limit_key else
                               "an input at a limit")
            if commanded is not None:
                _plot(ax, t[part], commanded[part], color="tab:gray", linestyle="--",
                      linewidth=0.8, label="commanded (may leave the axes)")
            _plot(ax, t[part], values[part], label=label + (" applied" if commanded is not None
                                                            else ""))
            ax.axhline(level, color="black", linestyle="--", linewidth=1.0,
                       label="predicted steady state")
            if isinstance(limit, list) and len(limit) == 2:
                low, high = (_float_or_nan(b) * scale for b in limit)
                for i, bound in enumerate((low, high)):
                    ax.axhline(bound, color="tab:red", linewidth=1.0,
                               linestyle="-.", label=None if i else "actuator limits")
                # The applied input stays within the limits: scale to them, so that a
                # command far outside (hundreds of N in the approach) does not flatten it.
                if math.isfinite(low) and math.isfinite(high):
                    margin = 0.15 * (high - low)
                    ax.set_ylim(low - margin, high + margin)
            _finish(ax, "time t [s]" if row == len(panels) - 1 else None, ylabel)
    if len(t):
        axes[0, 0].set_title(f"initial transient, t = 0 to {float(t[split - 1]):.3g} s")
        axes[0, 1].set_title(f"rest of the run, from t = {float(t[max(split - 1, 0)]):.3g} s")
    figure.suptitle(f"{summary.get('name', '')}: control inputs $\\tau = [\\tau_u, \\tau_r]$ "
                    "(eq. 3) and $\\mathbf{f} = [T_u, T_r]$")
    return figure


FIGURES: dict[str, Callable[[Result], Figure]] = {
    "path.png": path_figure,
    "states.png": states_figure,
    "errors.png": errors_figure,
    "inputs.png": inputs_figure,
}


def figure_png(figure: Figure, dpi: int = DPI) -> bytes:
    """Render a figure to PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


_Subject = TypeVar("_Subject")

def write_drawn(
    figures: Mapping[str, Callable[[_Subject], Figure]],
    subject: _Subject,
    out_dir: str | os.PathLike[str],
    dpi: int = DPI,
) -> list[Path]:
    """Draw each of ``figures`` (file name -> drawing function) for ``subject`` and write it
    atomically into ``out_dir``, in order; the paths written. (A run's figures, the
    comparison's and the sweep's all go this way.)"""
    folder = Path(out_dir)
    written = []
    for filename, draw in figures.items():
        target = folder / filename
        atomic_write_bytes(target, figure_png(draw(subject), dpi=dpi))
        written.append(target)
    return written


def write_figures(
    result: Result, out_dir: str | os.PathLike[str], dpi: int = DPI
) -> list[Path]:
    """Draw every figure of :data:`FIGURES` and write it atomically into ``out_dir``."""
    return write_drawn(FIGURES, result, out_dir, dpi)
