"""The ``handpos`` command (also ``python -m handpos``).

``handpos run [SCENARIO.toml | NAME] [--out DIR] [--force] [--strict] [--quiet] [--record-every N]``
    Simulate a scenario (default: the paper's case study), write ``trajectory.csv``,
    ``summary.json`` and the figures to DIR (default ``./handpos-out/<name>``; a DIR holding
    another scenario's run is refused unless ``--force``) and print the
    predicted steady state next to the reached one, and the verdict of the convergence
    criterion (``handpos_core::verdict``). A failed condition of Theorem 1 is a warning;
    ``--strict`` refuses to run instead, and exits 1 when the run did not converge.
``handpos check [SCENARIO.toml | NAME] [--json]``
    Print the conditions of Theorem 1 (Corollary 1 for path following) as a table, with those
    of the sampled outer loop when the scenario samples with ``hold``; with ``--json``, the
    condition report as ``summary.json`` holds it (``"report"``), and nothing else.
``handpos compare [SCENARIO.toml | NAME] [--out DIR] [--quiet] [--no-gif] [--tuned [--settling-s S]]``
    Fly the scenario with hand-position tracking, hand-position path following and ILOS from
    the same state (:func:`handpos.compare`); with ``--tuned``, each with the gains
    ``handpos tune`` gives for one specification (the same dominant poles); write
    ``comparison.csv``, ``comparison.json``, the figures and ``compare.gif`` to DIR (default ``./handpos-out/<name>-compare``) and
    print the table.
``handpos sweep SWEEP.toml [--out DIR] [--workers N] [--scheduler ADDRESS] [--quiet] [--keep-cache] [--metric NAME] [--window-fraction F] [--position-tolerance-m M] [--heading-tolerance-deg D] [--yaw-rate-tolerance-deg-s R]``
    Run a Monte-Carlo sweep of a base scenario (:mod:`handpos.sweeps`): write ``runs.csv``
    (``runs.parquet`` with pyarrow), ``summary.json`` and the figures to DIR (default
    ``./handpos-out/sweeps/<file name>``) and print a summary table and the time it took.
    Locally on N threads (default: every core), or as Dask tasks on the scheduler at ADDRESS.
    Ctrl-C keeps the finished runs in DIR/.handpos-sweep/ (the resume store); the same command
    with the same DIR resumes, and a sweep that completes removes the store unless
    ``--keep-cache``. The tolerance options replace the sweep file's ``[criterion]`` keys of the
    same names, ``--metric`` its ``[figures] metric``.
``handpos scenarios``
    List the scenarios shipped with the package (a NAME ``run`` and ``check`` take) and their
    descriptions.
``handpos schema``
    Print the JSON Schema of scenario files (the package's ``scenario.schema.json``).

SCENARIO is a file, or the name of a shipped scenario (``paper``); a file of that name wins.

Exit codes: 0 success; 1 a condition fails (``check``, ``run --strict``), the run did not
converge (``run --strict``) or the results cannot be written (checked before the run starts);
2 bad scenario or sweep file or command line; 3 the run diverged (partial data written); 130
interrupted (Ctrl-C); 141 stdout was closed early (``handpos check | head``): 128 + SIGPIPE,
what a shell reports for a program that a closed pipe stops, printed without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, cast

import handpos
from handpos._format import leg_name as _leg_name
from handpos._format import run_table
from handpos._format import number as _number
from handpos._format import table as _table
from handpos._format import tidy as _tidy
from handpos._format import time_text as _time
from handpos._format import verdict_line as _verdict_line
from handpos.result import report_json
from handpos.scenario import Scenario, ScenarioError, json_schema_text, shipped_scenarios

__all__ = ["main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_SCENARIO = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE (13), as a shell reports a program stopped by a closed pipe

PROGRESS_AFTER_S = 0.5  # show progress only for runs that take longer than this


def _error(message: str) -> None:
    print(f"handpos: error: {_tidy(message)}", file=sys.stderr)


def _warn(message: str) -> None:
    print(f"handpos: warning: {_tidy(message)}", file=sys.stderr)


def _safe_dir_name(name: str) -> str:
    """Scenario name turned into one safe path component."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")
    return cleaned or "scenario"


class OutputError(Exception):
    """The output folder of ``run`` is unusable; the message names it and why."""


def _prepare_out_dir(out_dir: Path) -> None:
    """Make sure the results can be written to ``out_dir`` before anything is simulated:
    it must be a folder (it is created, with its parents, if missing) in which a file can be
    created. Raises :class:`OutputError` otherwise."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"--out {out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except FileExistsError:  # a parent is a file, or a dangling symbolic link
        raise OutputError(f"--out {out_dir}: cannot create the folder: a part of the path "
                          "exists and is not a folder") from None
    except OSError as err:
        raise OutputError(f"--out {out_dir}: cannot create the folder: "
                          f"{err.strerror or err}") from err
    try:  # permissions, a read-only file system, ... : only a real file creation tells
        with tempfile.TemporaryFile(dir=out_dir):
            pass
    except OSError as err:
        raise OutputError(f"--out {out_dir}: cannot write in the folder: "
                          f"{err.strerror or err}") from err


def _other_run(out_dir: Path, name: str) -> str | None:
    """Why ``out_dir`` holds the results of something else than scenario ``name`` (its
    summary.json names another scenario, or is not a run's), else None (no summary.json, or
    the same scenario's, which a rerun replaces)."""
    summary = out_dir / "summary.json"
    if not summary.is_file():
        return None
    try:
        held = json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return f"{summary} is not the summary of a handpos run"
    other = held.get("name") if isinstance(held, dict) else None
    if not isinstance(other, str) or "steps" not in held:
        return f"{summary} is not the summary of a handpos run"
    if other != name:
        return f"it holds the run of another scenario, {other!r} ({summary})"
    return None


def _load(path: str | None, record_every: int | None = None) -> Scenario:
    if path is None:
        return Scenario.paper(record_every=record_every)
    scenario = Scenario.from_name(path, record_every=record_every)
    for warning in unit_warnings(scenario):
        _warn(warning)
    return scenario


RADIAN_LIMIT = 1.6
"""A ``*_deg`` pair or list whose values are all below this in magnitude (and not all 0)
reads as radians (pi/2 = 1.571): rudder limits of +-0.52 deg are +-30 deg in radians."""
_RADIAN_CONSTANTS = {"pi/4": math.pi / 4, "pi/2": math.pi / 2, "3 pi/4": 3 * math.pi / 4,
                     "pi": math.pi, "3 pi/2": 1.5 * math.pi, "2 pi": 2 * math.pi}


def unit_warnings(scenario: Scenario) -> list[str]:
    """Keys in degrees whose values look like radians: a list of ``*_deg`` values all below
    :data:`RADIAN_LIMIT` in magnitude and not all 0 (``[actuators] rudder_deg = [-0.52,
    0.52]``), or a single angle within 0.005 of pi/4, pi/2, ..., 2 pi and not a whole number
    of degrees (``course_deg = 1.5708``). A warning, not an error: such values can be meant."""
    found = []
    for table, values in scenario.to_dict().items():
        if not isinstance(values, dict):
            continue
        for key, value in values.items():
            if not (key.endswith("_deg") or key.endswith("_deg_s")):
                continue
            where = f"[{table}] {key} = {value!r}"
            if isinstance(value, list) and value:
                numbers = [abs(float(v)) for v in value]
                if all(v < RADIAN_LIMIT for v in numbers) and any(v > 0 for v in numbers):
                    found.append(f"{where}: these look like radians (all below {RADIAN_LIMIT} "
                                 "in magnitude) but the key is in degrees; as radians they "
                                 f"would be {[round(math.degrees(float(v)), 3) for v in value]} "
                                 "deg")
            elif isinstance(value, (int, float)) and float(value) != round(float(value)):
                for name, constant in _RADIAN_CONSTANTS.items():
                    if abs(abs(float(value)) - constant) < 0.005:
                        found.append(f"{where}: looks like radians ({name}) but the key is "
                                     "in degrees; as radians it would be "
                                     f"{round(math.degrees(float(value)), 3)} deg")
    return found


def _option_number(text: str, ok: Callable[[float], bool], expected: str) -> float:
    """An option's number, if ``ok(value)``; else an argparse error saying what it expects
    (NaN, which nothing accepts, for text that is no number)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not ok(value):
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return value


def _positive(text: str) -> float:
    """A tolerance's value: a finite number > 0, else an error naming it."""
    return _option_number(text, lambda v: math.isfinite(v) and v > 0, "a number > 0")


def _fraction(text: str) -> float:
    """``--window-fraction``'s value: a number in (0, 1], else an error naming it."""
    return _option_number(text, lambda v: 0 < v <= 1, "a number in (0, 1]")


def _whole_number(text: str) -> int:
    """``--record-every``'s (and ``--workers``') value: a whole number >= 1, else an error
    naming it."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


ILOS_THEOREM = "the ILOS theorem (Borhaug et al. CDC 2008, Caharija et al. TCST 2016)"
ILOS_NOTE = ("the ILOS conditions are sufficient, not necessary; the constants of the "
             "ilos_lookahead bound are as recalled from Caharija et al. 2016 / Borhaug et al. "
             "2008, and could not be checked against the printed theorem here (docs/ERRATA.md)")


def _theorem(scenario: Scenario) -> str:
    if scenario.controller.mode == "ilos":
        return ILOS_THEOREM
    return "Corollary 1" if scenario.controller.mode == "path_following" else "Theorem 1"


def _failed_conditions(report: Any) -> list[dict[str, Any]]:
    return [dict(c) for c in report["conditions"] if not c["holds"]]


def _leg_report(condition: Mapping[str, Any], report: Any) -> Any:
    """The report of the leg a waypoint path's condition is of (its ``leg``), else ``report``."""
    leg = condition.get("leg")
    legs = report.get("legs") or []
    if leg is None or not 0 <= int(leg) < len(legs):
        return report
    return {**report, **legs[int(leg)]}


def _of_leg(condition: Mapping[str, Any], report: Any) -> str:
    """`` on leg 2 of 4`` for a waypoint path's condition, else nothing."""
    leg = condition.get("leg")
    if leg is None:
        return ""
    return " on " + _leg_name(int(leg), len(report.get("legs") or []) or None)


def _hint(condition: Mapping[str, Any], report: Any) -> str:
    """What a user can do about a failed condition, where the report knows."""
    report = _leg_report(condition, report)
    name = str(condition["name"])
    if name in ("eq13_speed", "eq35_speed"):
        text = (f"{condition['equation']} is sufficient, not necessary (the run may converge "
                "all the same); ")
        top = report.get("eq13_max_speed_m_s")
        cross = report.get("eq13_max_cross_current_m_s")
        if top is not None:
            return text + f"it holds in this current for u_d < {_number(top, '.4g')} m/s"
        if cross is not None:
            return text + ("no speed u_d makes it hold in this current: it needs the current "
                           f"across the line below Y2/Y1 = {_number(cross, '.4g')} m/s")
        return text + "no speed u_d makes it hold (Y2/Y1 is not positive: Assumption 6)"
    if name.startswith("ilos_"):
        return "the ILOS conditions are sufficient, not necessary (the run may converge all the same)"
    if name.startswith("sampled_"):
        dt = report.get("largest_stable_dt_s")
        if dt is not None:
            return ("the sampled loop needs a shorter step: the sampled conditions hold for "
                    f"dt < {_number(dt, '.4g')} s")
        return "no step makes the sampled loop stable with these gains"
    if name.startswith("preflight_"):
        seen = report.get("preflight") or {}
        if name == "preflight_envelope" and seen.get("left_envelope"):
            step, t_s, what, value = seen["left_envelope"]
            return (f"the start flown on its own left the envelope at step {step} "
                    f"(t = {_number(t_s, '.6g')} s): {what} = {_number(value, '.4g')}; "
                    "a run from this start diverges: shorten dt, lengthen l or soften the gains")
        if name == "preflight_inputs":
            return (f"the {seen.get('switching_input') or 'input'} switched between its limits "
                    f"{seen.get('limit_switches')} times in the second half of the "
                    f"{_number(seen.get('duration_s'), '.4g')} s flown: a limit cycle "
                    "(shorten dt, soften the gains, or filter the navigation noise)")
    return ""


def _describe_failure(condition: Mapping[str, Any], report: Any) -> str:
    hint = _hint(condition, report)
    return (
        f"condition {condition['name']} [{condition['equation']}] does not hold"
        f"{_of_leg(condition, report)}: "
        f"{condition['description']}; value {_number(condition['value'])}, "
        f"bound {_number(condition['bound'])}" + (f". {hint}" if hint else "")
    )


class _Progress:
    """``progress(fraction)`` callback: a self-erasing percentage on a terminal's stderr,
    shown only once the run has taken longer than PROGRESS_AFTER_S."""

    def __init__(self, label: str, stream: IO[str]) -> None:
        self._label = label
        self._stream = stream
        self._start = time.monotonic()
        self._width = 0
        self._enabled = stream.isatty()

    def __call__(self, fraction: float) -> None:
        if not self._enabled or time.monotonic() - self._start < PROGRESS_AFTER_S:
            return
        text = f"\r{self._label}: {fraction:4.0%}"
        self._width = max(self._width, len(text))
        self._stream.write(text)
        self._stream.flush()

    def close(self) -> None:
        if self._width:
            self._stream.write("\r" + " " * self._width + "\r")
            self._stream.flush()


def _cmd_run(args: argparse.Namespace) -> int:
    scenario = _load(args.scenario, args.record_every)
    report = scenario.check()
    failed = _failed_conditions(report)
    for condition in failed:
        _warn(_describe_failure(condition, report))
    if failed and args.strict:
        _error(f"refusing to run: {len(failed)} condition(s) fail (--strict)")
        return EXIT_FAILED
    out_dir = Path(args.out) if args.out is not None else (
        Path("handpos-out") / _safe_dir_name(scenario.name)
    )
    other = None if args.force else _other_run(out_dir, scenario.name)
    if other is not None:
        _error(f"--out {out_dir}: {other}; not overwriting it with {scenario.name!r}: give "
               "another --out, or --force to overwrite")
        return EXIT_FAILED
    try:
        _prepare_out_dir(out_dir)  # before the run, not after minutes of it
    except OutputError as err:
        _error(str(err))
        return EXIT_FAILED
    progress = None if args.quiet else _Progress(f"handpos: running {scenario.name}", sys.stderr)
    try:
        result = scenario.run(progress=progress)
    finally:
        if progress is not None:
            progress.close()
    if result.interrupted:
        # Said before the write, which a second Ctrl-C stops (the previous files then stay).
        _error(f"{result.error}: writing the {len(result)} samples recorded so far to {out_dir} "
               "(Ctrl-C again leaves the files there as they were)")
    try:
        written = result.write(out_dir)
    except OSError as err:
        _error(f"cannot write the results to {out_dir}: {err}")
        return EXIT_FAILED
    if not args.quiet:
        print("\n".join(run_table(result.summary)))
        print(f"wrote {', '.join(p.name for p in written)} to {out_dir}")
    if result.diverged:
        summary = result.summary
        where = summary.get("divergence") or {}
        # The native message already says where: "run diverged at step N (t = T s): ...".
        reason = result.error or (f"run diverged at step {where.get('step', '?')} "
                                  f"(t = {_time(where.get('t_s'))} s)")
        _error(f"{reason}; partial data written to {out_dir}")
        return EXIT_DIVERGED
    if result.interrupted:
        _error(f"{result.error}; partial data written to {out_dir}")
        return EXIT_INTERRUPTED
    if result.converged is False:
        if args.strict:
            _error(f"the run did not converge (--strict): {_verdict_line(result.summary)}")
            return EXIT_FAILED
        if args.quiet:
            _warn(f"the run did not converge: {_verdict_line(result.summary)}")
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    scenario = _load(args.scenario)
    report = scenario.check()
    if args.json:  # for a tool: the report as summary.json holds it, nothing else on stdout
        print(json.dumps(report_json(report), indent=2, allow_nan=False))
        return EXIT_FAILED if _failed_conditions(report) else EXIT_OK
    print(f"{scenario.name} ({scenario.controller.mode}): conditions of {_theorem(scenario)}")
    rows = [["condition", "paper", "value", "bound", "holds", "requirement"]]
    for c in report["conditions"]:
        on_leg = f" (leg {c['leg']})" if "leg" in c and not c["holds"] else ""
        turn = cast(Mapping[str, Any], c)
        if "piece" in turn:  # a turn condition of a curved path: the piece it is shown for
            on_leg = f" ({turn['piece_kind']} {turn['piece']}, s = {_number(turn['s_start_m'])} m)"
        rows.append([
            str(c["name"]) + on_leg, str(c["equation"]), _number(c["value"]), _number(c["bound"]),
            "yes" if c["holds"] else "NO", str(c["description"]),
        ])
    for line in _table(rows, [False, False, True, True, False, False]):
        print("  " + line)
    legs = report.get("legs") or []
    if len(legs) > 1 or any("leg" in c for c in report["conditions"]):
        # A waypoint path: each condition above is the one of the first leg it fails on.
        print("per leg (the table: each condition on the first leg it fails on, else leg 0):")
        for entry in legs:
            failing = [str(c["name"]) for c in entry["conditions"] if not c["holds"]]
            verdict = (f"{len(failing)} of {len(entry['conditions'])} conditions do not hold "
                       f"({', '.join(failing)})" if failing else
                       f"all {len(entry['conditions'])} conditions hold")
            start, end = entry["start_m"], entry["end_m"]
            print(f"  {_leg_name(int(entry['leg']), len(legs))}: ({_number(start[0])}, "
                  f"{_number(start[1])}) -> ({_number(end[0])}, {_number(end[1])}) m, course "
                  f"{_number(entry['course_deg'])} deg, u_d {_number(entry['speed_m_s'])} m/s: "
                  f"{verdict}")
            print("    predicted steady state: "
                  f"{_steady_text(entry['steady_state'], entry['conditions'])}")
    elif "turns" in report:
        # A curved path: the theorem's conditions and this state are of its tangent at the
        # start; each turn condition is shown on the first piece it fails on, else the
        # tightest, and a run is judged against the quasi-steady state along the path.
        print("predicted steady state on the path's tangent at the start: "
              f"{_steady_text(report['steady_state'], report['conditions'])}")
        turns = cast(Mapping[str, Any], report)["turns"]
        pieces = len({t["piece"] for t in turns})
        if not turns:
            print(f"turn conditions: {cast(Mapping[str, Any], report).get('turns_note', 'none')}")
        else:
            print(f"turn conditions: {len(turns)} ({len(turns) // max(pieces, 1)} on each of the "
                  f"path's {pieces} pieces), each shown above on the first piece it fails on, "
                  "else the tightest; on the curve the heading turns with the path (the verdict "
                  "compares it with the quasi-steady state there)")
    else:
        print("predicted steady state: "
              f"{_steady_text(report['steady_state'], report['conditions'])}")
    if scenario.controller.mode == "ilos":
        print(f"note: {ILOS_NOTE}")
    failed = _failed_conditions(report)
    for condition in failed:
        hint = _hint(condition, report)
        if hint:
            print(f"{condition['name']}{_of_leg(condition, report)}: {hint}")
    if failed:
        print(f"{len(failed)} of {len(rows) - 1} conditions do not hold")
        return EXIT_FAILED
    print(f"all {len(rows) - 1} conditions hold")
    return EXIT_OK


def _steady_text(steady: Mapping[str, Any], conditions: Sequence[Mapping[str, Any]]) -> str:
    """The predicted steady state in words; the thrust is the model's, and the plant's too
    when the steady-thrust condition computed it from the plant's drag."""
    thrust = f"thrust {_number(steady['thrust_N'])} N"
    plant = next((c for c in conditions if c["name"] == "steady_thrust_within_limits"
                  and "plant's" in str(c["description"])), None)
    if plant is not None and not math.isclose(plant["value"], steady["thrust_N"], rel_tol=1e-9):
        thrust += f" (the model's; the plant's {_number(plant['value'])} N)"
    return (
        f"heading {_number(math.degrees(steady['heading_rad']))} deg "
        f"(crab angle {_number(math.degrees(steady['crab_angle_rad']))} deg to the line), "
        f"relative speed {_number(steady['relative_speed_m_s'])} m/s, {thrust}, "
        f"rudder {_number(math.degrees(steady['rudder_rad']))} deg"
    )


def _cmd_scenarios(args: argparse.Namespace) -> int:
    shipped = shipped_scenarios()
    width = max((len(name) for name in shipped), default=0)
    for name, description in shipped.items():
        line = description.splitlines()[0] if description.strip() else ""
        print(f"{name:<{width}}  {line}".rstrip())
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    sys.stdout.write(json_schema_text())
    return EXIT_OK


# ------------------------------------------------------------------------------ compare
def _cmd_compare(args: argparse.Namespace) -> int:
    """``handpos compare``: exit 0 when the three runs are written (a run that diverges or
    does not converge is a row of the table, said on stderr), 1 when the output cannot be
    written, 2 for a bad scenario, 130 on Ctrl-C."""
    from handpos.comparison import compare

    scenario = _load(args.scenario)
    if args.settling_s is not None and not args.tuned:
        _error("--settling-s: only with --tuned (the specification the gains are tuned to)")
        return EXIT_BAD_SCENARIO
    if args.tuned:
        from handpos.tuning import tune

        scenario = tune(scenario, settling_s=args.settling_s, verify=False).scenario
        if not args.quiet:
            print(f"gains from handpos tune{'' if args.settling_s is None else f' --settling-s {args.settling_s:g}'}"
                  f" (the [compare] table of {scenario.name})")
    out_dir = Path(args.out) if args.out is not None else (
        Path("handpos-out") / f"{_safe_dir_name(scenario.name)}-compare")
    try:
        _prepare_out_dir(out_dir)
    except OutputError as err:
        _error(str(err))
        return EXIT_FAILED
    shown: dict[str, _Progress] = {}

    def progress(name: str, fraction: float) -> None:
        if args.quiet:
            return
        if name not in shown:
            for earlier in shown.values():
                earlier.close()
            shown[name] = _Progress(f"handpos: flying {scenario.name} with {name}", sys.stderr)
        shown[name](fraction)

    try:
        comparison = compare(scenario, progress=progress)
    except KeyboardInterrupt as err:
        _error(f"interrupted ({err}): nothing written")
        return EXIT_INTERRUPTED
    finally:
        for bar in shown.values():
            bar.close()
    try:
        written = comparison.write(out_dir, gif=not args.no_gif)
    except OSError as err:
        _error(f"cannot write the comparison to {out_dir}: {err}")
        return EXIT_FAILED
    for name, result in comparison.results.items():
        if result.diverged:
            _warn(f"{name}: {result.error}")
    if not args.quiet:
        print(comparison.table())
        print(f"wrote {', '.join(p.name for p in written)} to {out_dir}")
    return EXIT_OK


def _add_compare(commands: Any) -> None:
    compare = commands.add_parser(
        "compare", help="fly a scenario with hand-position tracking, hand-position path "
        "following and ILOS, and write a table and figures of which does better")
    compare.add_argument("scenario", nargs="?", metavar="SCENARIO",
                         help="scenario file, or the name of a shipped scenario (default: "
                         "paper); its [compare] table sets the three controllers' gains")
    compare.add_argument("--out", metavar="DIR",
                         help="output folder (default: ./handpos-out/<name>-compare)")
    compare.add_argument("--quiet", action="store_true",
                         help="print only warnings and errors")
    compare.add_argument("--no-gif", action="store_true",
                         help="skip the animation (compare.gif), the slowest file to write")
    compare.add_argument("--tuned", action="store_true",
                         help="fly the three controllers with the gains handpos tune gives for "
                         "one specification, instead of the scenario's")
    compare.add_argument("--settling-s", type=_positive, metavar="S",
                         help="with --tuned: the settling time asked (handpos tune --settling-s)")
    compare.set_defaults(handler=_cmd_compare)


# ------------------------------------------------------------------------------ tune
def _cmd_tune(args: argparse.Namespace) -> int:
    """``handpos tune``: exit 0 when the tuned scenario converges from its own start, 1 when it
    does not or the output cannot be written, 2 for a bad scenario or a specification no gains
    can meet."""
    from handpos import tuning

    scenario = _load(args.scenario)
    stem = _safe_dir_name(scenario.name)
    out_file = Path(args.out) if args.out is not None else Path(f"{stem}-tuned.toml")
    report_dir = Path(args.report) if args.report is not None else (
        Path("handpos-out") / f"{stem}-tune")
    if out_file.is_dir():
        _error(f"--out {out_file}: is a folder, not a scenario file")
        return EXIT_FAILED
    if out_file.exists() and not args.force:
        _error(f"--out {out_file}: exists (--force overwrites it)")
        return EXIT_FAILED
    try:
        _prepare_out_dir(report_dir)
        _prepare_out_dir(out_file.parent if str(out_file.parent) else Path("."))
    except OutputError as err:
        _error(str(err))
        return EXIT_FAILED
    bar = None if args.quiet else _Progress(f"handpos: verifying {scenario.name}", sys.stderr)

    def progress(name: str, done: int, total: int) -> None:
        if bar is not None:
            bar((done + (total if name == "after" else 0)) / (2 * total))

    started = time.monotonic()
    try:
        result = tuning.tune(scenario, settling_s=args.settling_s, verify=not args.no_verify,
                             headings=args.headings, positions=args.positions,
                             radius_m=args.radius_m, workers=args.workers, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.monotonic() - started
    command = "handpos tune " + " ".join(
        [args.scenario or "paper"]
        + ([f"--settling-s {args.settling_s:g}"] if args.settling_s is not None else []))
    try:
        from handpos._atomic import atomic_write_text

        atomic_write_text(out_file, result.toml_text(command))
        written = tuning.write_report(result, report_dir)
    except OSError as err:
        _error(f"cannot write the results: {err}")
        return EXIT_FAILED
    for line in result.limited_by:
        _warn(line)
    for name in result.vessel_conditions:
        _warn(f"{name} fails whatever the gains (it is of the vessel, the speed and the "
              "current): handpos check says more")
    if not args.quiet:
        print(f"{scenario.name}: gains by pole placement (handpos.tuning), "
              f"w = {result.designs['along'].omega_rad_s:.4g} rad/s, zeta = "
              f"{result.designs['along'].zeta:g}; fast poles "
              f"{result.designs['along'].a_1_s:.4g} 1/s along ({result.designs['along'].binding}), "
              f"{result.designs['cross'].a_1_s:.4g} 1/s across ({result.designs['cross'].binding})")
        print("\n".join(result.table()))
        print(f"tuned in {elapsed:.1f} s; wrote {out_file} and "
              f"{', '.join(p.name for p in written)} to {report_dir}")
    return EXIT_OK if result.own_run["after"]["converged"] else EXIT_FAILED


def _add_tune(commands: Any) -> None:
    tune = commands.add_parser(
        "tune", help="choose the gains for the scenario's vessel, rate, actuators, current and "
        "noise by pole placement, verified by a sweep of starts")
    tune.add_argument("scenario", nargs="?", metavar="SCENARIO",
                      help="scenario file, or the name of a shipped scenario (default: paper)")
    tune.add_argument("--settling-s", type=_positive, metavar="S",
                      help="settling time asked of the run from the scenario's start (default: "
                      "at least as fast as its own gains)")
    tune.add_argument("--out", metavar="FILE",
                      help="the tuned scenario file (default: ./<name>-tuned.toml)")
    tune.add_argument("--report", metavar="DIR",
                      help="folder of tune.json and the figures (default: "
                      "./handpos-out/<name>-tune)")
    tune.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    tune.add_argument("--headings", type=_whole_number, default=12, metavar="N",
                      help="initial headings of the verification sweep, all around (default 12)")
    tune.add_argument("--positions", type=_whole_number, default=8, metavar="N",
                      help="hand positions per heading, uniform in a disk (default 8)")
    tune.add_argument("--radius-m", type=_positive, metavar="R",
                      help="radius of the disk of starts (default: 50 m, or 1.2 times the "
                      "start's distance to the reference if larger)")
    tune.add_argument("--no-verify", action="store_true",
                      help="skip the verification sweep (the own start is still flown)")
    tune.add_argument("--workers", type=_whole_number, metavar="N",
                      help="threads of the verification sweep (default: every core)")
    tune.add_argument("--quiet", action="store_true", help="print only warnings and errors")
    tune.set_defaults(handler=_cmd_tune)


def _sweep_table(result: Any) -> list[str]:
    """The table ``handpos sweep`` prints at the end."""
    summary = result.summary
    finished, runs = summary["finished"], summary["runs"]
    fraction = summary["fraction_converged"]
    rows = [["runs", f"{finished} of {runs}" if finished != runs else str(runs)],
            ["converged", f"{summary['converged']} ({_number(100 * fraction, '.4g')} %)"
             if fraction is not None else "n/a"],
            ["diverged", str(summary["diverged"])]]
    settle = summary.get("settling_time_s")
    if settle:
        rows.append(["settling time [s]", f"median {_number(settle['p50'], '.4g')}, 5-95 % "
                     f"{_number(settle['p5'], '.4g')} to {_number(settle['p95'], '.4g')}, "
                     f"max {_number(settle['max'], '.4g')}"])
    peaks = summary.get("peaks") or {}
    for key, label in (("max_abs_thrust_n", "peak |thrust| [N]"),
                       ("max_abs_rudder_deg", "peak |rudder| [deg]")):
        if key in peaks:
            p = peaks[key]
            rows.append([label, f"median {_number(p['p50'], '.4g')}, 95 % "
                         f"{_number(p['p95'], '.4g')}, max {_number(p['max'], '.4g')}"])
    condition = summary.get("condition_13")
    if condition:
        rows.append(["(13) holds", f"{condition['runs_where_it_holds']} runs, "
                     f"{condition['converged_where_it_holds']} converged; fails: "
                     f"{condition['runs_where_it_fails']} runs, "
                     f"{condition['converged_where_it_fails']} converged"])
    for key, info in summary["keys"].items():
        ranges = info["converged_ranges"]
        if info["every_run_converged"]:
            where = "every run converged"
        elif ranges:
            where = "all converged over " + ", ".join(
                f"[{_number(a, '.4g')}, {_number(b, '.4g')}]" for a, b in ranges[:4]) + (
                " ..." if len(ranges) > 4 else "")
        else:
            where = "no value at which all converged"
        rows.append([key, f"{_number(info['min'], '.4g')} to {_number(info['max'], '.4g')} "
                     f"({info['distinct']} values): {where}"])
    from handpos.sweeps import rate

    ran, steps_per_s = rate(result)
    if result.elapsed_s > 0:  # printed, not in summary.json (which the same sweep reproduces)
        text = f"{_number(result.elapsed_s, '.3g')} s for {ran} runs"
        if steps_per_s is not None:
            text += (f" ({_number(ran / result.elapsed_s, '.3g')} runs/s, "
                     f"{_number(steps_per_s / 1e6, '.3g')} million vehicle-steps/s)")
        if result.resumed:
            text += f"; {result.resumed} resumed from the output folder"
        rows.append(["time", text])
    return _table(rows, [False, False])


def _cmd_sweep(args: argparse.Namespace) -> int:
    from handpos import sweeps

    spec = sweeps.load_sweep(args.sweep)
    out_dir = Path(args.out) if args.out is not None else (
        Path("handpos-out") / "sweeps" / _safe_dir_name(Path(args.sweep).stem))
    try:
        _prepare_out_dir(out_dir)
    except OutputError as err:
        _error(str(err))
        return EXIT_FAILED
    try:
        result = sweeps.sweep(spec, workers=args.workers, scheduler=args.scheduler, out=out_dir,
                              quiet=args.quiet, keep_cache=args.keep_cache, metric=args.metric,
                              window_fraction=args.window_fraction,
                              position_tolerance_m=args.position_tolerance_m,
                              heading_tolerance_deg=args.heading_tolerance_deg,
                              yaw_rate_tolerance_deg_s=args.yaw_rate_tolerance_deg_s)
    except KeyboardInterrupt as err:
        partial = getattr(err, "partial", None)
        done = len(partial) if partial is not None else 0
        _error(f"interrupted: {done} of {spec.runs} runs finished, kept in {out_dir} (the same "
               "command resumes)")
        return EXIT_INTERRUPTED
    except OSError as err:
        _error(f"cannot write the results to {out_dir}: {err}")
        return EXIT_FAILED
    if not args.quiet:
        print("\n".join(_sweep_table(result)))
        print(f"wrote {', '.join(p.name for p in result.written)} to {out_dir}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handpos",
        description="Hand-position trajectory tracking of under-actuated marine vehicles "
        "(Paliotta, Lefeber, Pettersen, CDC 2016).",
        epilog="Exit codes: 0 ok, 1 a condition fails, the run did not converge (--strict) or "
        "output cannot be written, "
        "2 bad scenario, 3 diverged, 130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"handpos {handpos.__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="simulate a scenario and write results and figures")
    run.add_argument("scenario", nargs="?", metavar="SCENARIO",
                     help="scenario file, or the name of a shipped scenario (handpos "
                     "scenarios lists them; default: paper, the paper's case study)")
    run.add_argument("--out", metavar="DIR",
                     help="output folder (default: ./handpos-out/<name>)")
    run.add_argument("--strict", action="store_true",
                     help="refuse to run when a condition of Theorem 1 (Corollary 1 for path "
                     "following) fails, and exit 1 when the run does not converge")
    run.add_argument("--quiet", action="store_true",
                     help="print only warnings and errors")
    run.add_argument("--force", action="store_true",
                     help="write into --out even when it holds another scenario's run")
    run.add_argument("--record-every", type=_whole_number, metavar="N",
                     help="record every N-th step and the last (overrides [simulation] "
                     "record_every; default 1), for long runs")
    run.set_defaults(handler=_cmd_run)

    check = commands.add_parser("check", help="print the conditions of Theorem 1 (Corollary 1 for "
                                "path following)")
    check.add_argument("scenario", nargs="?", metavar="SCENARIO",
                       help="scenario file, or the name of a shipped scenario (default: paper)")
    check.add_argument("--json", action="store_true",
                       help="print the condition report as JSON (summary.json's \"report\"), "
                       "and nothing else")
    check.set_defaults(handler=_cmd_check)

    sweep = commands.add_parser("sweep", help="run a Monte-Carlo sweep of a scenario (locally or "
                                "on a Dask cluster) and write its table, summary and figures")
    sweep.add_argument("sweep", metavar="SWEEP.toml", help="sweep file: a base scenario and the "
                       "keys to vary (README.md, Monte-Carlo sweeps)")
    sweep.add_argument("--out", metavar="DIR", help="output folder; the same DIR resumes an "
                       "interrupted sweep (default: ./handpos-out/sweeps/<file name>)")
    sweep.add_argument("--workers", type=_whole_number, metavar="N",
                       help="threads of the local batch runs (default: every core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the chunks as tasks on this Dask scheduler (tcp://HOST:PORT; "
                       "needs pip install 'handpos[dask]')")
    sweep.add_argument("--quiet", action="store_true",
                       help="no progress bar and no table; only warnings and errors")
    sweep.add_argument("--keep-cache", action="store_true",
                       help="keep DIR/.handpos-sweep/, the resume store of finished chunks, "
                       "after the sweep completes (default: removed)")
    from handpos._sweep_spec import METRICS

    sweep.add_argument("--metric", choices=list(METRICS), metavar="NAME",
                       help="what the region-of-attraction map shows (replaces [figures] "
                       "metric): " + ", ".join(METRICS))
    criterion = sweep.add_argument_group(
        "convergence criterion", "replace the sweep file's [criterion] keys of the same names "
        "(default: the file's, else 0.1, 0.1 m, 1 deg, 0.5 deg/s)")
    criterion.add_argument("--window-fraction", type=_fraction, metavar="F",
                           help="the last part of each run that is judged, in (0, 1]")
    criterion.add_argument("--position-tolerance-m", type=_positive, metavar="M",
                           help="largest position error in the window (m)")
    criterion.add_argument("--heading-tolerance-deg", type=_positive, metavar="D",
                           help="largest heading error in the window (deg)")
    criterion.add_argument("--yaw-rate-tolerance-deg-s", type=_positive, metavar="R",
                           help="largest |yaw rate| in the window (deg/s)")
    sweep.set_defaults(handler=_cmd_sweep)

    listing = commands.add_parser("scenarios", help="list the shipped scenarios, which run and "
                                  "check take by name")
    listing.set_defaults(handler=_cmd_scenarios)
    schema = commands.add_parser("schema", help="print the JSON Schema of scenario files, for "
                                 "editors that validate TOML (taplo, Even Better TOML)")
    schema.set_defaults(handler=_cmd_schema)
    _add_compare(commands)
    _add_tune(commands)
    return parser


def _stdout_closed() -> int:
    """stdout's reader went away (``handpos check | head -n 1``): send whatever Python still
    holds for stdout to /dev/null, so that the flush at exit cannot raise again, and exit
    with EXIT_BROKEN_PIPE, silently, as a program stopped by SIGPIPE does (the recipe of the
    Python docs, "Note on SIGPIPE")."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (tests, embedding)
        pass
    return EXIT_BROKEN_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args.handler(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
    except BrokenPipeError:
        return _stdout_closed()
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED
    except ScenarioError as err:
        _error(str(err))
        return EXIT_BAD_SCENARIO
    except handpos.HandposError as err:
        _error(str(err))
        return EXIT_FAILED
    return code
