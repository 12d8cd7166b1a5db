"""Time the figures of ``handpos run`` (``handpos.plots.write_figures``) on the paper's case.

    .venv/bin/python benches/figures_bench.py                    # the working tree's plots.py
    .venv/bin/python benches/figures_bench.py --baseline REV     # ... and plots.py at REV, in turn

The paper's case study (Sec. VII, 600 s at dt = 0.01 s: 60,001 samples) is simulated once, not
timed. Then each plots.py writes the four PNGs into a temporary folder ``--repeats`` times,
alternating between the versions so that both see the same machine load, and the script
reports the best and the median CPU time of this process for a whole ``write_figures`` call
(``time.process_time``: on a shared machine the wall time mostly measures the other
processes), the best wall time, and the number of
points handed to matplotlib (every ``Line2D``'s data, in all four figures). With ``--baseline``
the plots.py of revision REV (``git show REV:python/handpos/plots.py``) is loaded next to the
installed package and run on the same Result. The figures are appended, dated and with the
machine, to ``benches/RESULTS.md`` (``--no-record`` to skip).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from machine import machine_info  # noqa: E402

DEFAULT_RESULTS = BENCH_DIR / "RESULTS.md"


def plots_at(revision: str) -> ModuleType:
    """``handpos.plots`` as it was at ``revision``, as a module of its own."""
    source = subprocess.run(["git", "-C", str(REPO), "show", f"{revision}:python/handpos/plots.py"],
                            check=True, capture_output=True, text=True).stdout
    name = f"handpos_plots_at_{revision.replace('-', '_').replace('~', '_').replace('^', '_')}"
    spec = importlib.util.spec_from_loader(name, loader=None)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    exec(compile(source, f"{revision}:python/handpos/plots.py", "exec"), module.__dict__)
    return module


def points_drawn(plots: ModuleType, result: Any) -> int:
    """Points handed to matplotlib by every line of every figure."""
    total = 0
    for draw in plots.FIGURES.values():
        for ax in draw(result).get_axes():
            total += sum(len(line.get_xdata()) for line in ax.get_lines())
    return total


def time_write(plots: ModuleType, result: Any) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one ``write_figures`` call."""
    with tempfile.TemporaryDirectory() as folder:
        cpu, wall = time.process_time(), time.perf_counter()
        plots.write_figures(result, folder)
        return time.process_time() - cpu, time.perf_counter() - wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", metavar="REV", help="also time plots.py at this git revision")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls per version (default 3)")
    ap.add_argument("--no-record", action="store_true", help="do not append to RESULTS.md")
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="results file")
    args = ap.parse_args(argv)

    import handpos
    from handpos import plots

    result = handpos.Scenario.paper().run()
    assert len(result) == 60_001, len(result)
    versions: dict[str, ModuleType] = {"working tree": plots}
    if args.baseline:
        versions = {f"baseline {args.baseline}": plots_at(args.baseline), **versions}
    times: dict[str, list[tuple[float, float]]] = {label: [] for label in versions}
    for label, module in versions.items():  # warm-up: fonts, caches, imports
        time_write(module, result)
    for _ in range(args.repeats):
        for label, module in versions.items():
            times[label].append(time_write(module, result))
    rows = []
    for label, module in versions.items():
        cpu = [c for c, _ in times[label]]
        best, median = min(cpu), statistics.median(cpu)
        wall = min(w for _, w in times[label])
        rows.append((label, best, median, wall, points_drawn(module, result)))
        print(f"{label}: CPU best {best:.3f} s, median {median:.3f} s of {args.repeats}; "
              f"wall best {wall:.3f} s; {rows[-1][4]:,} points drawn")
    if len(rows) == 2:
        print(f"ratio working tree / baseline (best CPU): {rows[1][1] / rows[0][1]:.2f}")

    if not args.no_record:
        info = machine_info()
        now = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        command = "python benches/figures_bench.py " + " ".join(
            shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
        lines = [
            f"\n## {now} — figures, {info['cpu_model']}, {info['logical_cpus']} logical CPUs\n",
            f"- command: `{command.strip()}`",
            f"- machine: {info['cpu_model']}; {info['logical_cpus']} logical CPUs "
            f"({info['usable_cpus']} usable); {info['platform']}",
            f"- load average before the run: {' '.join(f'{x:.2f}' for x in os.getloadavg())}",
            f"- handpos {handpos.__version__}; the paper's case study, {len(result):,} samples; "
            f"`plots.write_figures` (four PNGs at {plots.DPI} dpi), {args.repeats} timed calls "
            "per version after one warm-up, the versions alternating",
            "",
            "| plots.py | CPU, best | CPU, median | wall, best | points drawn |",
            "|---|---|---|---|---|",
            *[f"| {label} | {best:.3f} s | {median:.3f} s | {wall:.3f} s | {points:,} |"
              for label, best, median, wall, points in rows],
        ]
        if len(rows) == 2:
            lines.append(f"\nRatio working tree / baseline (best CPU time): "
                         f"{rows[1][1] / rows[0][1]:.2f}.")
        with args.results.open("a", encoding="utf-8") as handle:
            handle.write("\n".join(lines) + "\n")
        print(f"appended to {args.results}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
