#!/usr/bin/env python3
"""Runs ``cargo bench -p handpos-core --bench control_loop`` and appends its figures, dated and
with the machine, to ``benches/RESULTS.md``; optionally against another revision in the same run.

    python3 benches/cargo_bench.py                        # every benchmark, f64 and f32
    python3 benches/cargo_bench.py --filter 'f64/closed_loop_step/hold' --baseline 82ff931

Criterion's own figures move by tens of percent on a shared virtual machine (another job, the
host). A speed-up is therefore measured as a ratio within one run: with ``--baseline REV`` the
benchmark is built at REV too (in a git worktree under ``target/bench-baseline``, with its own
target directory inside it), and the two binaries are run in turn, ``--rounds`` times each, so that both
see the same machine; the table gives each one's median over the rounds and the ratio.

Only the standard library is needed (no venv): ``python3`` is enough.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

from machine import machine_info

BENCH_DIR = Path(__file__).resolve().parent
REPO_DIR = BENCH_DIR.parent
DEFAULT_RESULTS = BENCH_DIR / "RESULTS.md"
BASELINE_DIR = REPO_DIR / "target" / "bench-baseline"
TARGET_NS = 100.0  # issue 4: one closed_loop_step, f64, hold, at most 100 ns
TARGET_BENCH = "f64/closed_loop_step/hold"

UNIT_NS = {"ps": 1e-3, "ns": 1.0, "µs": 1e3, "us": 1e3, "ms": 1e6, "s": 1e9}
# criterion prints `name  time: [lo unit est unit hi unit]`, the name on its own line when long.
TIME_RE = re.compile(r"^(?P<name>\S.*?)?\s*time:\s+\[(?P<lo>\S+) (?P<lu>\S+) (?P<est>\S+) (?P<eu>\S+) "
                     r"(?P<hi>\S+) (?P<hu>\S+)\]")


def build(repo: Path, target_dir: Path | None) -> Path:
    """Builds the control_loop bench of the checkout at `repo`; returns the executable."""
    cmd = ["cargo", "bench", "-p", "handpos-core", "--bench", "control_loop", "--no-run",
           "--message-format=json"]
    env = None if target_dir is None else dict(os.environ, CARGO_TARGET_DIR=str(target_dir))
    out = subprocess.run(cmd, cwd=repo, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("executable") and \
                msg.get("target", {}).get("name") == "control_loop":
            return Path(msg["executable"])
    raise SystemExit(f"cargo_bench: no control_loop executable in the build output at {repo}")


def baseline_checkout(rev: str) -> Path:
    """A worktree of `rev` under target/bench-baseline (made once, reused)."""
    sha = subprocess.run(["git", "rev-parse", "--verify", f"{rev}^{{commit}}"], cwd=REPO_DIR,
                         check=True, stdout=subprocess.PIPE, text=True).stdout.strip()
    tree = BASELINE_DIR / sha[:12]
    if not tree.exists():
        BASELINE_DIR.mkdir(parents=True, exist_ok=True)
        # `cargo clean` removes target/ and the worktree with it, while git still lists it.
        subprocess.run(["git", "worktree", "prune"], cwd=REPO_DIR, check=True)
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), sha], cwd=REPO_DIR, check=True)
    return tree


def run_bench(exe: Path, checkout: Path, args) -> dict[str, tuple[float, float, float]]:
    """Runs the criterion binary once; {benchmark: (lower, estimate, upper) in ns}."""
    cmd = [str(exe), "--bench", "--noplot", "--warm-up-time", str(args.warm_up_time),
           "--measurement-time", str(args.measurement_time)]
    if args.filter:
        cmd.append(args.filter)
    # criterion keeps its history under the target directory (CARGO_TARGET_DIR, else the working
    # directory's target/): the binary's own (it sits in <target>/release/deps), so that neither
    # build compares itself with the other.
    env = dict(os.environ, CARGO_TARGET_DIR=str(exe.parents[2]))
    out = subprocess.run(cmd, cwd=checkout, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
    results = parse_criterion(out)
    if not results:
        raise SystemExit(f"cargo_bench: {exe.name} printed no timings (filter {args.filter!r} matched nothing?)")
    return results


def parse_criterion(out: str) -> dict[str, tuple[float, float, float]]:
    """criterion's console report -> {benchmark: (lower, estimate, upper) in ns}."""
    results: dict[str, tuple[float, float, float]] = {}
    name = None
    for line in out.splitlines():
        m = TIME_RE.match(line)
        if m:
            key = (m.group("name") or name or "?").strip()
            results[key] = tuple(float(m.group(v)) * UNIT_NS[m.group(u)]
                                 for v, u in (("lo", "lu"), ("est", "eu"), ("hi", "hu")))
        elif line and not line[0].isspace() and not line.startswith(("Benchmarking", "Found", "Warning")):
            name = line.strip()
    return results


def summarize(labels: list[str], runs: list[list[dict]]) -> tuple[list[dict[str, float]], list[str]]:
    """Per build (`labels[i]`, its runs `runs[i]`), the median point estimate of each benchmark
    it has, and the markdown table: median [lowest, highest], and with two builds their ratio."""
    names = list(dict.fromkeys(n for rs in runs for run in rs for n in run))
    # Each build over the benchmarks it has (a baseline may lack a newer one).
    estimates = [{n: [run[n][1] for run in rs if n in run] for n in names} for rs in runs]
    median = [{n: statistics.median(v) for n, v in est.items() if v} for est in estimates]
    spread = [{n: (min(v), max(v)) for n, v in est.items() if v} for est in estimates]
    ratio = len(labels) == 2
    table = ["| benchmark | " + " | ".join(labels) + (" | ratio |" if ratio else " |"),
             "|---|" + "---|" * len(labels) + ("---|" if ratio else "")]
    for n in names:
        cells = [f"{fmt_ns(median[i][n])} [{fmt_ns(spread[i][n][0])}, {fmt_ns(spread[i][n][1])}]"
                 if n in median[i] else "-" for i in range(len(labels))]
        if ratio:
            both = n in median[0] and n in median[1]
            cells.append(f"{median[0][n] / median[1][n]:.2f}" if both else "-")
        table.append(f"| {n} | " + " | ".join(cells) + " |")
    return median, table


def fmt_ns(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:.3g} ms"
    if x >= 1e3:
        return f"{x / 1e3:.3g} µs"
    return f"{x:.1f} ns"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--filter", default="", help="criterion filter (a regex over benchmark names)")
    ap.add_argument("--baseline", metavar="REV", help="also run the bench as built at this git revision")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each binary, in turn (default 3)")
    ap.add_argument("--warm-up-time", type=float, default=2.0, help="criterion warm-up, s (default 2)")
    ap.add_argument("--measurement-time", type=float, default=5.0, help="criterion measurement, s (default 5)")
    ap.add_argument("--no-record", action="store_true", help="print only, do not append to RESULTS.md")
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="results file")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error(f"--rounds must be at least 1, got {args.rounds}")

    head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=REPO_DIR, check=True,
                          stdout=subprocess.PIPE, text=True).stdout.strip()
    # Only what the bench binary is built from counts as a change to it. The bench is
    # crates/handpos-core/benches/control_loop.rs (under "crates"); benches/control_loop.rs is where
    # it was before it moved into the crate, kept so that a checkout of such a revision is covered.
    # A baseline needs nothing from here: `build` runs `cargo bench --bench control_loop` in the
    # baseline's own worktree, and its own Cargo.toml says where its bench is.
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "crates", "Cargo.toml", "Cargo.lock",
                            "benches/control_loop.rs", ".cargo", "rust-toolchain", "rust-toolchain.toml"],
                           cwd=REPO_DIR, check=True, stdout=subprocess.PIPE, text=True).stdout.strip()
    builds = [(f"HEAD {head}" + (" + uncommitted changes" if dirty else ""), REPO_DIR, build(REPO_DIR, None))]
    if args.baseline:
        tree = baseline_checkout(args.baseline)
        # Each worktree its own target directory: in one shared by two revisions, cargo took
        # the bench built for the other one as fresh (same file name, sources not newer).
        builds.append((f"baseline {args.baseline} ({tree.name})", tree, build(tree, tree / "target")))

    runs: list[list[dict]] = [[] for _ in builds]
    for r in range(args.rounds):
        for i, (label, checkout, exe) in enumerate(builds):
            print(f"round {r + 1}/{args.rounds}: {label}", file=sys.stderr, flush=True)
            runs[i].append(run_bench(exe, checkout, args))

    median, table = summarize([label for label, _, _ in builds], runs)

    info = machine_info()
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    rustc = subprocess.run(["rustc", "--version"], check=True, stdout=subprocess.PIPE, text=True).stdout.strip()
    argv_shown = " ".join(sys.argv[1:]) if argv is None else " ".join(argv)
    section = [
        f"## {stamp} — cargo bench, {info['cpu_model']}, {info['logical_cpus']} logical CPUs",
        "",
        f"- command: `python3 benches/cargo_bench.py{(' ' + argv_shown) if argv_shown else ''}`",
        f"- machine: {info['cpu_model']}; {info['logical_cpus']} logical CPUs ({info['usable_cpus']} usable), "
        f"cpu cores (per socket): {info['cores_per_socket']}; {info['platform']}",
        f"- {rustc}; criterion, release profile (fat LTO), warm-up {args.warm_up_time} s, "
        f"measurement {args.measurement_time} s",
        f"- figures: the median over {args.rounds} run(s) of criterion's point estimate "
        "[lowest, highest of those estimates]" + ("; the builds were run in turn, and ratio = HEAD / baseline"
                                                  if args.baseline else ""),
        "",
        *table,
        "",
    ]
    if TARGET_BENCH in median[0]:
        got = median[0][TARGET_BENCH]
        verdict = "met" if got <= TARGET_NS else f"missed by {got / TARGET_NS:.2f} x"
        section += [f"Target (issue 4): `{TARGET_BENCH}` at most {TARGET_NS:.0f} ns: {got:.1f} ns — **{verdict}**", ""]
    text = "\n".join(section)
    print(text)
    if not args.no_record:
        with open(args.results, "a", encoding="utf-8") as fh:
            fh.write("\n" + text + "\n")
        print(f"Appended to {args.results}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
