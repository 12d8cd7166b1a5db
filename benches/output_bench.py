"""Writing trajectory.csv and joining a run's data (issue 10), on the paper's case study
(60,001 rows): the native writer (Result.write_csv) against numpy.savetxt and the Python
writer it replaced, on the same data; and the time Scenario.run spent joining 20 chunks
(np.concatenate of every column, as the chunked run did) against the one native call now.

Every figure is the median of --rounds runs. Run it on a release build
(``maturin develop --release``); it appends its figures to benches/RESULTS.md unless
--no-record. Usage: ``.venv/bin/python benches/output_bench.py [--rounds 5] [--no-record]``.
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

import handpos  # noqa: E402
from handpos import Scenario  # noqa: E402
from handpos.result import CSV_COLUMNS  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
CHUNKS = 20  # the chunk count of the Scenario.run this replaced


def median_s(fn, rounds: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def python_writer(result: handpos.Result, path: Path) -> None:
    """The write_csv before the native one: column_stack, tolist, repr of every float."""
    table = np.column_stack([result[c] for c in CSV_COLUMNS])
    with path.open("w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(CSV_COLUMNS) + "\n")
        for row in table.tolist():
            handle.write(",".join(map(repr, row)) + "\n")


def savetxt(result: handpos.Result, path: Path) -> None:
    table = np.column_stack([result[c] for c in CSV_COLUMNS])
    np.savetxt(path, table, delimiter=",", fmt="%.17g", header=",".join(CSV_COLUMNS),
               comments="")


def chunked_run(scenario: Scenario) -> tuple[float, dict[str, np.ndarray]]:
    """The old path: CHUNKS native calls, then every column joined; returns the join time."""
    simulator = scenario.build()[2]
    steps = scenario.simulation.steps
    bounds = [round(i * steps / CHUNKS) for i in range(CHUNKS + 1)]
    parts = [simulator.run((bounds[i + 1] - bounds[i]) * scenario.simulation.dt_s)
             for i in range(CHUNKS)]
    start = time.perf_counter()
    joined = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    return time.perf_counter() - start, joined


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()

    scenario = Scenario.paper()
    result = scenario.run()
    assert len(result) == 60_001
    rows: list[tuple[str, float, list[float]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        native_path = folder / "native.csv"
        old_path = folder / "python.csv"
        rows.append(("native `Result.write_csv` (atomic, fsync)",
                     *median_s(lambda: result.write_csv(native_path), args.rounds)))
        rows.append(("`numpy.savetxt`, fmt `%.17g`",
                     *median_s(lambda: savetxt(result, folder / "savetxt.csv"), args.rounds)))
        rows.append(("the Python writer it replaced (`repr`)",
                     *median_s(lambda: python_writer(result, old_path), args.rounds)))
        same = native_path.read_bytes() == old_path.read_bytes()
        size = native_path.stat().st_size
    assert same, "the native CSV differs from the Python writer's"

    joins = [chunked_run(scenario)[0] for _ in range(args.rounds)]
    _, joined = chunked_run(scenario)
    for key in handpos.RUN_KEYS:
        assert np.array_equal(joined[key], result[key], equal_nan=True), key
    one_call, _ = median_s(lambda: scenario.run(), args.rounds)

    info = machine_info()
    now = datetime.datetime.now(datetime.timezone.utc)
    native_s = rows[0][1]
    lines = [
        "",
        f"## {now:%Y-%m-%d %H:%M} UTC — output: trajectory.csv and the joined run (issue 10)",
        "",
        f"- command: `.venv/bin/python benches/output_bench.py --rounds {args.rounds}` "
        "(release build, `maturin develop --release`)",
        f"- machine: {info['cpu_model']}; {info['logical_cpus']} logical CPUs "
        f"({info['usable_cpus']} usable); {info['platform']}",
        f"- data: the paper's case study, {len(result):,} rows x {len(CSV_COLUMNS)} columns, "
        f"{size / 1e6:.1f} MB of CSV; the native file is byte-identical to the Python writer's",
        f"- figures: median of {args.rounds} runs [all runs]",
        "",
        "| trajectory.csv writer | time | vs native |",
        "|---|---|---|",
    ]
    for name, median, times in rows:
        runs = ", ".join(f"{t * 1e3:.0f}" for t in times)
        lines.append(f"| {name} | {median * 1e3:.0f} ms [{runs}] | {median / native_s:.1f} x |")
    lines += [
        "",
        "| Scenario.run, 60,000 steps | time |",
        "|---|---|",
        f"| before: joining {CHUNKS} chunks (np.concatenate of the {len(handpos.RUN_KEYS)} "
        f"columns) | {statistics.median(joins) * 1e3:.1f} ms "
        f"[{', '.join(f'{t * 1e3:.1f}' for t in joins)}] |",
        "| after: joining (one native call records into the final arrays) | 0 |",
        f"| after: the whole Scenario.run (build, check, run, verdict) | {one_call * 1e3:.0f} ms |",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_record:
        with RESULTS.open("a", encoding="utf-8") as handle:
            handle.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
