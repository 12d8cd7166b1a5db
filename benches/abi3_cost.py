#!/usr/bin/env python3
"""What the abi3 wheel costs: the closed loop through Python, abi3 wheel against the
version-specific one, in one run of this script.

Each wheel is installed (with numpy; --no-deps otherwise) into a venv of its own under a
temporary folder, and a worker in that venv times the paper's case study (Sec. VII, hold
sampling, dt = 0.01 s, 600 s = 60,000 steps):

  run        Simulator.run(600), loop in Rust, recording every step: ns per step
  run_bare   the same, record_every = 60000 (first and last samples only)
  step       Simulator.step() from a Python for loop, 60,000 calls: ns per call
  update     Controller.update(t, state) from a Python loop, state a list: ns per call

The two workers take turns, round after round (A B A B ...), so that a slow minute of a
shared machine hits both; each round reports the best of --repeats calls, and the table gives
the best and the median over the rounds. The end states of the two builds must agree.
The result is appended to benches/RESULTS.md (--no-record to skip).

    bash scripts/wheel                                    # dist/: the abi3 wheel
    .venv-build/bin/maturin build --release --no-default-features \\
        --interpreter .venv-build/bin/python --out target/bench-wheels/specific   # cp311-cp311
    python3 benches/abi3_cost.py dist/handpos-*abi3*.whl target/bench-wheels/specific/handpos-*.whl
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from machine import machine_info

BENCH_DIR = Path(__file__).resolve().parent
DEFAULT_RESULTS = BENCH_DIR / "RESULTS.md"

WORKER = r"""
import gc, json, math, sys, time
import numpy as np
import handpos as hp
import handpos._handpos as ext

repeats = int(sys.argv[1])
N = 60000
psi0 = math.radians(45.0)
state0 = [-10.0 - math.cos(psi0), 50.0 - math.sin(psi0), psi0, 0.0, 0.0, 0.0]
vessel = hp.Vessel.lauv()
line = hp.Line((0.0, 0.0), 0.0, 1.0)

def make_ctrl():
    return hp.Controller(vessel, line, hand_distance_m=1.0, kp=[0.5, 0.5], kv=[10.0, 10.0],
                         ki=[0.007, 0.007], mode="tracking")

def make_sim():
    return hp.Simulator(vessel, make_ctrl(), [-0.05, 0.16], state0, dt_s=0.01, sampling="hold")

def best(fn, setup):
    fn(setup())                                   # warm-up
    times = []
    gc.disable()
    try:
        for _ in range(repeats):
            obj = setup()
            t0 = time.perf_counter()
            fn(obj)
            times.append(time.perf_counter() - t0)
    finally:
        gc.enable()
    return min(times)

def run(sim):
    sim.run(600.0)

def run_bare(sim):
    sim.run(600.0, record_every=N)

def step(sim):
    for _ in range(N):
        sim.step()

def update(ctrl):
    s = state0
    for i in range(N):
        ctrl.update(i * 0.01, s)

out = {"run": best(run, make_sim) / N * 1e9, "run_bare": best(run_bare, make_sim) / N * 1e9,
       "step": best(step, make_sim) / N * 1e9, "update": best(update, make_ctrl) / N * 1e9}
a = make_sim(); a.run(600.0)
b = make_sim()
for _ in range(N):
    b.step()
out["end_run"] = list(a.state)
out["end_step"] = list(b.state)
out["ext"] = ext.__file__
out["python"] = sys.version.split()[0]
out["numpy"] = np.__version__
print(json.dumps(out))
"""

KEYS = {
    "run": "Simulator.run(600), recording every step [ns/step]",
    "run_bare": "Simulator.run(600), first and last samples only [ns/step]",
    "step": "Simulator.step() from a Python loop [ns/call]",
    "update": "Controller.update(t, list) from a Python loop [ns/call]",
}


def make_venv(where: Path, wheel: Path, python: str) -> Path:
    subprocess.run([python, "-m", "venv", str(where)], check=True)
    py = where / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "numpy>=1.24", "matplotlib>=3.7"], check=True)
    # --force-reinstall --no-deps: the wheel itself, whatever pip thinks of the version.
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "--no-deps", "--force-reinstall", str(wheel)], check=True)
    return py


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("abi3_wheel", type=Path)
    ap.add_argument("specific_wheel", type=Path)
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds (default 7)")
    ap.add_argument("--repeats", type=int, default=5, help="calls per measurement per round")
    ap.add_argument("--python", default=sys.executable, help="interpreter for both venvs")
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()

    wheels = {"abi3": args.abi3_wheel.resolve(), "specific": args.specific_wheel.resolve()}
    for name, path in wheels.items():
        if not path.is_file():
            raise SystemExit(f"{name} wheel not found: {path}")
    started = _dt.datetime.now(_dt.timezone.utc)
    rounds: dict[str, list[dict]] = {name: [] for name in wheels}
    with tempfile.TemporaryDirectory(prefix="handpos-abi3-cost.") as tmp:
        tmp_path = Path(tmp)
        pys = {name: make_venv(tmp_path / name, path, args.python) for name, path in wheels.items()}
        for r in range(args.rounds):
            for name in (("abi3", "specific") if r % 2 == 0 else ("specific", "abi3")):
                res = subprocess.run([str(pys[name]), "-c", WORKER, str(args.repeats)], check=True,
                                     capture_output=True, text=True, cwd=tmp)  # not the checkout
                rounds[name].append(json.loads(res.stdout))
                print(f"round {r + 1}/{args.rounds} {name:8s} " + "  ".join(
                    f"{k} {rounds[name][-1][k]:.1f}" for k in KEYS), flush=True)

    first = {name: rs[0] for name, rs in rounds.items()}
    for name, f in first.items():
        want = ".abi3.so" if name == "abi3" else ".cpython-"
        if want not in f["ext"]:
            raise SystemExit(f"the {name} venv imported {f['ext']}")
    same = (first["abi3"]["end_run"] == first["specific"]["end_run"]
            and first["abi3"]["end_step"] == first["specific"]["end_step"])
    dev = max(abs(a - b) for a, b in zip(first["abi3"]["end_run"] + first["abi3"]["end_step"],
                                         first["specific"]["end_run"] + first["specific"]["end_step"]))
    if dev > 1e-12:
        raise SystemExit(f"the two builds end in different states: max |dev| {dev:.3g}")

    rows = []
    for key, label in KEYS.items():
        b = {name: min(x[key] for x in rounds[name]) for name in wheels}
        m = {name: statistics.median(x[key] for x in rounds[name]) for name in wheels}
        rows.append((label, b["specific"], b["abi3"], b["abi3"] / b["specific"],
                     m["specific"], m["abi3"], m["abi3"] / m["specific"]))

    mi = machine_info()
    cmd = "python3 benches/abi3_cost.py " + " ".join(
        str(p.relative_to(Path.cwd())) if p.is_relative_to(Path.cwd()) else str(p)
        for p in wheels.values()) + f" --rounds {args.rounds} --repeats {args.repeats}"
    lines = [
        f"## {started:%Y-%m-%d %H:%M} UTC — abi3 wheel against the version-specific wheel — "
        f"{mi['cpu_model']}, {mi['logical_cpus']} logical CPUs",
        "",
        f"- command: `{cmd}`",
        f"- machine: {mi['cpu_model']}; {mi['logical_cpus']} logical CPUs ({mi['usable_cpus']} usable), "
        f"cpu cores (per socket): {mi['cores_per_socket']}; {mi['platform']}",
        f"- python {first['abi3']['python']} (both venvs), numpy {first['abi3']['numpy']}",
        f"- abi3: `{wheels['abi3'].name}` (`_handpos.abi3.so`, zig linker, glibc 2.17 symbols)",
        f"- specific: `{wheels['specific'].name}` (`maturin build --release --no-default-features`, system linker)",
        f"- {args.rounds} alternating rounds, each the best of {args.repeats} calls (GC off); "
        f"end states {'bitwise identical' if same else f'agree to {dev:.2g}'}",
        "",
        "| case study, 60,000 steps | specific, best | abi3, best | abi3 / specific | specific, median | abi3, median | abi3 / specific |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, bs, ba, rb, ms, ma, rm in rows:
        lines.append(f"| {label} | {bs:.1f} | {ba:.1f} | {rb:.3f} | {ms:.1f} | {ma:.1f} | {rm:.3f} |")
    text = "\n".join(lines) + "\n"
    print()
    print(text)
    if not args.no_record:
        with open(args.results, "a", encoding="utf-8") as fh:
            fh.write("\n" + text)
        print(f"appended to {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
