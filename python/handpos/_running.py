"""Running a simulator: one native call that records the run, and the verdict on it.

The layer below :mod:`handpos.result`: it knows the native simulator and the convergence
criterion, not the :class:`~handpos.Result` the pieces become (:meth:`Result.from_run`
builds it from :func:`run_fields`, for :meth:`Result.from_simulator` and for
:meth:`Scenario.run` alike).
"""

from __future__ import annotations

import math

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from handpos._handpos import Simulator

__all__ = ["leg_entry", "preflight_duration_s", "run_fields", "run_recorded", "with_line_entry",
           "with_preflight"]

FloatArray = npt.NDArray[np.float64]


class _Runnable(Protocol):
    def run(self, duration_s: float, record_every: int = 1,
            progress: Callable[[float], object] | None = None, *,
            criterion: Mapping[str, float] | None = None) -> dict[str, FloatArray]: ...


@dataclass
class _Outcome:
    data: dict[str, FloatArray]
    interrupted: bool = False
    diverged: bool = False
    error: str | None = None
    divergence_step: int | None = None
    divergence_t_s: float | None = None


def run_recorded(
    simulator: _Runnable,
    duration_s: float,
    *,
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
    divergence_error: type[Exception] | None = None,
    criterion: Mapping[str, float] | None = None,
) -> _Outcome:
    """Advance ``simulator`` by ``duration_s`` in one call of its ``run``, which records
    straight into the arrays returned (no chunks to join). ``progress(fraction)`` is called
    by the native loop about every 0.1 s. Ctrl-C (in the run or in ``progress``) stops the
    run and keeps what was recorded (the ``partial`` of its KeyboardInterrupt). A
    ``divergence_error`` keeps its ``partial`` data too; any other exception propagates.
    With ``criterion`` (the tolerances, ``{}`` for the defaults) the run judges every step
    as it takes it (``Simulator.last_verdict``).
    """
    outcome = _Outcome(data={})
    try:
        if criterion is None:
            outcome.data = dict(simulator.run(duration_s, record_every, progress))
        else:
            outcome.data = dict(simulator.run(duration_s, record_every, progress, criterion=criterion))
    except KeyboardInterrupt as err:
        outcome.interrupted = True
        outcome.data = dict(getattr(err, "partial", None) or {})
    except Exception as err:
        if divergence_error is None or not isinstance(err, divergence_error):
            raise
        outcome.data = dict(getattr(err, "partial", None) or {})
        outcome.diverged = True
        outcome.error = str(err)
        step = getattr(err, "step", None)
        t = getattr(err, "t_s", None)
        outcome.divergence_step = int(step) if isinstance(step, int) else None
        outcome.divergence_t_s = float(t) if isinstance(t, (int, float)) else None
    if outcome.interrupted:
        times = outcome.data.get("t")
        reached = f"t = {float(times[-1]):.6g} s" if times is not None and len(times) else "start"
        outcome.error = f"interrupted by the user at {reached}"
    return outcome


PREFLIGHT_S = 60.0
"""How long ``check`` flies the start of a scenario (s), or the whole run if it is shorter:
long enough for a loop that a step too long makes blow up (within a few steps) or an input
that switches between its limits (a limit cycle, counted in the second half) to show."""


def preflight_duration_s(duration_s: float, dt_s: float) -> float:
    """The pre-flight's length for a run of ``duration_s``: :data:`PREFLIGHT_S`, or the run if
    shorter (at least one step)."""
    return max(min(PREFLIGHT_S, duration_s), dt_s)


def with_preflight(report: Mapping[str, Any], preflight: Mapping[str, Any]) -> dict[str, Any]:
    """``report`` with the pre-flight conditions (and its ``preflight`` entry) of another report
    of the same simulator, ``preflight`` (``Simulator.check(preflight_s=...)``), added."""
    merged = dict(report)
    extra = [c for c in preflight["conditions"] if str(c["name"]).startswith("preflight")]
    merged["conditions"] = [*report["conditions"], *extra]
    merged["ok"] = bool(report["ok"]) and all(bool(c["holds"]) for c in extra)
    merged["preflight"] = preflight.get("preflight")
    return merged


def leg_entry(leg: int, start_m: Sequence[float], end_m: Sequence[float] | None,
               course_deg: float, speed_m_s: float, report: Mapping[str, Any]) -> dict[str, Any]:
    """One entry of a check report's ``legs``: where the leg is and its own report's verdict,
    conditions, steady state and largest speed for (13)."""
    return {"leg": leg, "start_m": [float(v) for v in start_m],
            "end_m": None if end_m is None else [float(v) for v in end_m],
            "course_deg": float(course_deg), "speed_m_s": float(speed_m_s), "ok": report["ok"],
            "conditions": [dict(c) for c in report["conditions"]],
            "steady_state": dict(report["steady_state"]),
            "eq13_max_speed_m_s": report.get("eq13_max_speed_m_s")}


def with_line_entry(report: Mapping[str, Any], line: Any) -> dict[str, Any]:
    """``report`` of a run on a line with ``legs``, the line's one entry (as ``check`` of a
    line gives it)."""
    out = dict(report)
    out["legs"] = [leg_entry(0, [float(v) for v in line.start_m], None, line.course_deg,
                             line.speed_m_s, out)]
    return out


def run_fields(
    simulator: Simulator,
    duration_s: float,
    *,
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
    thrust_limits_n: Sequence[float] | None = None,
    rudder_limits_rad: Sequence[float] | None = None,
    waypoints_m: Sequence[Sequence[float]] | None = None,
    check: Callable[[Simulator, Mapping[str, Any]], Mapping[str, Any]] | None = None,
    path: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run ``simulator`` on for ``duration_s`` and return the keyword arguments of
    :meth:`handpos.Result.from_run` for it, all but ``name`` (the body ``simulate`` in
    :mod:`handpos.scenario` had; the actuator limits and the waypoints, which the simulator
    does not tell, are passed through into the summary): the recorded columns, the condition
    report (the whole sampled loop's conditions and the pre-flight of the start, as
    ``Scenario.check`` gives them), the verdict of every step on the true state, judged on the
    window before the planned end (so a run stopped early has not converged) exactly as
    ``run_batch`` judges it, and the divergence or interruption, whose partial data is kept.
    An ILOS run (``controller.mode == "ilos"``) is judged as path following of the pivot
    point, against the heading of its own ``check()``, chi - asin(V_perp / u_d). In a drifting
    current each judged sample is compared with that steady heading for the true current at
    that sample (the recorded ``current_x``, ``current_y``), not for the mean current."""
    from handpos import _handpos as native

    controller = simulator.controller
    current = (float(simulator.current_m_s[0]), float(simulator.current_m_s[1]))
    dt_s = simulator.dt_s
    t_start_s = simulator.t_s
    # The start, flown on a copy before the run (what `handpos check` flies).
    preflight = simulator.check(preflight_s=preflight_duration_s(duration_s, dt_s))
    # Every step judged as it is taken, on the true state (the batch's judge): the verdict
    # does not depend on what is recorded.
    outcome = run_recorded(simulator, duration_s, record_every=record_every, progress=progress,
                           divergence_error=native.DivergenceError, criterion={})
    # On a waypoint path the steady state a run must reach is the last leg's: the report and
    # the predicted heading are those of the leg active at the end (for a line, the same).
    # The current is the mean one (a drifting current's configured mean); the verdict's
    # heading follows the drift, sample by sample (handpos_batch's judge).
    if check is not None:
        report = dict(check(simulator, preflight))
    elif waypoints_m is None:
        report = with_line_entry(with_preflight(simulator.check(), preflight), controller.line)
    else:
        report = with_preflight(simulator.check(), preflight)
    on_path = simulator.on_path
    if on_path is not None and on_path["heading_rad"] is not None:
        # A curved path: the steady state is the quasi-steady one at the last sample's point
        # of the path (handpos_core::curve), what the verdict judged that sample against; the
        # crab angle is to the path's tangent there (the controller's line at the end).
        heading = float(on_path["heading_rad"])
        course = math.radians(simulator.controller.line.course_deg)
        crab = math.remainder(heading - course, math.tau)
        report["steady_state"] = {**report["steady_state"], "heading_rad": heading,
                                  "crab_angle_rad": crab, "on_path_s_m": float(on_path["s_m"]),
                                  "yaw_rate_rad_s": float(on_path["yaw_rate_rad_s"] or 0.0),
                                  "on_path": "the heading, crab angle and yaw rate are the "
                                  "quasi-steady state at on_path_s_m; the speed and inputs "
                                  "are of the straight tangent there"}
    elif on_path is not None:
        report["steady_state"] = {**report["steady_state"], "on_path": "no quasi-steady state "
                                  "at the last sample's point of the path (the current outruns "
                                  "the vessel there): this is the straight tangent's"}
    data: Mapping[str, npt.ArrayLike] = outcome.data or {k: [] for k in native.RUN_KEYS}
    if waypoints_m is not None:
        # Which leg the report (and the verdict's heading) is of: the one active at the end.
        legs = np.asarray(data["leg"], dtype=np.float64) if "leg" in data else np.zeros(0)
        report["leg"] = int(legs[-1]) if len(legs) else 0
    verdict = simulator.last_verdict
    if verdict is None:  # a run with a criterion always leaves one
        raise RuntimeError("the native run left no verdict")
    t_end_s = t_start_s + int(verdict["planned_steps"]) * dt_s
    # The settling time must hold for the verdict's window, computed as the batch engine
    # computes it (handpos_batch: window_fraction times the planned run), bit for bit.
    window_s = float(verdict["criterion"]["window_fraction"]) * (t_end_s - t_start_s)
    # The summary's `steps`: up to the last recorded sample (the row count gives them only
    # when every step is recorded).
    t = np.asarray(data["t"], dtype=np.float64)
    reached = round((float(t[-1]) - t_start_s) / dt_s) if len(t) else 0
    return {
        "data": data,
        "report": cast(Mapping[str, Any], report),
        "true_current_m_s": current,
        "pivot_offset_m": simulator.vessel.pivot_offset_m,
        "mode": controller.mode,
        "dt_s": dt_s,
        "duration_s": duration_s,
        "sampling": simulator.sampling,
        "error": outcome.error,
        "diverged": outcome.diverged,
        "interrupted": outcome.interrupted,
        "divergence_step": outcome.divergence_step,
        "divergence_t_s": outcome.divergence_t_s,
        "verdict": cast(Mapping[str, Any], verdict),
        "steps": reached,
        "settling_window_s": window_s,
        "thrust_limits_n": thrust_limits_n,
        "rudder_limits_rad": rudder_limits_rad,
        "waypoints_m": waypoints_m,
        "path": path,
        "copy": False,  # the native run's arrays belong to nobody else
    }
