"""What a sweep writes: the table (``runs.csv``, ``runs.parquet``), ``summary.json`` and the
figures (:mod:`handpos.sweep_plots`), from the rows the batch engine gave."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from handpos._atomic import atomic_open, atomic_write_bytes, atomic_write_text, remove_stale_temps
from handpos._sweep_spec import CONDITION_COLUMN, Builder, SweepResult, SweepSpec, Table, \
    condition_columns
from handpos.result import to_json_safe

__all__ = ["assemble", "condition_13", "converged_ranges", "summarise", "write", "write_csv"]

PERCENTILES = (5, 25, 50, 75, 95)
# What the run's parameters are, for (13): every varied key but the initial state and the
# noise (memoised on them: a grid gives one check per distinct value).
_NOT_PARAMETERS = ("initial.", "noise.")


def condition_13(spec: SweepSpec, values: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """Whether (13) of Theorem 1 holds, run by run (``controller.check``'s report, once per
    distinct set of parameters), or None when the sweep does not vary a key of (13) or flies
    ILOS (whose report has no (13))."""
    if not condition_columns(spec):
        return None
    parameters = [n for n in spec.varied if not n.startswith(_NOT_PARAMETERS)]
    builder = Builder(spec.base, spec.base_scenario.source)
    memo: dict[tuple[float, ...], bool] = {}
    count = len(values["run"])
    out = np.zeros(count, dtype=bool)
    for row in range(count):
        key = tuple(float(values[n][row]) for n in parameters)
        if key not in memo:
            assign = {n: (spec.targets[n], key[i]) for i, n in enumerate(parameters)}
            scenario = builder.scenario(assign, f"run {int(values['run'][row])}")
            report = scenario.check()
            speed = [c["holds"] for c in report["conditions"]
                     if c["name"] in ("eq13_speed", "eq35_speed")]
            if not speed:
                # An ILOS base: Theorem 1 is not its theorem, so there is no (13) to show.
                return None
            memo[key] = all(speed)
        out[row] = memo[key]
    return out


def assemble(spec: SweepSpec, rows: Table, values: Table) -> Table:
    """The table: ``run``, the varied values under their keys, the per-run seeds, (13) where
    the sweep varies its keys, then the batch engine's columns; sorted by run."""
    runs = rows["run"] if rows else np.empty(0, dtype=np.int64)
    table: Table = {"run": runs}
    for name in (*spec.varied, *spec.seeded):
        table[name] = values[name][runs]
    holds = condition_13(spec, table)
    if holds is not None:
        table[CONDITION_COLUMN] = holds
    for key, column in rows.items():
        if key != "run":
            table[key] = column
    return table


def converged_ranges(x: np.ndarray, converged: np.ndarray) -> list[list[float]]:
    """The ranges of ``x`` over which every run converged: the runs sorted by ``x``, equal
    values together, and the maximal stretches of values at which every run converged, as
    ``[first, last]``."""
    if not len(x):
        return []
    order = np.argsort(x, kind="stable")
    xs, ok = x[order], converged[order]
    distinct, start = np.unique(xs, return_index=True)
    good = np.logical_and.reduceat(ok, start)
    out: list[list[float]] = []
    begin: int | None = None
    for i, g in enumerate(good):
        if g and begin is None:
            begin = i
        if not g and begin is not None:
            out.append([float(distinct[begin]), float(distinct[i - 1])])
            begin = None
    if begin is not None:
        out.append([float(distinct[begin]), float(distinct[-1])])
    return out


def _count(table: Table, key: str) -> int | None:
    column = table.get(key)
    return None if column is None else int(np.count_nonzero(column))


def summarise(spec: SweepSpec, table: Table) -> dict[str, Any]:
    """summary.json's dict: what the runs gave (the criterion they were judged by is in
    ``spec``), the same for the same sweep whatever the machine, the time it took or how often
    it was interrupted: the timings are printed (``handpos sweep``), not written."""
    from handpos._handpos import __version__

    finished = len(table["run"])
    converged = np.asarray(table.get("converged", np.zeros(finished, bool)), dtype=bool)
    summary: dict[str, Any] = {
        "sweep": spec.source,
        "description": spec.model.description,
        "base": spec.model.base,
        "scenario": spec.base_scenario.name,
        "seed": spec.model.seed,
        "samples": spec.model.samples,
        "duration_s": spec.duration_s,
        "dt_s": spec.dt_s,
        "steps_per_run": spec.steps,
        "runs": spec.runs,
        "finished": finished,
        "complete": finished == spec.runs,
        "converged": int(np.count_nonzero(converged)),
        "fraction_converged": (float(np.count_nonzero(converged)) / finished) if finished
        else None,
        "diverged": _count(table, "diverged"),
    }
    failed = table.get("failed")
    if failed is not None:
        reasons, counts = np.unique(np.asarray(failed)[~converged], return_counts=True)
        summary["not_converged_because"] = {str(r): int(c) for r, c in zip(reasons, counts)}
    settle = np.asarray(table.get("settling_time_s", np.empty(0)), dtype=np.float64)
    settle = settle[converged & np.isfinite(settle)] if len(settle) else settle
    summary["settling_time_s"] = None if not len(settle) else {
        "runs": int(len(settle)),
        "min": float(settle.min()),
        **{f"p{p}": float(np.percentile(settle, p)) for p in PERCENTILES},
        "max": float(settle.max()),
    }
    # The inputs the runs asked for: the paper's case has no limits, and a bad start asks for a
    # lot (a column the engine does not give is left out).
    peaks: dict[str, Any] = {}
    for column, scale, name in (("max_abs_thrust_n", 1.0, "max_abs_thrust_n"),
                                ("max_abs_rudder_rad", 180.0 / np.pi, "max_abs_rudder_deg"),
                                ("saturated_time_s", 1.0, "saturated_time_s")):
        values = table.get(column)
        if values is not None and finished:
            finite = np.asarray(values, dtype=np.float64) * scale
            finite = finite[np.isfinite(finite)]
            if len(finite):
                peaks[name] = {"p50": float(np.median(finite)),
                               "p95": float(np.percentile(finite, 95)),
                               "max": float(finite.max())}
    summary["peaks"] = peaks
    keys: dict[str, Any] = {}
    for name in spec.varied:
        x = np.asarray(table[name], dtype=np.float64)
        axis = spec.model.vary[spec.axis_of(name)]
        keys[name] = {
            "kind": next(k for k in ("grid", "values", "uniform", "disk")
                         if getattr(axis, k) is not None),
            "min": float(x.min()) if len(x) else None,
            "max": float(x.max()) if len(x) else None,
            "distinct": int(len(np.unique(x))),
            "every_run_converged": bool(converged.all()) if finished else None,
            "converged_ranges": converged_ranges(x, converged),
        }
    summary["keys"] = keys
    holds = table.get(CONDITION_COLUMN)
    if holds is not None:
        holds = np.asarray(holds, dtype=bool)
        summary["condition_13"] = {
            "runs_where_it_holds": int(np.count_nonzero(holds)),
            "converged_where_it_holds": int(np.count_nonzero(holds & converged)),
            "runs_where_it_fails": int(np.count_nonzero(~holds)),
            "converged_where_it_fails": int(np.count_nonzero(~holds & converged)),
        }
    summary["spec"] = spec.model.model_dump(mode="json", exclude_none=True)
    summary["handpos_version"] = __version__
    summary["digest"] = spec.digest
    safe: dict[str, Any] = to_json_safe(summary)
    return safe


def _cells(column: np.ndarray) -> list[str]:
    if column.dtype == np.bool_:
        return ["true" if v else "false" for v in column.tolist()]
    if np.issubdtype(column.dtype, np.floating):
        return [repr(float(v)) for v in column.tolist()]
    return [str(v) for v in column.tolist()]


def write_csv(table: Table, path: Path) -> Path:
    """``runs.csv``: a header of the column names, one row per run; floats as ``repr`` writes
    them (they read back to the same float64; ``nan`` where there is none), booleans as
    ``true`` / ``false``."""
    names = list(table)
    cells = [_cells(np.asarray(table[n])) for n in names]
    with atomic_open(path) as handle:
        handle.write(",".join(names) + "\n")
        for row in zip(*cells):
            handle.write(",".join(row) + "\n")
    return path


def write_parquet(table: Table, path: Path) -> Path | None:
    """``runs.parquet`` when pyarrow is importable (the ``parquet`` extra), else None."""
    try:
        import pyarrow as pa  # type: ignore[import-untyped]
        import pyarrow.parquet as pq  # type: ignore[import-untyped]
    except ImportError:
        return None
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table({n: np.asarray(v) for n, v in table.items()}), sink)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())
    return path


def write(result: SweepResult, out: Path, figures: bool = True) -> list[Path]:
    """Write the table, summary.json and (with ``figures``) the figures into ``out``."""
    from handpos import sweep_plots

    out.mkdir(parents=True, exist_ok=True)
    names = ["runs.csv", "runs.parquet", "summary.json", *sweep_plots.FIGURES]
    remove_stale_temps(out, names)
    written = [write_csv(result.table, out / "runs.csv")]
    parquet = write_parquet(result.table, out / "runs.parquet")
    if parquet is not None:
        written.append(parquet)
    target = out / "summary.json"
    atomic_write_text(target, json.dumps(result.summary, indent=2, allow_nan=False) + "\n")
    written.append(target)
    if figures and len(result):
        written.extend(sweep_plots.write_figures(result, out))
    return written


