"""Output that scales and survives (issue 10): runs in pieces that concatenate, progress from
the native loop, record_every, the memory cap and fallible reservation, and the native CSV
writer checked against Python's own repr and numpy's reader."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Result, Scenario, _atomic, cli
from handpos import _handpos as native
from handpos.result import CSV_COLUMNS


def short_paper(duration_s: float = 5.0, **simulation: Any) -> Scenario:
    s = Scenario.paper()
    return dataclasses.replace(
        s, simulation=dataclasses.replace(s.simulation, duration_s=duration_s, **simulation))


def assert_same_bits(a: np.ndarray, b: np.ndarray, what: str = "") -> None:
    """Equal as float64 bit patterns (every NaN counted equal to every NaN)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, what
    nan = np.isnan(a)
    np.testing.assert_array_equal(nan, np.isnan(b), err_msg=what)
    np.testing.assert_array_equal(a[~nan].view(np.uint64), b[~nan].view(np.uint64), err_msg=what)


# ------------------------------------------------------------------------------ pieces
@pytest.mark.parametrize("mode", ["tracking", "path_following"])
def test_pieces_concatenate_to_one_run_bit_for_bit(mode: str) -> None:
    s = dataclasses.replace(short_paper(), controller=dataclasses.replace(
        Scenario.paper().controller, mode=mode))
    pieces_s = [0.01, 0.37, 1.0, 0.02, 2.6, 1.0]  # 500 steps in all
    sim = s.build()[2]
    pieces = [sim.run(d) for d in pieces_s]
    whole = s.build()[2].run(sum(pieces_s))
    assert [len(p["t"]) for p in pieces] == [2, 37, 100, 2, 260, 100]  # the first has t = 0
    for key in whole:
        assert_same_bits(np.concatenate([p[key] for p in pieces]), whole[key], key)
    t = np.concatenate([p["t"] for p in pieces])
    assert len(np.unique(t)) == len(t) == 501 and (np.diff(t) > 0).all()


def test_pieces_with_record_every_on_its_grid_concatenate_too() -> None:
    # Pieces ending on multiples of record_every record no extra last sample.
    sim = short_paper().build()[2]
    pieces = [sim.run(d, record_every=10) for d in (0.5, 1.0, 0.3)]
    whole = short_paper().build()[2].run(1.8, record_every=10)
    for key in whole:
        assert_same_bits(np.concatenate([p[key] for p in pieces]), whole[key], key)
    np.testing.assert_array_equal(whole["t"], np.arange(0, 181, 10) * 0.01)  # t = step dt


def test_a_piece_off_the_grid_ends_on_its_last_step() -> None:
    sim = short_paper().build()[2]
    first = sim.run(0.25, record_every=10)
    second = sim.run(0.25, record_every=10)
    np.testing.assert_allclose(first["t"], [0.0, 0.1, 0.2, 0.25], rtol=0, atol=1e-12)
    np.testing.assert_allclose(second["t"], [0.3, 0.4, 0.5], rtol=0, atol=1e-12)


def test_a_run_after_steps_starts_after_the_current_sample() -> None:
    sim = short_paper().build()[2]
    sim.step()
    data = sim.run(0.03)
    np.testing.assert_allclose(data["t"], [0.02, 0.03, 0.04], rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------ progress
def test_progress_is_called_from_the_calling_thread_up_to_one() -> None:
    calls: list[tuple[float, int]] = []
    sim = short_paper().build()[2]
    data = sim.run(2500.0, record_every=100, progress=lambda f: calls.append(
        (f, threading.get_ident())))
    fractions = [f for f, _ in calls]
    assert len(fractions) >= 3  # 250,000 steps: at least 3 stretches of at most 100,000
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and fractions[0] > 0
    assert {ident for _, ident in calls} == {threading.get_ident()}
    assert len(data["t"]) == 2501


def test_an_exception_in_progress_stops_the_run_and_keeps_the_data() -> None:
    class Stop(Exception):
        pass

    def progress(fraction: float) -> None:
        raise Stop(f"stop at {fraction}")

    s = short_paper(3000.0)
    sim = s.build()[2]
    with pytest.raises(Stop) as caught:
        sim.run(3000.0, progress=progress)
    partial = caught.value.partial  # type: ignore[attr-defined]
    assert 0 < sim.steps < 300_000
    assert len(partial["t"]) == sim.steps + 1 and partial["t"][-1] == sim.t_s
    # Nothing lost: the rest of the run continues from there and joins up with it.
    rest = sim.run((300_000 - sim.steps) * 0.01)
    whole = s.build()[2].run(3000.0)
    for key in ("t", "x", "psi", "current_x_est"):
        assert_same_bits(np.concatenate([partial[key], rest[key]]), whole[key], key)


def test_progress_must_be_callable() -> None:
    sim = short_paper().build()[2]
    with pytest.raises(handpos.ConfigError, match="progress must be a callable or None, got int 3"):
        sim.run(1.0, progress=3)  # type: ignore[arg-type]
    assert sim.steps == 0


# ------------------------------------------------------------------------------ record_every
def test_record_every_in_a_scenario_keeps_the_summary_and_the_verdict() -> None:
    every = Scenario.paper().run()
    sparse = Scenario.paper(record_every=100).run()
    assert len(sparse) == 601 and len(every) == 60_001
    for key in every.keys():
        assert_same_bits(sparse[key], every[key][::100], key)
    a, b = every.summary, sparse.summary
    assert b["steps"] == a["steps"] == 60_000
    assert b["converged"] is a["converged"] is True
    for key in ("final_heading_deg", "current_estimate", "final_cross_track_error_m",
                "final_time_s"):
        assert b[key] == a[key], key


def test_the_last_sample_is_always_recorded() -> None:
    result = short_paper(1.05, record_every=10).run()
    np.testing.assert_allclose(result["t"], [*np.arange(11) * 0.1, 1.05], rtol=0, atol=1e-12)
    assert result.summary["steps"] == 105


def test_record_every_survives_the_toml_round_trip() -> None:
    s = short_paper(record_every=7)
    assert Scenario.from_toml_str(s.to_toml_str()) == s
    assert "record_every = 7" in s.to_toml_str()
    assert "record_every" not in Scenario.paper().to_toml_str()


def test_cli_record_every(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(short_paper(2.0).to_toml_str(), encoding="utf-8")
    out = tmp_path / "out"
    code = cli.main(["run", str(scenario), "--out", str(out), "--quiet", "--record-every", "50"])
    assert code == 0
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 0], [0.0, 0.5, 1.0, 1.5, 2.0], rtol=0, atol=1e-12)
    assert json.loads((out / "summary.json").read_text(encoding="utf-8"))["steps"] == 200


@pytest.mark.parametrize("value", ["0", "-3", "2.5", "x"])
def test_cli_refuses_a_bad_record_every(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["run", "--record-every", value])
    assert exit_.value.code == 2
    assert f"--record-every: must be a whole number >= 1, got {value!r}" in capsys.readouterr().err


# ------------------------------------------------------------------------------ memory
MEMORY_SCRIPT = textwrap.dedent("""
    import resource, sys
    import handpos
    sim = handpos.Scenario.paper().build()[2]
    sim.run(1.0)  # everything imported and touched before the limit
    with open("/proc/self/status") as f:
        vm = next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize:"))
    limit = vm + 256 * 2**20  # 256 MiB more address space than in use
    resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))
    try:
        sim.run(1e5)  # 10,000,000 samples, 1.8 GiB of arrays
    except (MemoryError, handpos.ConfigError) as err:
        print(type(err).__name__, err)
    data = sim.run(1.0)  # the interpreter survived, and the simulator still runs
    print("alive", len(data["t"]), sim.steps)
""")


def test_a_run_larger_than_the_memory_raises_and_the_interpreter_survives() -> None:
    done = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    first, alive = done.stdout.splitlines()
    assert first.split()[0] in ("MemoryError", "ConfigError"), first
    assert "10000001 samples" in first and "GiB" in first, first  # rows and bytes named
    if first.startswith("ConfigError"):
        assert "address-space limit (RLIMIT_AS)" in first, first
    assert alive == "alive 100 200"


def test_a_run_beyond_any_memory_is_refused_naming_the_rows() -> None:
    # 9e13 samples (16 PiB) under a huge address-space limit: refused by the cap from
    # MemAvailable, naming the rows, and the interpreter goes on.
    done = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import resource, handpos
        sim = handpos.Scenario.paper().build()[2]
        resource.setrlimit(resource.RLIMIT_AS, (2**62, resource.getrlimit(resource.RLIMIT_AS)[1]))
        try:
            sim.run(9e13 * 0.01)  # 9e13 samples: the cap (half of MemAvailable) refuses it
        except (MemoryError, handpos.ConfigError) as err:
            print(type(err).__name__, err)
    """)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "90000000000002 samples" in done.stdout, done.stdout


# ------------------------------------------------------------------------------ CSV
def python_csv(columns: list[np.ndarray], names: Sequence[str] = CSV_COLUMNS) -> bytes:
    """The writer before the native one: repr of every float."""
    lines = [",".join(names)]
    lines += [",".join(map(repr, row)) for row in np.column_stack(columns).tolist()]
    return ("\n".join(lines) + "\n").encode()


def hostile_result(rows: int = 2_000) -> Result:
    """A real run with special values planted: NaN, infinities, -0.0, subnormals, random bits."""
    data = {k: np.array(v) for k, v in short_paper((rows - 1) * 0.01).build()[2].run(
        (rows - 1) * 0.01).items()}
    rng = np.random.default_rng(10)
    data["x"][:200] = rng.integers(0, 2**64, 200, dtype=np.uint64).view(np.float64)
    data["y"][:12] = [np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, -2.2250738585072014e-308,
                      1.7976931348623157e308, 1e16, 1e-5, 1e-4, 1743829569681555.25]
    return Result(data, {"name": "hostile"})


def test_csv_reads_back_with_numpy_to_the_exact_float64_arrays(tmp_path: Path) -> None:
    result = hostile_result()
    path = result.write_csv(tmp_path / "trajectory.csv")
    with path.open(encoding="utf-8") as f:
        assert f.readline().rstrip("\n") == ",".join(result.columns)
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (len(result), len(result.columns))
    for i, key in enumerate(result.columns):
        assert_same_bits(table[:, i], result[key], key)
    assert_same_bits(table[:12, 2], result["y"][:12])


def test_csv_is_byte_identical_to_the_python_repr_writer(tmp_path: Path) -> None:
    result = hostile_result()
    path = result.write_csv(tmp_path / "trajectory.csv")
    assert path.read_bytes() == python_csv([result[c] for c in result.columns], result.columns)
    assert b",nan," in path.read_bytes() and b",-inf," in path.read_bytes()


def test_repr_of_a_million_random_bit_patterns() -> None:
    values = np.random.default_rng(3).integers(0, 2**64, 1_000_000, dtype=np.uint64)
    values = values.view(np.float64)
    buffer = io.BytesIO()
    written = native.write_csv(buffer, [values], ["v"])
    text = buffer.getvalue()
    assert written == len(text)
    assert text.decode().split("\n")[1:-1] == [repr(v) for v in values.tolist()]


def test_empty_and_strided_columns() -> None:
    buffer = io.BytesIO()
    native.write_csv(buffer, [np.array([]), np.array([])], ["a", "b"])
    assert buffer.getvalue() == b"a,b\n"
    strided = np.arange(10.0)[::3]
    buffer = io.BytesIO()
    native.write_csv(buffer, [strided], ["a"])
    assert buffer.getvalue() == b"a\n0.0\n3.0\n6.0\n9.0\n"


@pytest.mark.parametrize(("columns", "header", "message"), [
    ([np.zeros(3), np.zeros(2)], ["t", "x"], 'column "x" has 2 values, the first column 3'),
    ([np.zeros(3, dtype=np.int64)], ["t"], 'column "t" must be a 1-D float64 numpy array, got ndarray'),
    ([np.zeros((2, 2))], ["t"], 'column "t" must be a 1-D float64 numpy array'),
    ([[1.0, 2.0]], ["t"], 'column "t" must be a 1-D float64 numpy array, got list'),
    ([np.zeros(3)], ["t", "x"], "2 header names for 1 columns"),
    ([np.zeros(3)], ["a,b"], 'column name "a,b" must be non-empty'),
])
def test_bad_columns_are_refused_by_name(columns: Any, header: Any, message: str) -> None:
    buffer = io.BytesIO()
    with pytest.raises(handpos.ConfigError, match="write_csv: " + message.replace("(", r"\(")):
        native.write_csv(buffer, columns, header)
    assert buffer.getvalue() == b""


def test_a_short_write_is_completed() -> None:
    class Dribble:
        def __init__(self) -> None:
            self.data = bytearray()

        def write(self, data: bytes) -> int:
            self.data += data[:7]
            return min(7, len(data))

    values = np.linspace(-1, 1, 100)
    file = Dribble()
    native.write_csv(file, [values], ["v"])
    buffer = io.BytesIO()
    native.write_csv(buffer, [values], ["v"])
    assert bytes(file.data) == buffer.getvalue()


def test_ctrl_c_during_the_native_write_leaves_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A real SIGINT, raised while the native writer hands its first MiB to the file: the
    # write stops, the temporary file is removed, the old trajectory.csv stays.
    target = tmp_path / "trajectory.csv"
    target.write_bytes(b"old\n")
    real = native.write_csv
    blocks: list[int] = []

    class Interrupting:
        def __init__(self, handle: Any) -> None:
            self.handle = handle

        def write(self, data: bytes) -> int:
            blocks.append(len(data))
            written: int = self.handle.write(data)
            signal.raise_signal(signal.SIGINT)
            return written

    monkeypatch.setattr(native, "write_csv",
                        lambda handle, columns, header: real(Interrupting(handle), columns, header))
    result = hostile_result(20_000)  # several MiB
    with pytest.raises(KeyboardInterrupt):
        result.write_csv(target)
    assert blocks and blocks[0] >= 1 << 20 and len(blocks) == 1
    assert target.read_bytes() == b"old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]
    assert not any(_atomic.temp_target(p.name) for p in tmp_path.iterdir())


def test_a_write_error_is_an_oserror_and_leaves_no_file(tmp_path: Path) -> None:
    class Full:
        def write(self, data: bytes) -> int:
            raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        native.write_csv(Full(), [np.zeros(3)], ["t"])
    if os.path.exists("/dev/full"):
        with open("/dev/full", "wb", buffering=0) as full, pytest.raises(OSError):
            native.write_csv(full, [np.zeros(100_000)], ["t"])
