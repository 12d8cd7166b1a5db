"""Monte-Carlo sweeps (issue 13): sweep files, their expansion, determinism, resume, output."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import sweeps
from handpos.cli import main

# The paper's case, shortened: 3000 steps a run, so a sweep of tens of runs takes milliseconds.
SHORT: dict[str, Any] = {
    "base": "paper", "seed": 7, "samples": 3, "duration_s": 30.0,
    "vary": {"initial.heading_deg": {"grid": [0.0, 270.0, 4]},
             "current.velocity[1]": {"values": [0.0, 0.16]},
             "initial.hand_position[1]": {"uniform": [-60.0, 60.0]}},
}
# Long enough (the paper's 600 s) for the runs to converge: the figures and summary have both.
FULL: dict[str, Any] = {
    "base": "paper", "seed": 1, "samples": 4,
    "vary": {"initial.hand_position": {"disk": {"centre": [0.0, 0.0], "radius": 80.0}},
             "initial.heading_deg": {"grid": [0.0, 300.0, 6]}},
}


def assert_tables_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert list(a) == list(b)
    for key in a:
        assert a[key].dtype == b[key].dtype, key
        if a[key].dtype.kind == "f":  # bit for bit, NaN included
            assert np.array_equal(a[key].view(np.int64), b[key].view(np.int64)), key
        else:
            assert np.array_equal(a[key], b[key]), key


# ------------------------------------------------------------------------------ expansion
def test_expansion_is_the_product_times_the_samples_in_run_order() -> None:
    spec = sweeps.load_sweep(SHORT)
    assert spec.runs == 4 * 2 * 3
    assert spec.varied == ("initial.heading_deg", "current.velocity[1]",
                           "initial.hand_position[1]")
    values = spec.values()
    # run r is at point r // samples; the first key varies slowest
    assert values["initial.heading_deg"].tolist() == [h for h in (0.0, 90.0, 180.0, 270.0)
                                                     for _ in range(6)]
    assert values["current.velocity[1]"].tolist() == [v for _ in range(4) for v in (0.0, 0.16)
                                                     for _ in range(3)]
    drawn = values["initial.hand_position[1]"]
    assert np.all((drawn >= -60.0) & (drawn < 60.0)) and len(np.unique(drawn)) == spec.runs
    # a run's draws depend on (seed, run) only: any subset of runs gives the same values
    subset = spec.values([23, 5, 11])
    assert subset["initial.hand_position[1]"].tolist() == drawn[[23, 5, 11]].tolist()
    other = sweeps.load_sweep({**SHORT, "seed": 8}).values()
    assert not np.array_equal(other["initial.hand_position[1]"], drawn)


def test_a_disk_is_drawn_over_its_area_and_a_run_rebuilds_its_scenario() -> None:
    spec = sweeps.load_sweep({**FULL, "samples": 500, "vary": {
        "initial.hand_position": {"disk": {"centre": [10.0, -5.0], "radius": 30.0}}}})
    values = spec.values()
    x, y = values["initial.hand_position[0]"], values["initial.hand_position[1]"]
    r = np.hypot(x - 10.0, y + 5.0)
    assert r.max() <= 30.0
    assert 0.4 < np.mean(r < 30.0 / math.sqrt(2)) < 0.6  # half the area inside r / sqrt 2
    scenario = spec.scenario(17)
    assert scenario.initial.hand_position_m == (x[17], y[17])
    assert scenario.initial.heading_deg == 45.0  # the base's
    with pytest.raises(IndexError):
        spec.scenario(500)


def test_noise_and_a_drifting_current_get_a_seed_per_run() -> None:
    spec = sweeps.load_sweep({"base": "lauv-realistic", "samples": 4, "duration_s": 20.0,
                              "vary": {"initial.heading_deg": {"values": [0.0, 90.0]}}})
    assert spec.seeded == ("noise.seed", "current.seed")
    values = spec.values()
    assert len(np.unique(values["noise.seed"])) == 8
    assert len(np.unique(values["current.seed"])) == 8
    assert spec.scenario(3).noise.seed == int(values["noise.seed"][3])
    a = handpos.sweep(spec, workers=1, chunk_runs=3)
    b = handpos.sweep(spec, workers=2)
    assert_tables_equal(a.table, b.table)
    # the noise differs between the samples of one point
    assert len(np.unique(a.table["final_cross_m"][:4])) == 4


# ------------------------------------------------------------------------------ determinism
def test_the_table_is_the_same_whatever_the_workers_and_chunks() -> None:
    first = handpos.sweep(SHORT, workers=1, chunk_runs=5)
    assert first.complete and len(first) == 24
    assert first.table["run"].tolist() == list(range(24))
    for workers, chunk_runs in ((2, 7), (2, None), (None, 1), (1, None)):
        again = handpos.sweep(SHORT, workers=workers, chunk_runs=chunk_runs)
        assert_tables_equal(first.table, again.table)
    assert first.summary["runs"] == 24 and first.summary["finished"] == 24


def test_rows_are_the_batch_engines_for_the_runs_scenarios() -> None:
    result = handpos.sweep(SHORT, chunk_runs=24)
    spec = result.spec
    simulators = [spec.scenario(r).build()[2] for r in (0, 13, 23)]
    direct = handpos._handpos.run_batch(simulators, spec.duration_s, workers=1)
    for i, run in enumerate((0, 13, 23)):
        assert direct["final_cross_m"][i] == result.table["final_cross_m"][run]
        assert bool(direct["converged"][i]) == bool(result.table["converged"][run])


# ------------------------------------------------------------------------------ errors
@pytest.mark.parametrize(("vary", "words"), [
    ({"initial.heading_degs": {"grid": [0, 1, 2]}},
     'vary."initial.heading_degs": no such scenario key (did you mean \'initial.heading_deg\'?)'),
    ({"initial.hand_position": {"uniform": [0.0, 1.0]}},
     'vary."initial.hand_position": is a vector of 2 entries'),
    ({"initial.hand_position[2]": {"uniform": [0.0, 1.0]}}, "index 2 out of range"),
    ({"controller.hand_distance": {"values": [1.0, -1.0]}},
     'vary."controller.hand_distance" = -1.0: paper.toml: [controller] hand_distance: must be > 0'),
    ({"trajectory.speed": {"grid": [0.0, 1.0, 3]}}, 'vary."trajectory.speed" = 0.0'),
    ({"controller.hand_distance": {"uniform": [2.0, 1.0]}}, "lo < hi"),
    ({"controller.hand_distance": {"grid": [1.0, 2.0]}}, 'vary."controller.hand_distance".grid'),
    ({"controller.kp": {"values": [1.0], "grid": [1, 2, 3]}}, "give exactly one of"),
    ({"simulation.duration": {"values": [10.0]}}, "duration_s sets it"),
    ({"initial.heading_deg": {"values": ["north"]}}, 'vary."initial.heading_deg".values[0]'),
    ({"noise.seed": {"values": [1, 2]}}, "vary the sweep's `seed` instead"),
])
def test_bad_keys_and_values_are_refused_by_name(vary: dict[str, Any], words: str) -> None:
    with pytest.raises(handpos.SweepError) as caught:
        sweeps.load_sweep({"base": "paper", "vary": vary})
    assert words in str(caught.value)
    assert caught.value.key == next(iter(vary))


def test_bad_top_level_keys_are_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(handpos.SweepError, match=r"sample: unknown key \(did you mean 'samples'"):
        sweeps.load_sweep({"base": "paper", "sample": 3})
    with pytest.raises(handpos.SweepError, match="base: 'papr' is neither"):
        sweeps.load_sweep({"base": "papr"})
    path = tmp_path / "bad.toml"
    path.write_text('base = "paper"\nseed = -1\n')
    with pytest.raises(handpos.SweepError, match=r"bad.toml: seed: "):
        sweeps.load_sweep(path)


def test_a_value_or_a_combination_that_fails_names_it() -> None:
    with pytest.raises(handpos.SweepError,
                       match=r'vary."simulation.dt" = 0.5: .*dt: must not exceed duration'):
        sweeps.load_sweep({"base": "paper", "duration_s": 0.2,
                           "vary": {"simulation.dt": {"values": [0.5]}}})
    # each limit is fine with the base's other one ([0, 10]); [8, 5], run 2, is not
    with pytest.raises(handpos.SweepError, match=r"run 2 \(actuators.thrust\[0\] = 8.0, "
                       r"actuators.thrust\[1\] = 5.0\): .*\[actuators\] thrust: expected "
                       r"\[min, max\] with min < max"):
        handpos.sweep({"base": "lauv-realistic", "duration_s": 1.0,
                       "vary": {"actuators.thrust[0]": {"values": [0.0, 8.0]},
                                "actuators.thrust[1]": {"values": [5.0, 10.0]}}})


def test_base_is_relative_to_the_sweep_file(tmp_path: Path) -> None:
    (tmp_path / "scenarios").mkdir()
    scenario = handpos.Scenario.paper()
    (tmp_path / "scenarios" / "mine.toml").write_text(scenario.to_toml_str())
    (tmp_path / "s.toml").write_text('base = "scenarios/mine.toml"\nduration_s = 5.0\n'
                                     '[vary]\n"controller.hand_distance" = { values = [0.5, 2.0] }\n')
    spec = sweeps.load_sweep(tmp_path / "s.toml")
    assert spec.runs == 2 and spec.base_scenario.controller == scenario.controller
    assert spec.base_scenario.simulation.duration_s == spec.duration_s == 5.0


# ------------------------------------------------------------------------------ resume
class Stop:
    """A progress callback that presses Ctrl-C once ``after`` runs have finished."""

    def __init__(self, after: int) -> None:
        self.after = after

    def __call__(self, done: int, total: int) -> None:
        if done >= self.after:
            raise KeyboardInterrupt


def test_an_interrupted_sweep_resumes_to_the_uninterrupted_table(tmp_path: Path) -> None:
    whole = handpos.sweep(SHORT, chunk_runs=4)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt) as caught:
        handpos.sweep(SHORT, out=out, chunk_runs=4, progress=Stop(9))
    partial = caught.value.partial  # type: ignore[attr-defined]
    assert 9 <= len(partial) < 24 and not partial.complete
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["finished"] == len(partial)
    # while the resume store holds its runs, a changed sweep file is refused in the folder
    with pytest.raises(handpos.SweepError, match="holds the runs of another sweep"):
        handpos.sweep({**SHORT, "seed": 8}, out=out)
    # and so is another convergence criterion, from the file or a keyword: its rows would be
    # judged differently
    with pytest.raises(handpos.SweepError, match="convergence criterion"):
        handpos.sweep(SHORT, out=out, position_tolerance_m=0.2)
    with pytest.raises(handpos.SweepError, match="convergence criterion"):
        handpos.sweep({**SHORT, "criterion": {"window_fraction": 0.2}}, out=out)
    # the default criterion written out in the file is the same criterion: it resumes
    defaults = {"window_fraction": 0.1, "position_tolerance_m": 0.1,
                "heading_tolerance_deg": 1.0, "yaw_rate_tolerance_deg_s": 0.5}
    seen: list[int] = []
    resumed = handpos.sweep({**SHORT, "criterion": defaults}, out=out, chunk_runs=5,
                            progress=lambda done, total: seen.append(done))
    assert seen[0] > len(partial) - 1 and seen[-1] == 24  # the finished runs were not rerun
    assert_tables_equal(whole.table, resumed.table)
    assert resumed.resumed == len(partial)
    assert json.loads((out / "summary.json").read_text())["complete"] is True
    # complete: the resume store is gone, and the same call runs the sweep afresh
    assert not (out / sweeps.STATE_DIR).exists()
    again = handpos.sweep(SHORT, out=out, chunk_runs=12, keep_cache=True)
    assert again.resumed == 0 and len(list((out / sweeps.STATE_DIR).glob("chunk-*.npz"))) == 2


def test_ctrl_c_in_the_command_keeps_the_runs_and_the_same_command_resumes(
        tmp_path: Path) -> None:
    sweep_file = tmp_path / "long.toml"
    # 400 runs of 30,000 steps on one worker: chunks of 100 runs, about 0.4 s each, so that
    # Ctrl-C after the first one lands well before the end
    sweep_file.write_text('base = "paper"\nseed = 3\nsamples = 400\nduration_s = 300.0\n[vary]\n'
                          '"initial.heading_deg" = { uniform = [0.0, 360.0] }\n')
    out = tmp_path / "out"
    command = [sys.executable, "-m", "handpos", "sweep", str(sweep_file), "--out", str(out),
               "--quiet", "--workers", "1"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    state = out / sweeps.STATE_DIR
    deadline = time.monotonic() + 60
    while not list(state.glob("chunk-*.npz")) and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "runs finished, kept in" in err and "the same command resumes" in err
    kept = json.loads((out / "summary.json").read_text())
    assert 0 < kept["finished"] < 400
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not state.exists()  # complete: the resume store is removed
    whole = handpos.sweep(sweep_file, workers=2)
    table = _read_csv(out / "runs.csv")
    assert [int(v) for v in table["run"]] == list(range(400))
    for key in ("initial.heading_deg", "final_cross_m", "settling_time_s"):
        assert np.array_equal(np.array(table[key], dtype=float), whole.table[key],
                              equal_nan=True), key


# ------------------------------------------------------------------------------ output
def _read_csv(path: Path) -> dict[str, list[str]]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return {name: [row[i] for row in rows[1:]] for i, name in enumerate(rows[0])}


@pytest.fixture(scope="module")
def full(tmp_path_factory: pytest.TempPathFactory) -> handpos.SweepResult:
    return handpos.sweep(FULL, out=tmp_path_factory.mktemp("full"))


def test_runs_csv_and_parquet_hold_the_table(full: handpos.SweepResult) -> None:
    assert full.out is not None
    table = _read_csv(full.out / "runs.csv")
    names = list(table)
    assert names[:4] == ["run", "initial.hand_position[0]", "initial.hand_position[1]",
                         "initial.heading_deg"]
    assert names[4:] == handpos._handpos.BATCH_COLUMNS
    assert table["run"] == [str(r) for r in range(24)]
    for key in ("initial.hand_position[0]", "settling_time_s", "max_abs_thrust_n"):
        assert np.array_equal(np.array(table[key], dtype=float), full.table[key], equal_nan=True)
    assert set(table["converged"]) <= {"true", "false"}
    import pyarrow.parquet as pq

    parquet = pq.read_table(full.out / "runs.parquet").to_pydict()
    assert list(parquet) == names
    assert parquet["final_along_m"] == full.table["final_along_m"].tolist()


def test_summary_json_answers_the_question(full: handpos.SweepResult) -> None:
    assert full.out is not None
    summary = json.loads((full.out / "summary.json").read_text())
    assert summary == full.summary
    converged = full.table["converged"]
    assert summary["runs"] == 24 and summary["complete"] is True
    assert summary["converged"] == int(converged.sum())
    assert summary["fraction_converged"] == pytest.approx(converged.mean())
    settle = full.table["settling_time_s"][converged]
    assert summary["settling_time_s"]["p50"] == pytest.approx(np.median(settle))
    assert summary["seed"] == 1 and summary["spec"]["vary"]["initial.heading_deg"] == {
        "grid": [0.0, 300.0, 6]}
    heading = summary["keys"]["initial.heading_deg"]
    assert heading["kind"] == "grid" and heading["distinct"] == 6
    if converged.all():
        assert heading["converged_ranges"] == [[0.0, 300.0]]


def test_converged_ranges() -> None:
    x = np.array([3.0, 1.0, 2.0, 2.0, 4.0, 5.0])
    ok = np.array([True, True, True, False, True, True])
    assert sweeps_output().converged_ranges(x, ok) == [[1.0, 1.0], [3.0, 5.0]]
    assert sweeps_output().converged_ranges(x, np.ones(6, bool)) == [[1.0, 5.0]]


def sweeps_output() -> Any:
    from handpos import _sweep_output

    return _sweep_output


def _pixel_spread(path: Path) -> float:
    from matplotlib.image import imread

    pixels = imread(path)
    return float(pixels[..., :3].std())


def test_figures_exist_and_are_not_blank(full: handpos.SweepResult) -> None:
    assert full.out is not None
    for name in ("region-of-attraction.png", "settling-time.png"):
        assert _pixel_spread(full.out / name) > 0.05, name
    assert not (full.out / "condition-13.png").exists()  # no key of (13) is varied


def test_a_sweep_of_the_speed_draws_where_condition_13_holds(tmp_path: Path) -> None:
    result = handpos.sweep({"base": "paper", "duration_s": 30.0, "vary": {
        "trajectory.speed": {"grid": [0.5, 1.1, 4]}, "current.velocity[1]": {"values": [0.0, 0.16]}
    }}, out=tmp_path)
    holds = result.table["eq13_holds"]
    # (13) with the LAUV: u_d < Y2 / Y1 = 0.82 m/s without a cross current (ERRATA)
    speed = result.table["trajectory.speed"]
    assert holds[(speed < 0.8) & (result.table["current.velocity[1]"] == 0.0)].all()
    assert not holds[speed > 1.0].any()
    assert result.summary["condition_13"]["runs_where_it_holds"] == int(holds.sum())
    assert _pixel_spread(tmp_path / "condition-13.png") > 0.05
    # one varied key: the figures are drawn along it
    one = handpos.sweep({"base": "paper", "duration_s": 30.0, "vary": {
        "controller.hand_distance": {"grid": [0.5, 3.0, 5]}}}, out=tmp_path / "one")
    for name in ("region-of-attraction.png", "settling-time.png", "condition-13.png"):
        assert _pixel_spread(tmp_path / "one" / name) > 0.05, name
    assert len(one) == 5


def test_an_ilos_sweep_has_no_condition_13_and_a_current_no_heading_holds_is_a_row(
        tmp_path: Path) -> None:
    # ILOS is not Theorem 1's controller: no (13) column, figure or summary entry. A cross
    # current of 1.5 m/s (> u_d) has no ILOS steady state: that run is "not converged", as a
    # single run of it says, and the others run.
    data = handpos.Scenario.paper().to_dict()
    data["controller"] = {"mode": "ilos"}
    base = tmp_path / "ilos.toml"
    base.write_text(handpos.Scenario.from_dict(data).to_toml_str())
    result = handpos.sweep({"base": str(base), "duration_s": 60.0, "vary": {
        "trajectory.speed": {"values": [0.6, 1.0]},
        "current.velocity[1]": {"values": [0.16, 1.5]}}}, out=tmp_path / "out")
    assert "eq13_holds" not in result.table
    assert not (tmp_path / "out" / "condition-13.png").exists()
    strong = result.table["current.velocity[1]"] == 1.5
    assert strong.sum() == 2 and not result.table["converged"][strong].any()
    alone = result.scenario(int(np.flatnonzero(strong)[0])).run()
    assert alone.summary["converged"] is False


# ------------------------------------------------------------------------------ command line
def test_the_command_writes_and_prints_a_summary(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 30.0\nsamples = 2\n[vary]\n'
                          '"initial.heading_deg" = { grid = [0.0, 180.0, 3] }\n')
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "runs " in printed and "converged" in printed and "initial.heading_deg" in printed
    assert "wrote runs.csv" in printed
    assert (tmp_path / "out" / "runs.csv").exists()
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_the_command_names_the_bad_key(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    sweep_file = tmp_path / "bad.toml"
    sweep_file.write_text('base = "paper"\n[vary]\n"initial.heading_degs" = { values = [1.0] }\n')
    assert main(["sweep", str(sweep_file)]) == 2
    err = capsys.readouterr().err
    assert 'vary."initial.heading_degs": no such scenario key' in err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_no_progress_bar_when_not_a_terminal(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    handpos.sweep(SHORT, quiet=False)  # pytest's stderr is not a terminal
    assert capsys.readouterr().err == ""


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_the_progress_bar_shows_on_a_terminal(tmp_path: Path) -> None:
    import fcntl  # POSIX only, as the pseudo-terminal
    import struct
    import termios

    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text('base = "paper"\nduration_s = 30.0\nsamples = 40\n[vary]\n'
                          '"initial.heading_deg" = { uniform = [0.0, 360.0] }\n')
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    shown: list[bytes] = []

    def read() -> None:  # the terminal's side, read as the sweep writes (its buffer is small)
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the writer closed
                return
            if not chunk:
                return
            shown.append(chunk)

    reader = threading.Thread(target=read)
    reader.start()
    process = subprocess.run([sys.executable, "-m", "handpos", "sweep", str(sweep_file), "--out",
                              str(tmp_path / "out")], stderr=slave, stdout=subprocess.DEVNULL,
                             env=env, timeout=120)
    os.close(slave)
    reader.join(timeout=10)
    os.close(master)
    text = b"".join(shown)
    assert process.returncode == 0
    assert b"handpos sweep: 100%" in text and b"40/40" in text and b"run/s" in text
