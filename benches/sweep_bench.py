#!/usr/bin/env python3
"""End-to-end benchmark of a Monte-Carlo sweep (issue 13, section 7): 10,000 runs of the paper's
case study (600 s at dt = 0.05 s: 12,000 steps each, from a random heading and a hand position
drawn in a 100 m disk), timed as ``handpos.sweep`` runs them, from the sweep dict to the table in
memory (expansion, building every Simulator, the batch calls, gathering; no files, no figures):

  (a) locally, ``workers=1``;
  (b) locally, ``workers=2``;
  (c) through a 2-worker ``LocalCluster(n_workers=2, threads_per_worker=1)`` (started before the
      clock, as a user's cluster would be), each chunk one Dask task on one thread;

and, for the overhead of the sweep layer, (d) ``run_batch`` alone on the same 10,000 Simulators
built beforehand, on 2 workers; and for the batch's throughput against one vehicle at a time, in
the same run: (e) ``Simulator.run`` on one vehicle of the same sweep, recording every step (what
``handpos run`` does), and (f) the plain NumPy loop of ``benches/compare.py`` (model matrices and
RK4 as a user writes them, hold sampling), each timed over a few runs and given per vehicle-step. It prints wall times, vehicle-steps per second and the ratios
(b)/(a), (c)/(b) (the Dask overhead), (b)/(d) (the sweep layer's); checks that the three tables
are identical; and appends a dated section with the machine to ``benches/RESULTS.md``
(``--no-record`` to skip).

    .venv/bin/python benches/sweep_bench.py [--runs N] [--no-dask] [--no-record]
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from machine import machine_info

import handpos
from handpos import sweeps
from handpos._sweep_spec import Builder

BENCH_DIR = Path(__file__).resolve().parent


def _sweep(base: Path, runs: int) -> dict[str, Any]:
    return {"base": str(base), "seed": 1, "samples": runs, "vary": {
        "initial.hand_position": {"disk": {"centre": [0.0, 0.0], "radius": 100.0}},
        "initial.heading_deg": {"uniform": [0.0, 360.0]}}}


def _equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    if list(a) != list(b):
        return False
    for key in a:
        x, y = a[key], b[key]
        if x.dtype.kind == "f":
            if not np.array_equal(x.view(np.int64), y.view(np.int64)):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()

    scenario = handpos.Scenario.paper()
    data = scenario.to_dict()
    data["simulation"]["dt"] = 0.05
    with tempfile.TemporaryDirectory() as folder:
        base = Path(folder) / "paper-dt005.toml"
        base.write_text(handpos.Scenario.from_dict(data).to_toml_str())
        spec = sweeps.load_sweep(_sweep(base, args.runs))
        steps = spec.runs * spec.steps
        rows: list[tuple[str, float]] = []
        cpu: dict[str, float] = {}
        load = [os.getloadavg()[0]]
        tables = {}
        for workers in (1, 2):
            start, cpu_start = time.perf_counter(), _cpu_s()
            result = handpos.sweep(spec, workers=workers)
            rows.append((f"(a) handpos.sweep, local, workers={workers}" if workers == 1 else
                         f"(b) handpos.sweep, local, workers={workers}",
                         time.perf_counter() - start))
            cpu[rows[-1][0]] = _cpu_s() - cpu_start
            tables[workers] = result.table
            print(f"{rows[-1][0]}: {rows[-1][1]:.2f} s, {cpu[rows[-1][0]] / rows[-1][1]:.2f} "
                  "cores had", flush=True)
        if not args.no_dask:
            from distributed import Client, LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None, silence_logs=50) as cluster, \
                    Client(cluster) as client:
                client.run(lambda: __import__("handpos"))  # imported before the clock, too
                start = time.perf_counter()
                result = handpos.sweep(spec, scheduler=client)
                rows.append(("(c) handpos.sweep, Dask LocalCluster(2 workers x 1 thread)",
                             time.perf_counter() - start))
                tables["dask"] = result.table
                print(f"{rows[-1][0]}: {rows[-1][1]:.2f} s", flush=True)
        # (d): the batch engine alone on the same Simulators, built before the clock
        builder = Builder(spec.base, spec.base_scenario.source)
        values = spec.values()
        start = time.perf_counter()
        simulators = [builder.scenario(spec.assignments(values, r), "").build()[2]
                      for r in range(spec.runs)]
        build_s = time.perf_counter() - start
        start, cpu_start = time.perf_counter(), _cpu_s()
        handpos._handpos.run_batch(simulators, spec.duration_s, workers=2)
        rows.append(("(d) run_batch alone, workers=2, Simulators built beforehand",
                     time.perf_counter() - start))
        cpu[rows[-1][0]] = _cpu_s() - cpu_start
        load.append(os.getloadavg()[0])
        print(f"{rows[-1][0]}: {rows[-1][1]:.2f} s (building them: {build_s:.2f} s, "
              f"{build_s / spec.runs * 1e6:.0f} us a run)", flush=True)

        # (e) one vehicle at a time, Simulator.run recording every step, on one core.
        one_runs = 20
        copies = [builder.scenario(spec.assignments(values, r), "").build()[2] for r in range(one_runs)]
        start = time.perf_counter()
        for sim in copies:
            sim.run(spec.duration_s)
        one_s = (time.perf_counter() - start) / (one_runs * spec.steps) * steps
        rows.append((f"(e) Simulator.run, one vehicle at a time ({one_runs} runs, scaled)", one_s))
        print(f"{rows[-1][0]}: {one_s:.2f} s for the sweep's vehicle-steps", flush=True)
        # (f) the NumPy loop of benches/compare.py, the same vessel, case and dt.
        import compare as numpy_loop

        _, m_p, d_p, b_p = numpy_loop.pivot_model(*numpy_loop.load_vessel(numpy_loop.DEFAULT_VESSEL)[:3])
        loop = numpy_loop.build_numpy_closed_loop(m_p, d_p, b_p)
        numpy_steps = 2_000
        start = time.perf_counter()
        loop["run_hold"](numpy_loop.initial_state(), spec.dt_s, numpy_steps)
        numpy_s = (time.perf_counter() - start) / numpy_steps * steps
        rows.append((f"(f) NumPy loop (benches/compare.py), {numpy_steps} steps, scaled", numpy_s))
        print(f"{rows[-1][0]}: {numpy_s:.1f} s for the sweep's vehicle-steps", flush=True)

    same = all(_equal(tables[1], t) for t in tables.values())
    wall = dict(rows)
    a, b = rows[0][1], rows[1][1]
    d = wall[next(name for name in wall if name.startswith("(d)"))]
    ratios = [f"(a)/(b), 2 local workers against 1: {a / b:.2f} x faster"]
    if not args.no_dask:
        c = rows[2][1]
        ratios.append(f"(c)/(b), Dask against local on 2 workers: {c / b:.2f} (the Dask overhead)")
    ratios.append(f"(b)/(d), the sweep layer against run_batch alone: {b / d:.2f}")
    e_s, f_s = wall[rows[-2][0]], wall[rows[-1][0]]
    ratios.append(f"(e)/(a), Simulator.run one vehicle at a time against the sweep on 1 worker: "
                  f"{e_s / a:.2f} x slower; (e)/(b) on 2 workers: {e_s / b:.2f} x")
    ratios.append(f"(f)/(b), the NumPy loop against the sweep on 2 workers: {f_s / b:,.0f} x slower")
    ratios.append(f"building a run's Simulator: {build_s / spec.runs * 1e6:.0f} us, against "
                  f"{d * 2 / spec.runs * 1e6:.0f} us of one core to run it "
                  f"({build_s / (d * 2) * 100:.1f} %)")
    print("\n".join(ratios))
    print("tables identical (bit for bit):", same)

    info = machine_info()
    now = _dt.datetime.now(_dt.timezone.utc)
    lines = [
        "", f"## {now:%Y-%m-%d %H:%M} UTC — sweep end to end: {info['cpu_model']}, "
        f"{info['logical_cpus']} logical CPUs", "",
        f"- command: `python benches/sweep_bench.py{' ' + ' '.join(sys.argv[1:]) if sys.argv[1:] else ''}`",
        f"- machine: {info['cpu_model']}; {info['logical_cpus']} logical CPUs "
        f"({info['usable_cpus']} usable); {info['platform']}",
        f"- versions: python {platform.python_version()}, numpy {np.__version__}, handpos "
        f"{handpos.__version__}",
        f"- sweep: {spec.runs:,} runs of the paper's case (Sec. VII), random heading and hand "
        f"position in a 100 m disk, 600 s at dt = 0.05 s = {spec.steps:,} steps each, "
        f"{steps:,} vehicle-steps; from the sweep dict to the table in memory (no files)",
        f"- load average (1 min) before and after: {load[0]:.2f}, {load[-1]:.2f} (the machine is "
        "shared: \"cores had\" is this process's CPU time over the wall time, n/a for the Dask "
        "workers' processes)",
        "",
        "| what | wall s | vehicle-steps/s | ns per vehicle-step (wall) | cores had |",
        "|---|---|---|---|---|",
    ]
    for name, seconds in wall.items():
        had = f"{cpu[name] / seconds:.2f}" if name in cpu else "n/a"
        lines.append(f"| {name} | {seconds:.2f} | {steps / seconds:,.0f} | "
                     f"{seconds / steps * 1e9:.1f} | {had} |")
    lines += ["", *[f"- {r}" for r in ratios], f"- tables identical, bit for bit: {same}"]
    if not args.no_record:
        with (BENCH_DIR / "RESULTS.md").open("a", encoding="utf-8") as handle:
            handle.write("\n".join(lines) + "\n")
        print("appended to benches/RESULTS.md")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
