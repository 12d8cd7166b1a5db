"""``handpos compare``: which controller to fly. One scenario, three controllers.

:func:`compare` flies a scenario's vessel, plant, current (its drift and seed), actuators,
noise and reference (line or waypoints) three times, from the same pivot-point state, with

* ``tracking``: the hand-position controller of eq. (12), which follows a point moving along
  the reference on a clock;
* ``path_following``: the hand-position controller of eq. (34), which follows the path at the
  reference speed with no clock;
* ``ilos``: integral line-of-sight path following of the pivot point (Borhaug et al. 2008;
  Caharija et al. 2016; ``handpos.IlosController``).

Gains: those of the scenario's ``[compare.tracking]``, ``[compare.path_following]`` and
``[compare.ilos]`` tables; a key left out is the scenario's own ``[controller]`` value when
it is of that mode, else the paper's gains for a hand-position mode (:data:`PAPER_GAINS`: l = 1
m, kp 0.5, kv 10, ki 0.007) and the core's LAUV defaults for ILOS (Delta 4 m, sigma 0.5 m/s,
k_u 0.5 1/s, k_psi 1 1/s^2, k_r 2 1/s). A start given by ``[initial] hand_position`` is turned
into the pivot point once, with the scenario's own l (0 for an ILOS scenario), so that every
controller starts from the same state.

Every error of the table is the cross-track error of the pivot point (the vessel's own
position, the same point for every controller), computed from the recorded x, y against the
geometry of the leg each run had active (for a line, the line; on a curved path, a circle, a
spline or rounded corners, the path itself, onto which the track is projected sample by sample).
On a curved path the hand position's pivot runs inside the turn, off the path by a few
decimetres on a tight one (the pivot of a steady turn is not on h's circle): the table measures
the vessel, not the point each controller steers. The rows, one per controller
(:data:`COLUMNS`):

* ``final_cross_track_error_m``: at the end of the run (m, to starboard of the leg);
* ``settling_time_s``: the first t from which |pivot cross-track error| stays below
  :data:`SETTLING_TOLERANCE_M` to the end, for at least the verdict's window (as
  summary.json's; null if it never does);
* ``rms_cross_track_error_after_settling_m``: its RMS from the settling time on (null without);
* ``final_along_track_error_m`` / ``along_track_timing_error_s``: tracking only (null
  otherwise): the final along-track error of h relative to the reference point (m), and it
  divided by the active leg's speed (s, positive when h is behind the reference, late);
* ``final_heading_deg``, ``predicted_heading_deg`` (each controller's own prediction, from its
  ``check()`` on the leg active at the end: the crab angle of Theorem 1 for the hand-position
  modes, chi - asin(V_perp / u_d) for ILOS) and ``heading_error_deg`` their difference;
* ``effort_tau_u2``, ``effort_tau_r2``, ``effort_thrust_n_s``: the integrals over the run of
  tau_u^2 ((m/s^2)^2 s), tau_r^2 ((rad/s^2)^2 s) and |thrust| (N s) of the inputs APPLIED
  (after the actuator limits): tau = B f of the controller's model of eq. (3) applied to the
  recorded thrust and rudder; trapezoid rule over the recorded samples;
* ``saturated_time_s``: time with an input at a limit (s);
* ``max_rudder_rate_deg_s``: the largest |d rudder / dt| of the applied rudder between
  recorded samples (deg/s);
* ``converged``: each run's own verdict (``handpos run``'s criterion; ILOS and path following
  judged as path following), ``verdict_failed`` what it failed on, ``diverged``.

Files (:func:`Comparison.write`): ``comparison.csv`` and ``comparison.json`` (the rows, the
gains flown, the units), ``compare-path.png`` (the three pivot paths with the legs),
``compare-cross-track.png`` (|pivot cross-track error| on a log scale), ``compare-inputs.png``
(thrust and rudder with their limits) and ``compare.gif`` (the three vessels side by side).

``handpos.compare`` is the function (the package exports it); this module,
``handpos.comparison``, holds it and the rest (``from handpos.comparison import COLUMNS``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from handpos._atomic import atomic_write_text, remove_stale_temps
from handpos._format import number, table
from handpos.result import (SETTLING_TOLERANCE_M, Result, clean_time, settling_time,
                            to_json_safe)
from handpos.scenario import (ControllerConfig, IlosConfig, InitialConfig, Scenario,
                              WaypointsConfig, curve_of)

__all__ = ["COLUMNS", "CONTROLLERS", "Comparison", "FILES", "PAPER_GAINS",
           "SETTLING_TOLERANCE_M", "compare", "controllers", "pivot_cross_track_error"]

FloatArray = npt.NDArray[np.float64]

CONTROLLERS: tuple[str, ...] = ("tracking", "path_following", "ilos")
PAPER_GAINS = ControllerConfig(mode="tracking", hand_distance_m=1.0, kp=(0.5, 0.5),
                               kv=(10.0, 10.0), ki=(0.007, 0.007))
"""The paper's gains (Sec. VII), for a hand-position mode the scenario does not fly itself."""

COLUMNS: tuple[str, ...] = (
    "controller", "final_cross_track_error_m", "settling_time_s",
    "rms_cross_track_error_after_settling_m", "final_along_track_error_m",
    "along_track_timing_error_s", "final_heading_deg", "predicted_heading_deg",
    "heading_error_deg", "effort_tau_u2", "effort_tau_r2", "effort_thrust_n_s",
    "saturated_time_s", "max_rudder_rate_deg_s", "converged", "verdict_failed", "diverged",
)
UNITS: dict[str, str] = {
    "final_cross_track_error_m": "m, of the pivot point, to starboard of the active leg",
    "settling_time_s": f"s, |pivot cross-track error| < {SETTLING_TOLERANCE_M} m from then on, "
                       "for at least the verdict's window",
    "rms_cross_track_error_after_settling_m": "m, from the settling time on",
    "final_along_track_error_m": "m, h minus the reference point along the leg (tracking only)",
    "along_track_timing_error_s": "s, -final_along_track_error_m / leg speed: > 0 late "
                                  "(tracking only)",
    "final_heading_deg": "deg, NED", "predicted_heading_deg": "deg, the controller's own check()",
    "heading_error_deg": "deg, final minus predicted, wrapped",
    "effort_tau_u2": "(m/s^2)^2 s, integral of tau_u^2 of the applied inputs (tau = B f)",
    "effort_tau_r2": "(rad/s^2)^2 s, integral of tau_r^2 of the applied inputs (tau = B f)",
    "effort_thrust_n_s": "N s, integral of |applied thrust|",
    "saturated_time_s": "s, an input at a limit",
    "max_rudder_rate_deg_s": "deg/s, largest |d rudder/dt| of the applied rudder",
    "converged": "the run's own verdict (handpos run's criterion)",
    "verdict_failed": "what the verdict failed on: position, heading, yaw_rate, ... (null: "
                      "converged)",
    "diverged": "the run diverged",
}
FILES: tuple[str, ...] = ("comparison.csv", "comparison.json", "compare-path.png",
                          "compare-cross-track.png", "compare-inputs.png", "compare.gif")
LABELS = {"tracking": "hand-position tracking", "path_following": "hand-position path following",
          "ilos": "ILOS"}
_DRAWING = ("COLOURS", "GIF_FRAMES", "GIF_DPI", "GIF_FPS", "GIF_COLOURS")


def __getattr__(name: str) -> Any:
    """The drawing's constants (the colours, the GIF's frames, dpi, rate and palette), which
    live in :mod:`handpos._compare_plots`, as they were importable from here: that module
    imports matplotlib, which ``import handpos`` does not."""
    if name in _DRAWING:
        from handpos import _compare_plots

        return getattr(_compare_plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ------------------------------------------------------------------------------ set-up
def controllers(scenario: Scenario) -> dict[str, ControllerConfig | IlosConfig]:
    """The three controllers :func:`compare` flies on ``scenario``, with their gains: the
    ``[compare]`` table's, else the scenario's own for its mode, else the defaults."""
    own = scenario.controller
    out: dict[str, ControllerConfig | IlosConfig] = {}
    # The scenario's shaping for getting under way (steerage_speed ...) is flown by both
    # hand-position rows, the waiting reference by tracking only (it has the schedule).
    shaping = own if isinstance(own, ControllerConfig) else PAPER_GAINS
    for mode in ("tracking", "path_following"):
        base = own if isinstance(own, ControllerConfig) and own.mode == mode else PAPER_GAINS
        given = getattr(scenario.compare, mode)
        out[mode] = ControllerConfig(
            mode=mode,  # type: ignore[arg-type]
            hand_distance_m=(given.hand_distance_m if given.hand_distance_m is not None
                             else base.hand_distance_m),
            kp=given.kp or base.kp, kv=given.kv or base.kv, ki=given.ki or base.ki,
            steerage_speed_m_s=shaping.steerage_speed_m_s,
            approach_speed_m_s=shaping.approach_speed_m_s,
            wait_distance_m=shaping.wait_distance_m if mode == "tracking" else None)
    base_ilos = own if isinstance(own, IlosConfig) else IlosConfig()
    given_ilos = scenario.compare.ilos
    out["ilos"] = IlosConfig(**{
        f.name: (getattr(given_ilos, f.name) if getattr(given_ilos, f.name) is not None
                 else getattr(base_ilos, f.name))
        for f in dataclasses.fields(given_ilos)})
    return out


def _start(scenario: Scenario) -> InitialConfig:
    """``[initial]`` with the pivot point: a hand position converted once with the
    scenario's own l, so that every controller starts from the same state."""
    initial = scenario.initial
    pivot = initial.pivot_position_m(scenario.controller.hand_distance_m)
    return dataclasses.replace(initial, hand_position_m=None, position_m=pivot)


def _legs(scenario: Scenario) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Start points (n, 2), courses (n,) and speeds (n,) of the legs (one for a line)."""
    trajectory = scenario.trajectory
    if isinstance(trajectory, WaypointsConfig):
        points = np.asarray(trajectory.points_m, dtype=np.float64)
        delta = np.diff(points, axis=0)
        return (points[:-1], np.arctan2(delta[:, 1], delta[:, 0]),
                np.asarray(trajectory.speeds_m_s, dtype=np.float64))
    return (np.asarray([trajectory.start_m], dtype=np.float64),
            np.asarray([trajectory.course_rad]), np.asarray([trajectory.speed_m_s]))


def _active_leg(result: Result, count: int) -> npt.NDArray[np.intp]:
    leg = result["leg"] if "leg" in result else np.zeros(len(result))
    leg = np.where(np.isfinite(leg), leg, 0.0)
    return np.clip(leg.astype(np.intp), 0, count - 1)


def pivot_cross_track_error(result: Result, scenario: Scenario) -> FloatArray:
    """The cross-track error (m, to starboard) of the pivot point (the recorded x, y) to the
    leg each sample had active (the recorded ``leg``; for a line, the line); on a curved path
    to the path itself, the pivot's track projected on it sample by sample
    (``handpos._handpos.path_projection``, the projection path following makes)."""
    curve = curve_of(scenario.trajectory)
    if curve is not None:
        from handpos import _handpos as native

        x, y = np.asarray(result["x"], dtype=np.float64), np.asarray(result["y"], dtype=np.float64)
        finite = np.isfinite(x) & np.isfinite(y)
        cross = np.full(len(x), np.nan)
        if finite.any():
            cross[finite] = native.path_projection(curve["path"], x[finite], y[finite])["cross_track_m"]
        return cross
    starts, courses, _ = _legs(scenario)
    leg = _active_leg(result, len(courses))
    dx = result["x"] - starts[leg, 0]
    dy = result["y"] - starts[leg, 1]
    chi = courses[leg]
    return -dx * np.sin(chi) + dy * np.cos(chi)


# ------------------------------------------------------------------------------ metrics
def _integral(t: FloatArray, values: FloatArray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(t)))


def _wrap_deg(angle_deg: float) -> float:
    return math.degrees(math.remainder(math.radians(angle_deg), math.tau))


def _row(name: str, result: Result, scenario: Scenario, coefficients: Mapping[str, Any]
         ) -> dict[str, Any]:
    summary = result.summary
    t = result["t"]
    cross = pivot_cross_track_error(result, scenario)
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row["controller"] = name
    row["converged"] = result.converged
    verdict = summary.get("convergence")
    row["verdict_failed"] = verdict.get("failed") if isinstance(verdict, Mapping) else None
    row["diverged"] = result.diverged
    row["saturated_time_s"] = summary.get("saturated_time_s")
    if not len(t):
        return row
    row["final_cross_track_error_m"] = float(cross[-1])
    inside = np.abs(cross) < SETTLING_TOLERANCE_M  # NaN counts as outside
    # Settled only when it then stays inside for the run's verdict window (as summary.json's).
    window = summary.get("settling_window_s")
    settled = settling_time(t, inside, float(window) if window is not None else 0.0)
    if settled is not None:
        first = int(np.flatnonzero(t >= settled)[0])
        row["settling_time_s"] = clean_time(settled, float(summary.get("dt") or 0.0), float(t[0]))
        row["rms_cross_track_error_after_settling_m"] = float(np.sqrt(np.mean(cross[first:] ** 2)))
    if name == "tracking":
        along = float(result["along_track_error"][-1])
        row["final_along_track_error_m"] = along
        curve = curve_of(scenario.trajectory)
        if curve is not None:
            speed = float(curve["speed_m_s"])
        else:
            _, _, speeds = _legs(scenario)
            speed = float(speeds[_active_leg(result, len(speeds))[-1]])
        row["along_track_timing_error_s"] = -along / speed
    final = summary.get("final_heading_deg")
    predicted = summary.get("predicted_heading_deg")
    row["final_heading_deg"] = final
    row["predicted_heading_deg"] = predicted
    if isinstance(final, float) and isinstance(predicted, float):
        row["heading_error_deg"] = _wrap_deg(final - predicted)
    thrust, rudder = result["thrust"], result["rudder"]
    tau_u = coefficients["tau_u_per_thrust"] * thrust
    tau_r = coefficients["tau_r_per_rudder"] * rudder
    row["effort_tau_u2"] = _integral(t, tau_u ** 2)
    row["effort_tau_r2"] = _integral(t, tau_r ** 2)
    row["effort_thrust_n_s"] = _integral(t, np.abs(thrust))
    if len(t) >= 2:
        rates = np.abs(np.diff(rudder) / np.diff(t))
        rates = rates[np.isfinite(rates)]
        row["max_rudder_rate_deg_s"] = math.degrees(float(rates.max())) if rates.size else None
    return to_json_safe(row)  # type: ignore[no-any-return]


# ------------------------------------------------------------------------------ the result
@dataclass
class Comparison:
    """The outcome of :func:`compare`: ``rows`` (one dict per controller, the keys of
    :data:`COLUMNS`), ``results`` (each controller's :class:`~handpos.Result`), the
    ``scenarios`` flown, and ``paths`` (the files written, if any)."""

    scenario: Scenario
    scenarios: dict[str, Scenario]
    results: dict[str, Result]
    rows: list[dict[str, Any]]
    paths: list[Path] = field(default_factory=list)

    def row(self, controller: str) -> dict[str, Any]:
        return next(dict(r) for r in self.rows if r["controller"] == controller)

    @property
    def labels(self) -> dict[str, str]:
        """Each controller's name as the table and the figures write it (:data:`LABELS`)."""
        return {name: LABELS[name] for name in self.results}

    def cross_track_errors(self) -> dict[str, FloatArray]:
        """Each run's pivot cross-track error (m) at its recorded samples."""
        return {name: pivot_cross_track_error(result, self.scenarios[name])
                for name, result in self.results.items()}

    def to_json(self) -> dict[str, Any]:
        gains = {name: _gains(s.controller) for name, s in self.scenarios.items()}
        return to_json_safe({  # type: ignore[no-any-return]
            "name": self.scenario.name,
            "source": self.scenario.source,
            "duration": self.scenario.simulation.duration_s,
            "dt": self.scenario.simulation.dt_s,
            "settling_tolerance_m": SETTLING_TOLERANCE_M,
            "rows": self.rows,
            "gains": gains,
            "units": UNITS,
        })

    def table(self) -> str:
        """The table ``handpos compare`` prints: one column per controller."""
        return "\n".join(compare_table(self.to_json()))

    def write(self, out_dir: str | os.PathLike[str], *, figures: bool = True,
              gif: bool = True) -> list[Path]:
        """Write :data:`FILES` (the figures unless ``figures=False``, the GIF unless
        ``gif=False``) into ``out_dir`` (created if needed), each atomically."""
        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(folder, FILES)
        written = [folder / "comparison.csv", folder / "comparison.json"]
        atomic_write_text(written[0], _csv(self.rows))
        atomic_write_text(written[1], json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")
        if figures:
            from handpos import _compare_plots

            written.extend(_compare_plots.write_figures(self, folder, gif=gif))
        self.paths = written
        return written


def _gains(c: ControllerConfig | IlosConfig) -> dict[str, Any]:
    if isinstance(c, IlosConfig):
        return {"lookahead": c.lookahead_m, "sigma": c.sigma_m_s, "surge_gain": c.surge_gain_1_s,
                "heading_gain": c.heading_gain_1_s2, "yaw_rate_gain": c.yaw_rate_gain_1_s}
    shaping = {"steerage_speed": c.steerage_speed_m_s, "approach_speed": c.approach_speed_m_s,
               "wait_distance": c.wait_distance_m}
    return {"hand_distance": c.hand_distance_m, "kp": list(c.kp), "kv": list(c.kv),
            "ki": list(c.ki), **{k: v for k, v in shaping.items() if v is not None}}


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _csv(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = [",".join(COLUMNS)]
    lines.extend(",".join(_csv_cell(row.get(c)) for c in COLUMNS) for row in rows)
    return "\n".join(lines) + "\n"


_TABLE_ROWS: tuple[tuple[str, str, str], ...] = (
    ("final pivot cross-track error [m]", "final_cross_track_error_m", ".3g"),
    (f"settling time (pivot |cross| < {SETTLING_TOLERANCE_M} m) [s]", "settling_time_s", ".4g"),
    ("RMS pivot cross-track error after settling [m]",
     "rms_cross_track_error_after_settling_m", ".3g"),
    ("along-track timing error (tracking) [s]", "along_track_timing_error_s", ".3g"),
    ("final heading [deg]", "final_heading_deg", ".5g"),
    ("predicted heading (its own check) [deg]", "predicted_heading_deg", ".5g"),
    ("heading minus prediction [deg]", "heading_error_deg", ".3g"),
    ("integral of tau_u^2 (applied) [(m/s^2)^2 s]", "effort_tau_u2", ".4g"),
    ("integral of tau_r^2 (applied) [(rad/s^2)^2 s]", "effort_tau_r2", ".4g"),
    ("integral of |thrust| (applied) [N s]", "effort_thrust_n_s", ".4g"),
    ("time at an actuator limit [s]", "saturated_time_s", ".4g"),
    ("largest rudder rate (applied) [deg/s]", "max_rudder_rate_deg_s", ".4g"),
)


def compare_table(data: Mapping[str, Any]) -> list[str]:
    """The lines ``handpos compare`` prints for ``comparison.json``'s content."""
    rows_by_name = {r["controller"]: r for r in data["rows"]}
    names = [n for n in CONTROLLERS if n in rows_by_name]
    lines = [f"{data.get('name', '')}: {number(data.get('duration'), 'g')} s of "
             f"{number(data.get('dt'), 'g')} s steps, three controllers from the same state"]
    rows = [["", *(LABELS[n] for n in names)]]
    for label, key, spec in _TABLE_ROWS:
        cells = []
        for n in names:
            value = rows_by_name[n].get(key)
            cells.append("-" if value is None and key == "along_track_timing_error_s"
                         else number(value, spec))
        rows.append([label, *cells])

    def verdict(r: Mapping[str, Any]) -> str:
        if r.get("diverged"):
            return "DIVERGED"
        if r.get("converged") is False and r.get("verdict_failed"):
            return f"NOT converged ({r['verdict_failed']})"
        return {True: "converged", False: "NOT converged", None: "n/a"}[r.get("converged")]

    rows.append(["verdict", *(verdict(rows_by_name[n]) for n in names)])
    lines.extend("  " + line for line in table(rows, [False, *([True] * len(names))]))
    lines.append("  (errors of the pivot point against the active leg, or the curved path itself; n/a: never settled)")
    return lines


# ------------------------------------------------------------------------------ compare
def compare(
    scenario_or_path: Scenario | str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    figures: bool = True,
    gif: bool = True,
    progress: Callable[[str, float], object] | None = None,
) -> Comparison:
    """Fly ``scenario_or_path`` (a :class:`~handpos.Scenario`, a file, or a shipped name as
    ``handpos run`` takes it) with the three :data:`CONTROLLERS` and return the
    :class:`Comparison`; with ``out``, also write :data:`FILES` there (``figures`` and
    ``gif`` as :meth:`Comparison.write`). ``progress(controller, fraction)`` is called as
    each run goes; every step is recorded, whatever the scenario's ``record_every``. Raises
    :class:`~handpos.ScenarioError` for a bad scenario, and KeyboardInterrupt on Ctrl-C at once
    (its ``partial``: the Results flown so far, the interrupted one last), writing nothing."""
    scenario = (scenario_or_path if isinstance(scenario_or_path, Scenario)
                else Scenario.from_name(scenario_or_path))
    start = _start(scenario)
    flown: dict[str, Scenario] = {}
    results: dict[str, Result] = {}
    rows: list[dict[str, Any]] = []
    # Every step recorded: the effort integrals, the rudder rate and the settling time are
    # taken from the samples, and a scenario's record_every would coarsen them.
    simulation = dataclasses.replace(scenario.simulation, record_every=1)
    for name, controller in controllers(scenario).items():
        variant = dataclasses.replace(scenario, controller=controller, initial=start,
                                      simulation=simulation,
                                      name=f"{scenario.name} ({LABELS[name]})")
        vessel, _, _ = variant.build()
        callback = None if progress is None else (lambda f, n=name: progress(n, f))
        result = variant.run(progress=callback)
        if result.interrupted:
            # Ctrl-C stops the comparison, not only the run it came in: the other controllers
            # are not flown and nothing is written (a half-flown row would read as a result).
            interrupt = KeyboardInterrupt(f"{name}: {result.error}")
            interrupt.partial = {**results, name: result}  # type: ignore[attr-defined]
            raise interrupt
        flown[name], results[name] = variant, result
        rows.append(_row(name, result, variant, vessel.coefficients))
    comparison = Comparison(scenario=scenario, scenarios=flown, results=results, rows=rows)
    if out is not None:
        comparison.write(out, figures=figures, gif=gif)
    return comparison
