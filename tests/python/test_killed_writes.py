"""A real ``python -m handpos run`` killed while it writes its results: every output file is
either byte-identical to the previous run's or a complete new one, never truncated, and
nothing but recognisable temporary files is left behind.

The run has 200,000 steps, so trajectory.csv is some 70 MB and takes seconds to write. Each
process is killed when its output folder shows that it has reached a given point of the write
phase (a temporary file appeared, grew, or replaced its target). The kills are triggered by
these events, not by timers, and the checks do not depend on when the kills landed. The
processes run side by side, each in its own folder, which holds the complete output of an
earlier, shorter run.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from handpos import Scenario, _atomic
from handpos.result import CSV_COLUMNS

NEW_STEPS = 200_000  # dt = 0.01 s over 2000 s
OLD_STEPS = 500
# Write order of Result.write (each file renamed into place before the next is started).
OUTPUTS = ("trajectory.csv", "summary.json", "path.png", "states.png", "errors.png", "inputs.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the empty IEND chunk and its CRC
HALF_CSV_BYTES = 30_000_000  # the new trajectory.csv has ~70 MB, the old one ~0.2 MB
TIMEOUT_S = 180.0  # only against a hung process; no check depends on time


def scenario_file(folder: Path, name: str, steps: int) -> Path:
    data = Scenario.paper().to_dict()
    data["name"] = name
    data["simulation"]["duration"] = steps * data["simulation"]["dt"]
    path = folder / f"{name}.toml"
    path.write_text(Scenario.from_dict(data).to_toml_str(), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ triggers
# A trigger sees only the folder and the old files' stat, and does not assume how a write is
# done (a temporary file, or straight into the target): it must fire for a broken writer too.
Stat = tuple[int, int, int]  # inode, mtime (ns), size
Trigger = Callable[[Path, dict[str, Stat]], bool]


def stat_of(path: Path) -> Stat:
    st = path.stat()
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def changed(target: str) -> Trigger:
    """``target`` is not the old file any more."""
    def fired(folder: Path, old: dict[str, Stat]) -> bool:
        return stat_of(folder / target) != old[target]
    return fired


def being_written(target: str, min_bytes: int = 0) -> Trigger:
    """At least ``min_bytes`` of a new ``target`` exist: in a temporary file of it, or in
    the target itself."""
    def fired(folder: Path, old: dict[str, Stat]) -> bool:
        candidates = [p for p in folder.iterdir() if _atomic.temp_target(p.name) == target]
        if changed(target)(folder, old):
            candidates.append(folder / target)
        try:
            return any(p.stat().st_size >= min_bytes for p in candidates)
        except FileNotFoundError:  # renamed away between the listing and the stat
            return False
    return fired


@dataclass
class Kill:
    name: str
    trigger: Trigger
    sig: signal.Signals
    # The file being written when the trigger fires, which takes seconds: a SIGKILL there
    # must leave its temporary file (the evidence that the kill landed mid-write).
    mid_write_of: str | None = None
    # Filled in by the run.
    folder: Path = field(default=Path())
    old_stats: dict[str, Stat] = field(default_factory=dict)  # of the old files in the folder
    process: subprocess.Popen[bytes] | None = None
    fired: bool = False
    stderr: str = ""


KILLS = [
    Kill("sigkill-csv-started", being_written("trajectory.csv"), signal.SIGKILL, "trajectory.csv"),
    Kill("sigkill-csv-half-written", being_written("trajectory.csv", HALF_CSV_BYTES), signal.SIGKILL,
         "trajectory.csv"),
    Kill("sigkill-csv-replaced", changed("trajectory.csv"), signal.SIGKILL),
    Kill("sigkill-first-figure-replaced", changed("path.png"), signal.SIGKILL),
    Kill("sigkill-third-figure-replaced", changed("errors.png"), signal.SIGKILL),
    Kill("sigint-csv-half-written", being_written("trajectory.csv", HALF_CSV_BYTES), signal.SIGINT),
]


# ------------------------------------------------------------------------------ checks
def check_new_file(name: str, data: bytes) -> None:
    """``data`` is a complete output of the new run."""
    if name == "trajectory.csv":
        header, _, _ = data.partition(b"\n")
        # The 21 columns every Result has, then the rest of this exact-navigation run's.
        assert header.decode().startswith(",".join(CSV_COLUMNS) + ",")
        assert data.endswith(b"\n"), "trajectory.csv does not end with a whole row"
        rows = data.count(b"\n") - 1
        assert rows == NEW_STEPS + 1, f"trajectory.csv has {rows} rows"
        columns = header.count(b",") + 1
        assert data.count(b",") == (columns - 1) * (rows + 1), "a row is cut short"
        last = data[data.rstrip(b"\n").rfind(b"\n") + 1:].decode().strip().split(",")
        assert float(last[0]) == pytest.approx(NEW_STEPS * 0.01)
    elif name == "summary.json":
        summary = json.loads(data)
        assert summary["name"] == "killed-new" and summary["steps"] == NEW_STEPS
    else:
        assert data.startswith(PNG_SIGNATURE) and data.endswith(PNG_END), f"{name} is cut short"


def check_folder(kill: Kill, old: dict[str, bytes]) -> list[str]:
    """Every output old or complete and new, the new ones a prefix of the write order, and
    nothing else but temporary files of outputs. Returns the leftover temporary files."""
    state = {}
    for name in OUTPUTS:
        data = (kill.folder / name).read_bytes()
        if data == old[name]:
            state[name] = "old"
        else:
            check_new_file(name, data)
            state[name] = "new"
    new = [name for name in OUTPUTS if state[name] == "new"]
    assert new == list(OUTPUTS[: len(new)]), f"{kill.name}: new files {new} out of write order"
    leftovers = sorted(p.name for p in kill.folder.iterdir() if p.name not in OUTPUTS)
    for name in leftovers:
        assert _atomic.temp_target(name) in OUTPUTS, f"{kill.name}: unexpected file {name}"
    return leftovers


# ------------------------------------------------------------------------------ the test
def test_killed_runs_leave_old_or_complete_files(tmp_path: Path) -> None:
    old_folder = tmp_path / "old"
    old_result = Scenario.from_toml(scenario_file(tmp_path, "killed-old", OLD_STEPS)).run()
    old_result.write(old_folder)
    old = {name: (old_folder / name).read_bytes() for name in OUTPUTS}
    new_scenario = scenario_file(tmp_path, "killed-new", NEW_STEPS)

    for kill in KILLS:
        kill.folder = tmp_path / kill.name
        shutil.copytree(old_folder, kill.folder)
        kill.old_stats = {name: stat_of(kill.folder / name) for name in OUTPUTS}
        kill.process = subprocess.Popen(
            # --force: the folder holds another scenario's run, which this one replaces.
            [sys.executable, "-m", "handpos", "run", str(new_scenario), "--out", str(kill.folder),
             "--quiet", "--force"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )

    deadline = time.monotonic() + TIMEOUT_S
    pending = list(KILLS)
    try:
        while pending:
            assert time.monotonic() < deadline, f"still running: {[k.name for k in pending]}"
            for kill in list(pending):
                assert kill.process is not None
                if kill.process.poll() is not None:  # finished before its trigger fired
                    pending.remove(kill)
                elif kill.trigger(kill.folder, kill.old_stats):
                    kill.process.send_signal(kill.sig)
                    kill.fired = True
                    pending.remove(kill)
            time.sleep(0.005)  # the windows aimed at last 0.3 s and more
    finally:
        for kill in KILLS:
            assert kill.process is not None
            if kill.process.poll() is None and not kill.fired:
                kill.process.kill()
            _, err = kill.process.communicate(timeout=TIMEOUT_S)
            kill.stderr = err.decode(errors="replace")

    for kill in KILLS:
        assert kill.process is not None
        assert kill.fired, f"{kill.name}: the run ended before its trigger ({kill.stderr})"
        leftovers = check_folder(kill, old)
        if kill.sig == signal.SIGINT:
            # Ctrl-C: the write stops cleanly, its temporary file removed, exit code 130.
            assert kill.process.returncode == 130, kill.stderr
            assert "interrupted" in kill.stderr
            assert leftovers == []
        else:
            assert kill.process.returncode == -signal.SIGKILL
            if kill.mid_write_of is not None:
                # Its temporary file stays, under a name of its own; the target is the old one.
                assert [_atomic.temp_target(n) for n in leftovers] == [kill.mid_write_of], leftovers
                target = kill.mid_write_of
                assert (kill.folder / target).read_bytes() == old[target]

    # The next write into a folder clears what the killed one left, and completes.
    folder = KILLS[0].folder
    assert any(_atomic.temp_target(p.name) for p in folder.iterdir())
    old_result.write(folder)
    assert sorted(p.name for p in folder.iterdir()) == sorted(OUTPUTS)
    assert (folder / "trajectory.csv").read_bytes() == old["trajectory.csv"]


def test_stale_temporary_files_are_removed_only_for_the_targets_named(tmp_path: Path) -> None:
    stale = tmp_path / ".trajectory.csv.0123456789ab.tmp"
    other = tmp_path / ".notes.txt.0123456789ab.tmp"  # not an output of this write
    lookalike = tmp_path / ".trajectory.csv.tmp"  # no token: not made by _atomic
    for path in (stale, other, lookalike):
        path.write_text("x", encoding="utf-8")
    assert _atomic.temp_target(stale.name) == "trajectory.csv"
    assert _atomic.temp_target(lookalike.name) is None
    removed = _atomic.remove_stale_temps(tmp_path, ["trajectory.csv", "summary.json"])
    assert removed == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([other.name, lookalike.name])
    assert _atomic.remove_stale_temps(tmp_path / "missing", ["x"]) == []
    # A temporary file made by _atomic is recognised by the same rule.
    fd, temp = _atomic._create_temp(tmp_path / "summary.json")
    os.close(fd)
    assert _atomic.temp_target(temp.name) == "summary.json"
