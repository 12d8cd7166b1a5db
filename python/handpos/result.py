"""The outcome of a simulated scenario: recorded time series plus a summary.

``Result`` is pure Python (no native calls), so it can be built from synthetic data in tests.
Files written by :meth:`Result.write`:

* ``trajectory.csv`` - one row per recorded sample, the columns of :data:`CSV_COLUMNS`, every
  float as ``repr`` writes it (which round-trips exactly), formatted natively;
* ``summary.json`` - :attr:`Result.summary`, with ``null`` wherever a value is not finite;
* ``path.png``, ``states.png``, ``errors.png``, ``inputs.png`` - see :mod:`handpos.plots`.

Every file is written atomically (temporary file in the same folder, then ``os.replace``), in
this order: ``trajectory.csv``, ``summary.json``, the figures. A run killed while writing leaves
each file as it was or complete, and a new summary always describes the CSV next to it.
"""

from __future__ import annotations

from copy import deepcopy
import decimal
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from handpos._atomic import _atomic_file, atomic_write_text, remove_stale_temps
from handpos._handpos import RUN_KEYS
from handpos._running import run_fields

if TYPE_CHECKING:
    from handpos._handpos import Simulator

__all__ = ["CSV_COLUMNS", "SETTLING_TOLERANCE_M", "SETTLING_WINDOW_FRACTION", "Result",
           "clean_time", "mission_summary", "report_json", "settling_time", "to_json_safe"]

FloatArray = npt.NDArray[np.float64]

SETTLING_TOLERANCE_M = 0.5
"""``settling_time_s``: the errors must stay below this (m) from then on."""

SETTLING_WINDOW_FRACTION = 0.1
"""The default convergence criterion's ``window_fraction``: a run has settled only when its
errors stay inside the band for at least this fraction of the planned run (the verdict's
window), so that a run that enters the band at its last samples reports no settling time."""

CSV_COLUMNS: tuple[str, ...] = tuple(RUN_KEYS[:21])
"""The columns every Result has, the first of ``trajectory.csv``: the first 21 of the native
``RUN_KEYS``, in that order; the file then has every other column the Result has
(:attr:`Result.columns`). ``x`` to ``r``, ``hx``, ``hy`` and the errors are the true vehicle's;
with navigation noise the same computed from what the controller measured are ``hx_meas``,
``hy_meas``, ``cross_track_error_meas``, ``along_track_error_meas``.
Units: t [s]; x, y, hx, hy, ref_x, ref_y [m, NED]; psi [rad]; u_r, v_r [m/s]; r [rad/s];
tau_u [m/s^2]; tau_r [rad/s^2] (the inputs of eq. 3d/3f); thrust [N]; rudder [rad] (the inputs
applied, after the actuator limits); current_*_est [m/s, NED]; cross/along_track_error [m,
line frame]; thrust_cmd [N], rudder_cmd [rad] (the controller's commands)."""


def to_json_safe(value: Any) -> Any:
    """Recursively convert ``value`` to plain JSON types; non-finite floats become ``None``."""
    if isinstance(value, Mapping):
        return {str(k): to_json_safe(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_json_safe(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot put {type(value).__name__} into summary.json")


def report_json(report: Mapping[str, Any]) -> dict[str, Any]:
    """The condition report (``Controller.check``, ``Scenario.check``) as summary.json holds
    it under ``report``, and as ``handpos check --json`` prints it: JSON types only, ``None``
    for a non-finite value."""
    return cast(dict[str, Any], to_json_safe(
        {**dict(report), "steady_state": dict(report["steady_state"])}))


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _wrap_deg(angle_rad: float) -> float:
    """Angle in degrees wrapped to [-180, 180]."""
    return math.degrees(math.remainder(angle_rad, math.tau))


def _limits(limits: Sequence[float] | None) -> list[float] | None:
    return None if limits is None else [float(limits[0]), float(limits[1])]


def _sample_spacing_s(t: FloatArray) -> float:
    """The spacing of the recorded samples: the median step of ``t`` (``record_every`` times
    dt; the last, shorter piece of a run that does not end on the grid does not change it)."""
    steps = np.diff(t)
    return float(np.median(steps)) if steps.size else 0.0


def _decimals(value: float) -> int:
    """The decimals of ``value`` as written in the shortest form (0.02: 2, 1e-05: 5, 3.0: 0)."""
    if not math.isfinite(value):
        return 0
    exponent = decimal.Decimal(repr(float(value))).normalize().as_tuple().exponent
    return max(0, -int(exponent)) if isinstance(exponent, int) else 0


def clean_time(value: float | None, dt_s: float, t0_s: float = 0.0) -> float | None:
    """A time on the step grid ``t0 + k dt`` (or a count of steps times dt) without the
    rounding noise of the float product or sum: rounded to the decimals of dt and t0 (a
    sample at 223.81000000000003 s of 0.01 s steps is 223.81 s). Left as it is when the step
    has no short decimal form (dt = 1/3 s); ``None`` stays ``None``."""
    if value is None or not math.isfinite(value) or not dt_s > 0:
        return value
    places = max(_decimals(dt_s), _decimals(t0_s))
    return float(round(value, places)) if places <= 12 else float(value)


def settling_time(t: FloatArray, inside: npt.NDArray[np.bool_], window_s: float) -> float | None:
    """The first time of the last stretch of samples ``inside`` the band that reaches the last
    sample, when that stretch lasts at least ``window_s`` (the verdict's window), else
    ``None``: a run that enters the band only at its end has not settled. (The batch engine,
    ``handpos_batch``, applies the same rule as it steps.)"""
    if not len(t) or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    since = float(t[outside[-1] + 1] if outside.size else t[0])
    return since if float(t[-1]) - since >= window_s else None


def mission_summary(
    data: Mapping[str, FloatArray],
    *,
    mode: str,
    thrust_limits_n: Sequence[float] | None = None,
    rudder_limits_rad: Sequence[float] | None = None,
    waypoints_m: Sequence[Sequence[float]] | None = None,
    settling_window_s: float | None = None,
    dt_s: float | None = None,
    path: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The summary's mission keys, computed from the recorded columns only (any Result):

    * ``saturated_time_s``: the samples with an input at a limit (``thrust_sat`` or
      ``rudder_sat`` not 0) times the sample spacing, as a whole number of steps times dt
      (``dt_s``; default: the spacing of the samples). With ``record_every`` = k each recorded
      sample stands for k steps, so this is the time at a limit to within k dt (saturation
      that starts and ends between two recorded samples is not seen). ``None`` when the
      saturation was not recorded (a Result with the CSV columns only);
    * ``legs``: one entry per leg of the waypoint path in leg order (one for a line):
      ``leg``, ``start_s`` (its first recorded t), ``max_cross_track_error_m`` (largest
      |cross_track_error| on it) and ``final_cross_track_error_m`` (its last value on it);
      a leg never reached has nulls;
    * ``current_estimate_error_m_s``: the final estimate minus the true current at the same
      sample (``current_x``, ``current_y``: the current the vehicle was in then, which a
      drifting current has moved from its configured mean). With a model mismatch in the
      plant the estimate also absorbs the model's error, so this is how far the estimate is
      from the true current, not an error of the estimator;
    * ``settling_time_s``: the first recorded t from which |cross_track_error| (and in
      tracking |along_track_error|) stays below :data:`SETTLING_TOLERANCE_M` to the end of
      the run, when it then stays there for at least ``settling_window_s`` (the verdict's
      window; default :data:`SETTLING_WINDOW_FRACTION` of the recorded span), also given as
      ``settling_window_s``; ``None`` if it never does (:func:`settling_time`);
    * ``schedule_delay_s``: how far behind the line's schedule the run ended (the last
      ``schedule_delay``: the time a tracking reference with a ``wait_distance`` waited for
      the vehicle); ``None`` when not recorded;
    * ``actuators``: ``{"thrust_n": [min, max] or None, "rudder_rad": ...}``, or ``None``
      without limits; ``waypoints_m``: the path's points ``[x, y]``, or ``None`` for a line;
      ``path``: a curved reference's path dict (``{"kind": "circle", ...}``, as
      ``handpos.World``'s ``path`` takes it), or ``None`` for a line or legs.
    """
    t = data["t"]
    n = len(t)
    cross = data["cross_track_error"]
    t0 = float(t[0]) if n else 0.0
    spacing = _sample_spacing_s(t)
    if dt_s is None:  # the step, as the samples show it (12 digits: without the float noise)
        dt_s = float(f"{spacing:.12g}")
    if settling_window_s is None:
        settling_window_s = SETTLING_WINDOW_FRACTION * (float(t[-1]) - t0 if n else 0.0)
    summary: dict[str, Any] = {
        "saturated_time_s": None,
        "schedule_delay_s": None,
        "settling_time_s": None,
        "settling_window_s": settling_window_s,
        "current_estimate_error_m_s": [None, None],
        "actuators": None,
        "waypoints_m": None,
        "path": None if path is None else dict(path),
        "legs": [],
    }
    if thrust_limits_n is not None or rudder_limits_rad is not None:
        summary["actuators"] = {"thrust_n": _limits(thrust_limits_n),
                                "rudder_rad": _limits(rudder_limits_rad)}
    if waypoints_m is not None:
        summary["waypoints_m"] = [[float(p[0]), float(p[1])] for p in waypoints_m]
    if "thrust_sat" in data and "rudder_sat" in data:
        saturated = (data["thrust_sat"] != 0) | (data["rudder_sat"] != 0)
        # Each recorded sample stands for `every` steps: a whole number of steps, times dt.
        every = max(round(spacing / dt_s), 1) if dt_s > 0 and spacing > 0 else 1
        steps = int(np.count_nonzero(saturated)) * every
        summary["saturated_time_s"] = clean_time(steps * dt_s, dt_s)
    if n and "schedule_delay" in data:
        summary["schedule_delay_s"] = float(data["schedule_delay"][-1])
    if n and "current_x" in data and "current_y" in data:
        summary["current_estimate_error_m_s"] = [
            float(data["current_x_est"][-1]) - float(data["current_x"][-1]),
            float(data["current_y_est"][-1]) - float(data["current_y"][-1]),
        ]
    # Settling: NaN compares False, so a non-finite error counts as outside.
    inside = np.abs(cross) < SETTLING_TOLERANCE_M
    if mode == "tracking":
        inside &= np.abs(data["along_track_error"]) < SETTLING_TOLERANCE_M
    summary["settling_time_s"] = clean_time(settling_time(t, inside, settling_window_s), dt_s, t0)
    # Legs: the recorded `leg`, or leg 0 throughout when it was not recorded.
    leg = data["leg"] if "leg" in data else np.zeros(n)
    count = 1 if waypoints_m is None else max(len(waypoints_m) - 1, 1)
    if n:
        count = max(count, int(np.nanmax(leg)) + 1 if np.isfinite(leg).any() else 1)
    for i in range(count):
        on_leg = np.flatnonzero(leg == i)
        entry: dict[str, Any] = {"leg": i, "start_s": None, "max_cross_track_error_m": None,
                                 "final_cross_track_error_m": None}
        if on_leg.size:
            entry["start_s"] = clean_time(float(t[on_leg[0]]), dt_s, t0)
            entry["max_cross_track_error_m"] = float(np.max(np.abs(cross[on_leg])))
            entry["final_cross_track_error_m"] = float(cross[on_leg[-1]])
        summary["legs"].append(entry)
    return summary


class Result:
    """Recorded run of a scenario.

    ``result["psi"]`` is a read-only float64 array for any recorded key (at least the
    :data:`CSV_COLUMNS`; a native run also records the rest of ``RUN_KEYS``).
    ``summary`` is the content of ``summary.json``.
    """

    def __init__(
        self, data: Mapping[str, npt.ArrayLike], summary: Mapping[str, Any], *, copy: bool = True
    ) -> None:
        """``copy=False`` takes float64 arrays over as they are (and makes them read-only):
        for data nobody else holds, such as a freshly concatenated run."""
        arrays: dict[str, FloatArray] = {}
        length: int | None = None
        for key, values in data.items():
            if copy:
                array = np.array(values, dtype=np.float64)
            else:
                array = np.asarray(values, dtype=np.float64)
            if array.ndim != 1:
                raise ValueError(f"column {key!r}: expected a 1-D array, got shape {array.shape}")
            if length is None:
                length = array.shape[0]
            elif array.shape[0] != length:
                raise ValueError(
                    f"column {key!r}: expected {length} samples like the others, "
                    f"got {array.shape[0]}"
                )
            array.setflags(write=False)
            arrays[key] = array
        missing = [c for c in CSV_COLUMNS if c not in arrays]
        if missing:
            raise ValueError(f"missing columns: {', '.join(missing)}")
        self._data = arrays
        self._summary: dict[str, Any] = to_json_safe(summary)

    @classmethod
    def from_run(
        cls,
        data: Mapping[str, npt.ArrayLike],
        *,
        name: str,
        report: Mapping[str, Any],
        true_current_m_s: Sequence[float],
        pivot_offset_m: float,
        mode: str,
        dt_s: float,
        duration_s: float,
        sampling: str,
        error: str | None = None,
        diverged: bool = False,
        interrupted: bool = False,
        divergence_step: int | None = None,
        divergence_t_s: float | None = None,
        verdict: Mapping[str, Any] | None = None,
        steps: int | None = None,
        thrust_limits_n: Sequence[float] | None = None,
        rudder_limits_rad: Sequence[float] | None = None,
        waypoints_m: Sequence[Sequence[float]] | None = None,
        settling_window_s: float | None = None,
        copy: bool = True,
        path: Mapping[str, Any] | None = None,
    ) -> Result:
        """Build a Result and its summary from recorded data and the condition report.

        ``report`` is the native ``ConditionReport`` (``ok``, ``conditions``, ``steady_state``;
        on a waypoint path ``leg``, the leg it is of, which becomes ``predicted_leg``).
        ``true_current_m_s`` is the summary's ``true_current`` when the data has no
        ``current_x``, ``current_y`` (else their last sample: the true current at the end).
        The predicted crab angle is the NED heading of the steady state of Theorem 1
        (``phi = atan2(-V_y, u_d - V_x)`` in the line frame, plus the line's course), in the
        mean current; in a drifting current the verdict compares each judged sample with the
        steady heading of the true current at that sample instead. ``verdict`` is ``handpos._handpos.judge_convergence``'s dict; the summary's
        ``converged`` is its verdict (``False`` for a diverged or interrupted run, ``None``
        when no verdict was given). ``steps`` is the steps simulated (default: the samples
        less one, right only when every step was recorded). ``thrust_limits_n`` and
        ``rudder_limits_rad`` (``[min, max]``), ``waypoints_m`` and ``path`` go into the summary as
        they are; the mission keys computed from the columns are :func:`mission_summary`'s,
        the settling time's window ``settling_window_s`` that of the verdict (its
        ``window_fraction`` of ``duration_s``; :data:`SETTLING_WINDOW_FRACTION` without one).
        Times are on the step grid (:func:`clean_time`).
        """
        result = cls(data, {}, copy=copy)
        steady_state = dict(report["steady_state"])
        summary: dict[str, Any] = {
            "name": name,
            "mode": mode,
            "diverged": diverged,
            "interrupted": interrupted,
            "error": error,
            # The crab angle is relative to the line (the paper's phi); the heading it gives is
            # the line's course plus phi, wrapped like final_heading_deg.
            "crab_angle_deg": math.degrees(float(steady_state["crab_angle_rad"])),
            "predicted_heading_deg": _wrap_deg(float(steady_state["heading_rad"])),
            # On a waypoint path, the leg whose steady state the report (and so the predicted
            # heading and crab angle) is of: the report's `leg`; None for a line.
            "predicted_leg": None if report.get("leg") is None else int(report["leg"]),
            "final_heading_deg": None,
            "current_estimate": [None, None],
            # The true current at the last sample where it was recorded (a drifting one is
            # not its mean), else the one given.
            "true_current": [float(v) for v in true_current_m_s],
            "true_current_varied": False,
            "final_cross_track_error_m": None,
            "final_along_track_error_m": None,
            "final_time_s": None,
            "pivot_offset_m": float(pivot_offset_m),
            # The condition report exactly as Controller.check / Scenario.check return it
            # (`ok`, the list `conditions`, `steady_state`, ...): one type everywhere.
            "report": report_json(report),
            "converged": None,
            "convergence": None,
            "steps": max(len(result) - 1, 0) if steps is None else int(steps),
            "dt": float(dt_s),
            "duration": float(duration_s),
            "sampling": sampling,
        }
        if verdict is not None:
            summary["converged"] = bool(verdict["converged"]) and not (diverged or interrupted)
            summary["convergence"] = dict(verdict)
        if divergence_step is not None:
            summary["divergence"] = {"step": divergence_step,
                                     "t_s": clean_time(divergence_t_s, dt_s)}
        if len(result) > 0:
            last = {key: float(result[key][-1]) for key in CSV_COLUMNS}
            summary["final_heading_deg"] = _finite_or_none(_wrap_deg(last["psi"]))
            if "current_x" in result._data and "current_y" in result._data:
                vx, vy = result._data["current_x"], result._data["current_y"]
                summary["true_current"] = [_finite_or_none(float(vx[-1])),
                                           _finite_or_none(float(vy[-1]))]
                summary["true_current_varied"] = bool(np.ptp(vx) > 0 or np.ptp(vy) > 0)
            summary["current_estimate"] = [
                _finite_or_none(last["current_x_est"]),
                _finite_or_none(last["current_y_est"]),
            ]
            if "current_cross_est" in result._data:  # a native run records it
                summary["cross_current_estimate_m_s"] = _finite_or_none(
                    float(result["current_cross_est"][-1]))
            summary["final_cross_track_error_m"] = _finite_or_none(last["cross_track_error"])
            summary["final_along_track_error_m"] = _finite_or_none(last["along_track_error"])
            summary["final_time_s"] = _finite_or_none(
                cast(float, clean_time(last["t"], dt_s, float(result["t"][0]))))
        if settling_window_s is None:
            fraction = SETTLING_WINDOW_FRACTION
            if verdict is not None:
                fraction = float(verdict.get("criterion", {}).get("window_fraction", fraction))
            settling_window_s = fraction * float(duration_s)
        summary.update(mission_summary(
            result._data, mode=mode, thrust_limits_n=thrust_limits_n,
            rudder_limits_rad=rudder_limits_rad, waypoints_m=waypoints_m,
            settling_window_s=settling_window_s, dt_s=float(dt_s), path=path))
        result._summary = to_json_safe(summary)
        return result

    @classmethod
    def from_simulator(
        cls,
        simulator: Simulator,
        duration_s: float,
        *,
        name: str = "simulator",
        record_every: int = 1,
        progress: Callable[[float], object] | None = None,
    ) -> Result:
        """Run ``simulator`` on for ``duration_s`` and return the Result ``Scenario.run``
        returns: the columns of ``Simulator.run``, and a summary with the condition report
        and the verdict. A divergence or a Ctrl-C is kept in it (``diverged``,
        ``interrupted``, the data so far), as for a scenario. ``Simulator.run`` itself
        returns the raw columns, so that pieces concatenate with numpy."""
        return cls.from_run(**run_fields(simulator, duration_s, record_every=record_every,
                                         progress=progress), name=name)

    # ----------------------------------------------------------------------------- access
    def __getitem__(self, key: str) -> FloatArray:
        try:
            return self._data[key]
        except KeyError:
            raise KeyError(f"{key!r} is not recorded; columns: {', '.join(self._data)}") from None

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __len__(self) -> int:
        """Number of recorded samples."""
        return len(self._data["t"])

    def __repr__(self) -> str:
        name = self._summary.get("name", "?")
        return f"Result(name={name!r}, samples={len(self)}, error={self.error!r})"

    def keys(self) -> Iterable[str]:
        """Every recorded key (the CSV columns first for a native run)."""
        return self._data.keys()

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns of ``trajectory.csv``: every recorded key, :data:`CSV_COLUMNS` first."""
        return CSV_COLUMNS + tuple(k for k in self._data if k not in CSV_COLUMNS)

    @property
    def summary(self) -> dict[str, Any]:
        """A copy of the content of ``summary.json`` (JSON types only; ``None`` for non-finite)."""
        return deepcopy(self._summary)

    @property
    def error(self) -> str | None:
        """Why the run stopped early (divergence or Ctrl-C), else ``None``."""
        error = self._summary.get("error")
        return error if isinstance(error, str) else None

    @property
    def report(self) -> dict[str, Any]:
        """The condition report of the run (``summary["report"]``): the same dict as
        ``Controller.check`` and ``Scenario.check`` return."""
        return deepcopy(self._summary.get("report", {}))

    def table(self) -> str:
        """The table ``handpos run`` prints for this run: the predicted steady state next to
        the reached one, and the verdict (``print(result.table())``)."""
        from handpos._format import run_table

        return "\n".join(run_table(self._summary))

    def to_pandas(self) -> Any:
        """The recorded columns as a ``pandas.DataFrame`` indexed by ``t`` (s), every recorded
        key a float64 column (the CSV columns first). pandas is an optional dependency:
        ``pip install handpos[pandas]``."""
        try:
            import pandas as pd  # type: ignore[import-untyped]
        except ImportError as err:
            raise ImportError(
                "Result.to_pandas needs pandas, an optional dependency: pip install 'handpos[pandas]'"
            ) from err
        frame = pd.DataFrame({key: np.asarray(values) for key, values in self._data.items()
                              if key != "t"}, index=pd.Index(self._data["t"], name="t"))
        frame.attrs["summary"] = self.summary
        return frame

    @property
    def converged(self) -> bool | None:
        """The verdict of the convergence criterion (``summary["convergence"]``), or ``None``
        for a Result built without one."""
        converged = self._summary.get("converged")
        return converged if isinstance(converged, bool) else None

    @property
    def diverged(self) -> bool:
        return bool(self._summary.get("diverged", False))

    @property
    def interrupted(self) -> bool:
        return bool(self._summary.get("interrupted", False))

    # ----------------------------------------------------------------------------- output
    def write_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write ``trajectory.csv`` atomically: the header :attr:`columns`, then one row per
        sample, every float as ``repr`` writes it (the shortest decimal that reads back to
        the same float64; ``nan``, ``inf``, ``-inf``). The rows are formatted natively and
        streamed to the temporary file in blocks of 1 MiB; Ctrl-C stops the write between
        two blocks and leaves the previous file in place."""
        from handpos._handpos import write_csv

        target = Path(path)
        names = list(self.columns)
        columns = [self._data[c] for c in names]
        with _atomic_file(target, text=False) as handle:
            write_csv(handle, columns, names)
        return target

    def write_summary(self, path: str | os.PathLike[str]) -> Path:
        """Write ``summary.json``; refuses NaN/inf (they were turned into null already)."""
        target = Path(path)
        text = json.dumps(self._summary, indent=2, allow_nan=False) + "\n"
        atomic_write_text(target, text)
        return target

    def write(self, out_dir: str | os.PathLike[str], *, figures: bool = True) -> list[Path]:
        """Write ``trajectory.csv``, ``summary.json`` and (unless ``figures=False``) the
        figures into ``out_dir`` (created if needed). Returns the paths written.

        Temporary files that an earlier, killed write of these files left in ``out_dir`` are
        removed first (see :func:`handpos._atomic.remove_stale_temps`)."""
        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
        names = ["trajectory.csv", "summary.json"]
        if figures:
            from handpos import plots  # matplotlib is only imported when figures are wanted

            names.extend(plots.FIGURES)
        remove_stale_temps(folder, names)
        written = [
            self.write_csv(folder / "trajectory.csv"),
            self.write_summary(folder / "summary.json"),
        ]
        if figures:
            written.extend(plots.write_figures(self, folder))
        return written
