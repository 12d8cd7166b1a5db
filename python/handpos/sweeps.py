"""Monte-Carlo sweeps: many closed-loop runs of one base scenario, each reduced to one summary
row by the native batch engine (``handpos._handpos.run_batch``), locally over the cores or on a
Dask cluster. See README.md, "Monte-Carlo sweeps".

A sweep file (TOML) names a base scenario and what to vary, by dotted scenario key (the file's
own keys, ``initial.heading_deg``), with an index for a vector's entry
(``initial.hand_position[1]``)::

    base = "paper"        # a shipped scenario, or a scenario file relative to the sweep file
    seed = 1
    samples = 100         # runs per point of the product, each drawing the random keys afresh
    duration_s = 600.0    # optional: overrides [simulation] duration
    [vary]
    "initial.heading_deg" = { grid = [0.0, 350.0, 36] }            # product
    "current.velocity[1]" = { values = [0.0, 0.16, 0.3] }          # product
    "initial.hand_position[1]" = { uniform = [-100.0, 100.0] }     # random
    "initial.hand_position" = { disk = { centre = [0.0, 0.0], radius = 100.0 } }  # random
    "controller.kv" = { values = [[2.0, 2.0], [5.0, 5.0]] }          # a vector: every entry
    [set]                 # optional: keys every run has, set on the base (any TOML value)
    "controller.mode" = "path_following"
    [criterion]           # optional: the convergence criterion (these are the defaults)
    window_fraction = 0.1
    position_tolerance_m = 0.1
    heading_tolerance_deg = 1.0
    yaw_rate_tolerance_deg_s = 0.5
    [figures]
    metric = "converged"  # what the region-of-attraction map shows (METRICS)

The ``grid`` and ``values`` keys form a product (the first key varies slowest); at each of its
points ``samples`` runs draw the random keys (``uniform``, and ``disk``: uniform over the area of
a disk, for a 2-vector): ``product x samples`` runs in all, run ``r`` at point ``r // samples``.
Without random keys ``samples`` repeats each point, which is only useful with noise or a drifting
current. A run's draws come from ``numpy.random.SeedSequence([seed, r, 0])`` (PCG64), and a
scenario with measurement noise or a drifting current gets the seeds
``SeedSequence([seed, r, 1]).generate_state(2)`` ([noise] seed, [current] seed), unless the sweep
varies them: so the table is the same, bit for bit, whatever the worker count, the chunking, the
machine or an interruption and resume.

A vector key varied whole (``values``, ``grid`` between two vectors, ``uniform`` in a box) gives
one float column per entry, ``controller.kv[0]``, ``controller.kv[1]``, as a disk does.

The layers, each importing only those below it: :mod:`handpos._sweep_spec` (the file, the
spec, the result), :mod:`handpos._sweep_run` (chunks, the batch calls, Dask, the resume store),
:mod:`handpos.sweep_plots` and :mod:`handpos._sweep_output` (figures, tables, summary.json),
and this module's :func:`sweep`, which runs and writes; the command line is on top.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from handpos import _sweep_output
from handpos._sweep_run import STATE_DIR, Execution, chunk_payload, run_chunk
from handpos._sweep_spec import (METRICS, CriterionModel, SweepError, SweepModel,
                                 SweepResult, SweepSpec, load_sweep)

__all__ = ["METRICS", "STATE_DIR", "CriterionModel", "SweepError", "SweepModel", "SweepResult",
           "SweepSpec", "chunk_payload", "load_sweep", "run_chunk", "sweep"]



def sweep(
    path_or_dict: str | os.PathLike[str] | Mapping[str, Any] | SweepSpec,
    workers: int | None = None,
    scheduler: Any = None,
    out: str | os.PathLike[str] | None = None,
    quiet: bool = True,
    *,
    progress: Callable[[int, int], object] | None = None,
    chunk_runs: int | None = None,
    figures: bool = True,
    keep_cache: bool = False,
    metric: str | None = None,
    window_fraction: float | None = None,
    position_tolerance_m: float | None = None,
    heading_tolerance_deg: float | None = None,
    yaw_rate_tolerance_deg_s: float | None = None,
) -> SweepResult:
    """Run a sweep (a file, or a dict shaped like one) and return its :class:`SweepResult`.

    Locally the runs are cut into chunks of about ``_sweep_run.CHUNK_WORK_S`` of work (``chunk_runs``
    overrides), each one batch call on ``workers`` threads (default: every core). With
    ``scheduler`` (a ``dask.distributed.Client``, or a scheduler's address) each chunk is one
    Dask task run with one thread. With ``out`` the finished chunks are kept in the resume
    store ``out/.handpos-sweep/`` as they finish, and a rerun with the same ``out`` resumes: it
    skips the runs finished already (and refuses if the sweep, its criterion included,
    changed); the store is removed once the sweep completes, unless ``keep_cache``. At the end
    ``runs.csv``, ``runs.parquet`` (with pyarrow), ``summary.json`` and (unless
    ``figures=False``) the figures are written to ``out``. ``progress(done, total)`` is called
    as runs finish; the progress bar shows on a terminal unless ``quiet``.

    The convergence criterion is the file's ``[criterion]`` with the keywords given here over
    it (same names and units), and ``metric`` replaces ``[figures] metric``.

    Ctrl-C stops the sweep, keeps the finished runs (in ``out``, with runs.csv and summary.json
    for them) and raises KeyboardInterrupt with ``.partial``, the SweepResult so far."""
    started = time.monotonic()
    spec = path_or_dict if isinstance(path_or_dict, SweepSpec) else load_sweep(path_or_dict)
    if workers is not None and workers < 1:
        raise SweepError(f"workers: must be >= 1, got {workers!r}", source=spec.source,
                         key="workers")
    given = {"window_fraction": window_fraction, "position_tolerance_m": position_tolerance_m,
             "heading_tolerance_deg": heading_tolerance_deg,
             "yaw_rate_tolerance_deg_s": yaw_rate_tolerance_deg_s}
    spec = spec.with_options({k: v for k, v in given.items() if v is not None}, metric)
    out_dir = Path(out) if out is not None else None
    execution = Execution(spec, out_dir)
    try:
        execution.run(workers, scheduler, quiet, progress, chunk_runs)
    except KeyboardInterrupt as err:
        err.partial = _result(execution, out_dir, figures=False,  # type: ignore[attr-defined]
                              elapsed=time.monotonic() - started)
        raise
    result = _result(execution, out_dir, figures=figures, elapsed=time.monotonic() - started)
    if execution.store is not None and result.complete and not keep_cache:
        execution.store.remove()
    return result


def _result(execution: Execution, out: Path | None, figures: bool, elapsed: float
            ) -> SweepResult:
    spec = execution.spec
    table = _sweep_output.assemble(spec, execution.rows(), execution.values)
    summary = _sweep_output.summarise(spec, table)
    result = SweepResult(table=table, summary=summary, spec=spec, out=out, elapsed_s=elapsed,
                         resumed=execution.resumed)
    if out is not None:
        result.written = _sweep_output.write(result, out, figures=figures)
    return result


def rate(result: SweepResult) -> tuple[int, float | None]:
    """The runs this call ran (not those resumed) and its vehicle-steps per second, for the
    timing line ``handpos sweep`` prints (kept out of summary.json)."""
    ran = len(result) - result.resumed
    elapsed = result.elapsed_s
    return ran, (ran * result.spec.steps / elapsed if ran > 0 and elapsed > 0 else None)

