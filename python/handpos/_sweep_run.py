"""Running a sweep, above its data (:mod:`handpos._sweep_spec`) and below its output: the
chunks as plain payloads, each one ``run_batch`` call (:func:`run_chunk`), locally or as Dask
tasks, and the resume store of finished chunks under ``out/.handpos-sweep/``."""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import shutil
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handpos._atomic import atomic_write_bytes, atomic_write_text
from handpos._sweep_spec import SEEDS, Builder, SweepError, SweepSpec, Table, Target

if TYPE_CHECKING:
    from handpos._handpos import Simulator, World

__all__ = ["STATE_DIR", "Execution", "chunk_payload", "run_chunk"]

STEP_COST_S = 130e-9
"""About what one vehicle-step costs in a batch (the paper's case, one core): the chunk sizes
are worked out from it."""
CHUNK_WORK_S = 0.5
"""Wall time of work a chunk is cut to (the issue's 0.1 to 1 s: long enough that a Dask task's
~1 ms and a batch call's start cost nothing, short enough for a live progress bar and little
lost work on Ctrl-C)."""
STATE_DIR = ".handpos-sweep"
"""The resume store: the folder under ``--out`` that holds the finished chunks and the sweep's
hash while a sweep runs; removed once it completes, unless kept (``--keep-cache``)."""
RETRIES = 3
"""Dask: times a task that raised is run again (a dead worker's tasks are rescheduled by the
scheduler anyway, up to its ``allowed-failures``)."""


# ------------------------------------------------------------------------------ chunks
def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def chunk_payload(spec: SweepSpec, runs: Sequence[int] | np.ndarray, values: Table,
                  workers: int | None) -> dict[str, Any]:
    """A chunk as plain data (picklable, no native object): what :func:`run_chunk` needs."""
    rows = np.searchsorted(values["run"], runs)
    return {
        "base": spec.base,
        "source": spec.base_scenario.source,
        "duration_s": spec.duration_s,
        "runs": [int(r) for r in runs],
        "columns": {n: (spec.targets[n].table, spec.targets[n].key, list(spec.targets[n].index))
                    for n in (*spec.varied, *spec.seeded)},
        "values": {n: [_plain(values[n][i]) for i in rows] for n in (*spec.varied, *spec.seeded)},
        "tolerances": spec.criterion.tolerances(),
        "workers": workers,
        # Names the chunk's result (its Dask key); run_chunk does not read it.
        "digest": spec.digest,
    }


def run_chunk(payload: Mapping[str, Any],
              progress: Callable[[int], object] | None = None) -> Table:
    """Run one chunk (a pure function of its plain payload): build each run's Simulator (in
    a World built once per distinct world) and run them all in one ``run_batch`` call. Returns the rows by column, with ``run``. A
    KeyboardInterrupt carries ``.partial``: the finished rows, the same way."""
    from handpos import _handpos as native

    builder = Builder(payload["base"], payload["source"])
    targets = {n: Target(t, k, tuple(i)) for n, (t, k, i) in payload["columns"].items()}
    runs = list(payload["runs"])
    simulators: list[Simulator] = []
    # One World per distinct world of the chunk (a sweep of gains or starts flies every run in
    # the base's), keyed by its arguments: equal keys are equal worlds (a key that differs
    # only in how a number is written builds one more World, never a wrong one).
    worlds: dict[str, World] = {}
    for row, run in enumerate(runs):
        assign = {n: (targets[n], int(v[row]) if n in SEEDS else float(v[row]))
                  for n, v in payload["values"].items()}
        scenario = builder.scenario(assign, f"run {run}")
        key = repr(scenario._world_parts())
        world = worlds.get(key)
        if world is None:
            world = worlds[key] = scenario.world()
        _, _, simulator = scenario.build(world)
        simulators.append(simulator)
    run_ids = np.asarray(runs, dtype=np.int64)
    try:
        rows = native.run_batch(simulators, payload["duration_s"], workers=payload["workers"],
                                progress=progress, **payload["tolerances"])
    except KeyboardInterrupt as err:
        partial = getattr(err, "partial", None)
        table: Table = {}
        if partial:
            index = np.asarray(partial["index"], dtype=np.int64)
            table = {"run": run_ids[index]}
            table.update({k: _column(v) for k, v in partial.items() if k != "index"})
        err.partial = table  # type: ignore[attr-defined]
        raise
    out: Table = {"run": run_ids}
    out.update({k: _column(v) for k, v in rows.items() if k != "index"})
    return out


def _column(values: Any) -> np.ndarray:
    """A batch column as stored: the object columns (``failed``, ``error``: a string or None)
    as strings, "" for None, so that a chunk saves without pickles and reads back equal."""
    column = np.asarray(values)
    if column.dtype == object:
        return np.asarray(["" if v is None else str(v) for v in column.tolist()], dtype=str)
    return column


def _concat(tables: Sequence[Table]) -> Table:
    tables = [t for t in tables if t and len(t["run"])]
    if not tables:
        return {}
    keys = list(tables[0])
    out = {k: np.concatenate([t[k] for t in tables]) for k in keys}
    order = np.argsort(out["run"], kind="stable")
    return {k: v[order] for k, v in out.items()}


def _npz(table: Table) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **table)  # type: ignore[arg-type]
    return buffer.getvalue()


class _Store:
    """The finished chunks under ``out/.handpos-sweep/``, each an .npz of rows, and the hash of
    the sweep they belong to."""

    def __init__(self, out: Path, spec: SweepSpec, digest: str) -> None:
        self.folder = out / STATE_DIR
        self.digest = digest
        state = self.folder / "state.json"
        if state.exists():
            try:
                known = json.loads(state.read_text(encoding="utf-8")).get("digest")
            except (OSError, ValueError, AttributeError):
                known = None
            if known != self.digest:
                raise SweepError(
                    f"{out}: holds the runs of another sweep (the sweep file, its base scenario, "
                    f"the convergence criterion or the handpos version changed since): use "
                    f"another --out, or delete "
                    f"{self.folder} to start again", source=spec.source)
        self.folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(state, json.dumps({"digest": self.digest, "runs": spec.runs}) + "\n")

    def load(self) -> Table:
        names = sorted(p for p in self.folder.glob("chunk-*.npz"))
        tables = []
        for path in names:
            with np.load(path) as data:
                tables.append({k: data[k] for k in data.files})
        table = _concat(tables)
        if table:
            _, first = np.unique(table["run"], return_index=True)
            table = {k: v[first] for k, v in table.items()}
        return table

    def save(self, table: Table) -> None:
        if not table or not len(table["run"]):
            return
        runs = table["run"]
        atomic_write_bytes(self.folder / f"chunk-{int(runs[0]):010d}-{len(runs):d}.npz",
                           _npz(table))

    def remove(self) -> None:
        """The sweep completed: its table is in runs.csv, and a rerun starts afresh."""
        shutil.rmtree(self.folder, ignore_errors=True)


# ------------------------------------------------------------------------------ execution
def _chunks(todo: np.ndarray, size: int) -> list[np.ndarray]:
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def _chunk_size(spec: SweepSpec, parallel: int, count: int) -> int:
    """Runs per chunk: ``CHUNK_WORK_S`` of wall time on ``parallel`` threads, and at least four
    chunks per thread when the sweep is small enough, so that they balance."""
    run_s = spec.steps * STEP_COST_S
    size = max(1, round(CHUNK_WORK_S * parallel / run_s))
    balanced = max(1, math.ceil(count / (4 * parallel)))
    return max(1, min(size, balanced) if count > parallel else count)


class _Progress:
    """tqdm's bar (count, rate, time left) on a terminal, and the caller's callback."""

    def __init__(self, total: int, done: int, quiet: bool,
                 callback: Callable[[int, int], object] | None) -> None:
        self.total, self.callback = total, callback
        self.bar: Any = None
        if not quiet and sys.stderr.isatty() and not os.environ.get("CI"):
            from tqdm import tqdm  # type: ignore[import-untyped]

            self.bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr,
                            dynamic_ncols=True, smoothing=0.1, desc="handpos sweep")

    def chunk(self, base: int) -> Callable[[int], None]:
        def update(count: int) -> None:
            self.show(base + int(count))
        return update

    def show(self, done: int) -> None:
        if self.bar is not None and done > self.bar.n:
            self.bar.update(done - self.bar.n)
        if self.callback is not None:
            self.callback(done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_local(spec: SweepSpec, payloads: Iterable[dict[str, Any]], progress: _Progress,
               done: int, sink: Callable[[Table], None]) -> None:
    for payload in payloads:
        try:
            table = run_chunk(payload, progress=progress.chunk(done))
        except KeyboardInterrupt as err:
            sink(getattr(err, "partial", {}))
            raise
        sink(table)
        done += len(table["run"])
        progress.show(done)


def _client(scheduler: Any) -> tuple[Any, bool]:
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("a Dask scheduler needs dask.distributed: pip install 'handpos[dask]'",
                         source="scheduler") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout="10s"), True  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as err:
        raise SweepError(f"--scheduler {scheduler}: cannot connect: {err}",
                         source="scheduler") from err


def _task_key(digest: str, runs: Sequence[int]) -> str:
    """A chunk's Dask key: the sweep's hash, its first run and a hash of its runs, so that a
    key names one result (a resumed sweep cuts its remaining runs into other chunks, which must
    not pick up a result of the same name still held by the cluster)."""
    chosen = hashlib.sha256(np.asarray(runs, dtype=np.int64).tobytes()).hexdigest()[:12]
    return f"handpos-sweep-{digest[:16]}-{int(runs[0]):010d}-{len(runs)}-{chosen}"


def _run_dask(spec: SweepSpec, payloads: Sequence[dict[str, Any]], client: Any,
              progress: _Progress, done: int, sink: Callable[[Table], None]) -> None:
    from distributed import as_completed

    futures = [client.submit(run_chunk, payload, key=_task_key(payload["digest"], payload["runs"]),
                             retries=RETRIES, pure=False) for payload in payloads]
    try:
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            table = future.result()
            sink(table)
            done += len(table["run"])
            progress.show(done)
            future.release()
    except BaseException:
        client.cancel(futures)
        raise



class Execution:
    """A sweep's runs: the finished ones (read back from ``out``'s resume store) and the rest,
    run by :meth:`run`. ``finished`` gathers the tables as chunks finish, also when Ctrl-C
    stops :meth:`run` (KeyboardInterrupt propagates)."""

    def __init__(self, spec: SweepSpec, out: Path | None) -> None:
        self.spec = spec
        self.store = _Store(out, spec, spec.digest) if out is not None else None
        self.finished: list[Table] = [self.store.load()] if self.store is not None else []
        done = self.finished[0]["run"] if self.finished and self.finished[0] else \
            np.empty(0, np.int64)
        self.resumed = len(done)
        self.todo = np.setdiff1d(np.arange(spec.runs, dtype=np.int64), done)
        self.values: Table = {"run": np.arange(spec.runs, dtype=np.int64), **spec.values()}

    def sink(self, table: Table) -> None:
        if table and len(table["run"]):
            self.finished.append(table)
            if self.store is not None:
                self.store.save(table)

    def rows(self) -> Table:
        """The finished rows, each run once, in run order (a task may run twice on Dask)."""
        rows = _concat(self.finished)
        if rows:
            _, first = np.unique(rows["run"], return_index=True)
            rows = {k: v[first] for k, v in rows.items()}
        return rows

    def run(self, workers: int | None, scheduler: Any, quiet: bool,
            progress: Callable[[int, int], object] | None, chunk_runs: int | None) -> None:
        spec = self.spec
        client, own_client = (_client(scheduler) if scheduler is not None else (None, False))
        try:
            if client is not None:
                threads = max(1, sum(client.nthreads().values()))
                task_workers: int | None = 1  # one thread per task: no rayon pool per Dask thread
            else:
                threads = workers or _cores()
                task_workers = workers
            size = chunk_runs or _chunk_size(spec, threads, len(self.todo))
            payloads = [chunk_payload(spec, chunk, self.values, task_workers)
                        for chunk in _chunks(self.todo, size)]
            bar = _Progress(spec.runs, self.resumed, quiet, progress)
            try:
                if client is not None:
                    _run_dask(spec, payloads, client, bar, self.resumed, self.sink)
                else:
                    _run_local(spec, payloads, bar, self.resumed, self.sink)
            finally:
                bar.close()
        finally:
            if own_client and client is not None:
                client.close()


def _cores() -> int:
    """The cores this process may use (what run_batch's default pool takes)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1
