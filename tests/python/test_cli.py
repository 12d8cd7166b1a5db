"""The ``handpos`` command end to end (needs handpos._handpos; see conftest.py)."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
import handpos.scenario
from handpos import Scenario, cli
from handpos._format import float_text, tidy

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURES = ("path.png", "states.png", "errors.png", "inputs.png")


@dataclasses.dataclass
class Completed:
    code: int
    out: str
    err: str


def run_cli(args: Sequence[str]) -> Completed:
    """``main(args)`` in this process, capturing stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(list(args))
        except SystemExit as exit_:  # argparse: --version, usage errors
            code = exit_.code if isinstance(exit_.code, int) else 1
    return Completed(code, out.getvalue(), err.getvalue())


def write_scenario(path: Path, name: str = "test", **tables: dict[str, Any]) -> Path:
    """The paper's scenario with some keys of some tables changed, as a TOML file."""
    data = Scenario.paper().to_dict()
    data["name"] = name
    for table, values in tables.items():
        data[table].update(values)
    path.write_text(Scenario.from_dict(data).to_toml_str(), encoding="utf-8")
    return path


def assert_no_traceback(completed: Completed) -> None:
    assert "Traceback" not in completed.err + completed.out


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Completed, Path]:
    """``handpos run --out DIR``: the full 600 s paper case, once per session."""
    out = tmp_path_factory.mktemp("cli") / "paper"
    return run_cli(["run", "--out", str(out)]), out


# ------------------------------------------------------------------------------ run, paper
def test_paper_run_succeeds_with_a_warning(paper_run: tuple[Completed, Path]) -> None:
    completed, out = paper_run
    assert completed.code == 0, completed.err
    assert_no_traceback(completed)
    warnings = [line for line in completed.err.splitlines()
                if line.startswith("handpos: warning:")]
    # docs/ERRATA.md: the paper case violates (13) (and the proof's d > c, the same condition)
    assert warnings and any("13" in line for line in warnings)
    assert all("value" in line and "bound" in line for line in warnings)
    assert "predicted" in completed.out and "reached" in completed.out
    assert "-8.66" in completed.out
    assert str(out) in completed.out


def test_paper_run_files(paper_run: tuple[Completed, Path]) -> None:
    _, out = paper_run
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["trajectory.csv", "summary.json", *FIGURES])
    with (out / "trajectory.csv").open(encoding="utf-8") as handle:
        # The header issue 3 specifies, the commanded inputs issue 11 adds after it and the
        # rest of the Result's columns (issue 17), written out here rather than taken from
        # the package.
        assert handle.readline().rstrip("\n") == (
            "t,x,y,psi,u_r,v_r,r,hx,hy,ref_x,ref_y,tau_u,tau_r,thrust,rudder,"
            "current_x_est,current_y_est,cross_track_error,along_track_error,thrust_cmd,rudder_cmd,"
            "integral_along,integral_cross,mu_along,mu_cross,current_cross_est,current_x,current_y,"
            "leg,thrust_sat,rudder_sat,schedule_delay")
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape == (60_001, 32)
    assert np.isfinite(table).all()
    np.testing.assert_allclose(table[:, 0], np.arange(60_001) * 0.01, atol=1e-9)
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000, name


def test_paper_run_summary(paper_run: tuple[Completed, Path]) -> None:
    _, out = paper_run

    def refuse(token: str) -> None:
        raise AssertionError(f"summary.json contains {token}")

    s = json.loads((out / "summary.json").read_text(encoding="utf-8"), parse_constant=refuse)
    assert s["name"] == "paper-case-study"
    assert s["crab_angle_deg"] == pytest.approx(-8.664, abs=0.01)
    assert s["predicted_heading_deg"] == pytest.approx(s["crab_angle_deg"], abs=1e-12)  # course 0
    assert s["final_heading_deg"] == pytest.approx(s["predicted_heading_deg"], abs=0.01)
    assert s["current_estimate"] == pytest.approx([-0.05, 0.16], abs=1e-3)
    assert s["true_current"] == [-0.05, 0.16]
    assert abs(s["final_cross_track_error_m"]) < 1e-3
    assert abs(s["final_along_track_error_m"]) < 1e-3
    assert s["report"]["ok"] is False
    # The same report as `handpos check` computes (one type everywhere).
    assert s["report"] == handpos.result.to_json_safe(Scenario.paper().check())
    conditions = {c["name"]: c for c in s["report"]["conditions"]}
    assert all({"equation", "value", "bound", "holds"} <= set(c) for c in conditions.values())
    assert [name for name, c in conditions.items() if not c["holds"]] == ["eq13_speed"]
    assert conditions["eq13_speed"]["value"] == pytest.approx(1.062, abs=1e-3)
    assert conditions["eq13_speed"]["bound"] == pytest.approx(0.82, abs=1e-3)
    assert (s["steps"], s["dt"], s["duration"], s["sampling"]) == (60_000, 0.01, 600.0, "hold")
    assert s["diverged"] is False and s["error"] is None
    assert s["report"]["steady_state"]["crab_angle_rad"] == pytest.approx(math.radians(s["crab_angle_deg"]))


def test_strict_refuses_the_paper_case(tmp_path: Path) -> None:
    completed = run_cli(["run", "--strict", "--out", str(tmp_path / "out")])
    assert completed.code == 1
    assert "handpos: error:" in completed.err and "--strict" in completed.err
    assert not (tmp_path / "out").exists()
    assert_no_traceback(completed)


# ------------------------------------------------------------------------------ check
def test_check_paper_case_fails_condition_13() -> None:
    completed = run_cli(["check"])
    assert completed.code == 1
    lines = completed.out.splitlines()
    header = next(line for line in lines if "value" in line and "bound" in line)
    assert "holds" in header
    failing = [line for line in lines if " NO " in f"{line} "]
    assert failing and any("13" in line for line in failing)


def test_check_half_speed_holds(tmp_path: Path) -> None:
    path = write_scenario(tmp_path / "slow.toml", trajectory={"speed": 0.5})
    completed = run_cli(["check", str(path)])
    assert completed.code == 0, completed.out
    assert " NO " not in completed.out


def test_check_table_is_aligned() -> None:
    lines = [line for line in run_cli(["check"]).out.splitlines() if line.startswith("  ")]
    header = lines[0]
    for column in ("value", "bound"):  # right-aligned numbers end under their header
        end = header.index(column) + len(column)
        for line in lines[1:]:
            assert line[end - 1] != " " and (len(line) == end or line[end] == " "), line


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("command", ["run", "check"])
def test_bad_scenario_exits_2(tmp_path: Path, command: str) -> None:
    path = tmp_path / "bad.toml"
    text = Scenario.paper().to_toml_str().replace("kp = [0.5, 0.5]", "kp = [0.5, 0.5, 0.5]")
    path.write_text(text, encoding="utf-8")
    completed = run_cli([command, str(path), *(["--out", str(tmp_path)] if command == "run"
                                               else [])])
    assert completed.code == 2
    assert completed.err == f"handpos: error: {path}: [controller] kp: expected 2 numbers, got 3\n"
    assert completed.out == ""


def test_invalid_toml_and_missing_file_exit_2(tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n", encoding="utf-8")
    for path in (broken, tmp_path / "missing.toml"):
        completed = run_cli(["run", str(path), "--out", str(tmp_path / "o")])
        assert completed.code == 2
        assert completed.err.startswith(f"handpos: error: {path}: ")
        assert_no_traceback(completed)


def test_bad_physics_exit_2(tmp_path: Path) -> None:
    data = Scenario.paper().to_dict()
    data["vessel"] = {"mass": [[19, 0, 0], [0, 34, 3.25], [0, 0, 2.1]],
                      "damping": [[2.4, 0, 0], [0, 23, -11.5], [0, 3.1, 9.7]],
                      "actuation": [[1, 0], [0, 19.2], [0, -7.68]]}
    path = tmp_path / "asym.toml"
    path.write_text(Scenario.from_dict(data).to_toml_str(), encoding="utf-8")
    completed = run_cli(["check", str(path)])
    assert completed.code == 2
    assert completed.err.startswith(f"handpos: error: {path}: [vessel]: ")
    assert_no_traceback(completed)


def test_usage_error_exits_2() -> None:
    assert run_cli(["run", "--no-such-option"]).code == 2
    assert run_cli([]).code == 2


# ------------------------------------------------------------------------------ divergence
def test_divergence_exits_3_and_writes_partial_data(tmp_path: Path) -> None:
    path = write_scenario(tmp_path / "divergent.toml", "divergent",
                          controller={"kv": [100.0, 100.0]},
                          simulation={"dt": 0.05, "duration": 100.0})
    out = tmp_path / "out"
    completed = run_cli(["run", str(path), "--out", str(out), "--quiet"])
    assert completed.code == 3
    assert_no_traceback(completed)
    error = [line for line in completed.err.splitlines() if line.startswith("handpos: error:")]
    assert len(error) == 1 and "diverged at step" in error[0] and "t = " in error[0]
    assert str(out) in error[0]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["diverged"] is True and summary["error"]
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    assert 1 <= table.shape[0] <= summary["divergence"]["step"] + 1
    for name in FIGURES:
        assert (out / name).read_bytes().startswith(PNG_SIGNATURE)


# ------------------------------------------------------------------------------ options
def test_default_output_folder_and_quiet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_scenario(tmp_path / "short.toml", "short run/1",
                          simulation={"duration": 2.0}, trajectory={"speed": 0.5})
    monkeypatch.chdir(tmp_path)
    completed = run_cli(["run", str(path), "--quiet"])
    assert completed.code == 0, completed.err
    # The conditions hold at 0.5 m/s, so --quiet prints nothing but the one warning a 2 s run
    # earns: it has not converged (still 47 m from the line).
    assert completed.out == ""
    assert completed.err.startswith("handpos: warning: the run did not converge: verdict: NOT"), completed.err
    assert completed.err.count("\n") == 1
    assert (tmp_path / "handpos-out" / "short-run-1" / "trajectory.csv").is_file()


def test_ctrl_c_exits_130(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    def interrupted(self: Scenario, *args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(Scenario, "run", interrupted)
    completed = run_cli(["run", "--out", str(tmp_path / "o")])
    assert completed.code == 130
    assert completed.err.splitlines()[-1] == "handpos: error: interrupted"


def test_ctrl_c_during_the_run_writes_what_was_recorded(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    original = Scenario.build

    class Interrupting:
        """Ctrl-C lands in the native run's progress callback at its first call."""

        def __init__(self, simulator: Any) -> None:
            self.simulator, self.calls = simulator, 0

        def __getattr__(self, name: str) -> Any:  # controller, dt_s, ...: the simulator's
            return getattr(self.simulator, name)

        def run(self, duration_s: float, record_every: int = 1, progress: Any = None,
                criterion: Any = None) -> Any:
            def interrupting(fraction: float) -> None:
                self.calls += 1
                raise KeyboardInterrupt

            return self.simulator.run(duration_s, record_every, interrupting, criterion=criterion)

    def build(self: Scenario) -> Any:
        vessel, controller, simulator = original(self)
        return vessel, controller, Interrupting(simulator)

    monkeypatch.setattr(Scenario, "build", build)
    out = tmp_path / "out"
    # 300,000 steps: the first call of progress comes after at most 100,000 of them.
    scenario = write_scenario(tmp_path / "long.toml", simulation={"duration": 3000.0})
    completed = run_cli(["run", str(scenario), "--out", str(out), "--quiet"])
    assert completed.code == 130
    assert "interrupted by the user" in completed.err and str(out) in completed.err
    assert "samples recorded so far" in completed.err  # said before the write
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["interrupted"] is True
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert 1 < table.shape[0] <= 100_001 and table.shape[1] == 32
    assert summary["steps"] == table.shape[0] - 1
    np.testing.assert_array_equal(table[:, 0], np.arange(table.shape[0]) * 0.01)


def test_safe_dir_name() -> None:
    assert cli._safe_dir_name("paper-case-study") == "paper-case-study"
    assert cli._safe_dir_name("../../etc") == "etc"
    assert cli._safe_dir_name("a b/c") == "a-b-c"
    assert cli._safe_dir_name("///") == "scenario"


# ------------------------------------------------------------------------------ python -m
def module_env() -> dict[str, str]:
    package_root = str(Path(handpos.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
    return env


def test_python_m_handpos_version() -> None:
    completed = subprocess.run([sys.executable, "-m", "handpos", "--version"],
                               capture_output=True, text=True, env=module_env(), check=False)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == f"handpos {handpos.__version__}"


def test_python_m_handpos_check() -> None:
    completed = subprocess.run([sys.executable, "-m", "handpos", "check"],
                               capture_output=True, text=True, env=module_env(), check=False)
    assert completed.returncode == 1, completed.stderr
    assert "13" in completed.stdout


# ------------------------------------------------------------------------------ --out checked first
def refuse_to_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make any simulation fail the test: the refusals below must come before a run."""
    def run(self: Scenario, *args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a simulation ran although --out is unusable")

    monkeypatch.setattr(Scenario, "run", run)


def test_out_naming_a_file_fails_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    refuse_to_run(monkeypatch)
    target = tmp_path / "results.txt"
    target.write_text("keep me\n", encoding="utf-8")
    completed = run_cli(["run", "--out", str(target), "--quiet"])
    assert completed.code == 1
    assert completed.err.splitlines()[-1] == (
        f"handpos: error: --out {target}: exists and is not a folder")
    assert target.read_text(encoding="utf-8") == "keep me\n"
    assert_no_traceback(completed)


def test_out_under_a_file_cannot_be_created_and_fails_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    refuse_to_run(monkeypatch)
    (tmp_path / "file").write_text("", encoding="utf-8")
    target = tmp_path / "file" / "sub"
    completed = run_cli(["run", "--out", str(target), "--quiet"])
    assert completed.code == 1
    last = completed.err.splitlines()[-1]
    assert last.startswith(f"handpos: error: --out {target}: cannot create the folder: "), last
    assert_no_traceback(completed)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root writes into a read-only folder all the same")
def test_out_in_a_read_only_folder_fails_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    refuse_to_run(monkeypatch)
    folder = tmp_path / "ro"
    folder.mkdir(mode=0o500)
    try:
        completed = run_cli(["run", "--out", str(folder), "--quiet"])
    finally:
        folder.chmod(0o700)
    assert completed.code == 1
    assert f"--out {folder}: cannot write in the folder" in completed.err


def test_out_whose_write_probe_fails_is_refused_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same path as a read-only folder, for a test user (root) whom permissions never stop:
    the probe file cannot be created."""
    refuse_to_run(monkeypatch)

    def no_space(*args: Any, **kwargs: Any) -> Any:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli.tempfile, "TemporaryFile", no_space)
    completed = run_cli(["run", "--out", str(tmp_path / "new"), "--quiet"])
    assert completed.code == 1
    assert completed.err.splitlines()[-1] == (
        f"handpos: error: --out {tmp_path / 'new'}: cannot write in the folder: "
        "No space left on device")


def test_usable_out_folder_is_created_and_left_clean(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b"
    cli._prepare_out_dir(out)
    assert out.is_dir() and list(out.iterdir()) == []  # the probe file is gone


# ------------------------------------------------------------------------------ closed stdout
@pytest.mark.parametrize("argv", [["check"], ["run", "--out", "{tmp}"]])
def test_closed_stdout_exits_141_without_a_traceback(tmp_path: Path, argv: list[str]) -> None:
    """stdout is a pipe whose reader is gone before handpos writes (what ``| head -n 1``
    becomes once head has its line): a real BrokenPipeError on the first flush, every time
    (a shell pipeline into head only races for it, since the output fits the pipe buffer)."""
    if argv[0] == "run":  # a short run: the table is printed after the files are written
        path = write_scenario(tmp_path / "short.toml", simulation={"duration": 1.0})
        argv = ["run", str(path), "--out", str(tmp_path / "out")]
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        completed = subprocess.run([sys.executable, "-m", "handpos", *argv], stdout=write_end,
                                   stderr=subprocess.PIPE, text=True, env=module_env(),
                                   check=False, timeout=600)
    finally:
        os.close(write_end)
    assert completed.returncode == cli.EXIT_BROKEN_PIPE, completed.stderr
    assert "Traceback" not in completed.stderr and "BrokenPipeError" not in completed.stderr
    assert "Exception ignored" not in completed.stderr


# ------------------------------------------------------------------------------ numbers printed
@pytest.mark.parametrize(("value", "text"), [
    (1.2000000000000002, "1.2"), (0.30000000000000004, "0.3"), (3 * 0.1, "0.3"),
    (600.0, "600"), (0.01, "0.01"), (50000.01, "50000.01"), (1.0000001, "1.0000001"),
    (1 / 3, "0.333333333333"), (-1743079862406.9932, "-1743079862410"), (1e-320, "1e-320"),
    (2.5e300, "2.5e+300"), (0.0, "0.0"),
])
def test_float_drops_rounding_noise_only(value: float, text: str) -> None:
    assert float_text(value) == text
    assert float(text) == pytest.approx(value, rel=5e-12)  # half a unit in the 12th digit


def test_tidy_shortens_only_the_floats_with_noise() -> None:
    native = ("run diverged at step 3 (t = 0.30000000000000004 s): u_r (m/s) = "
              "-1743079862406.9932 left the envelope")
    assert tidy(native) == ("run diverged at step 3 (t = 0.3 s): u_r (m/s) = "
                                 "-1743079862410 left the envelope")
    typed = "kp must be > 0, got -0.5; dt 0.0125 > duration 0.01; 1e-320; version 1.2.3"
    assert tidy(typed) == typed


def test_divergence_message_prints_the_time_without_noise(tmp_path: Path) -> None:
    """kv = 100 at dt = 0.1 s diverges at step 3, t = 3 * 0.1 = 0.30000000000000004 s."""
    path = write_scenario(tmp_path / "divergent.toml", "divergent",
                          controller={"kv": [100.0, 100.0]},
                          simulation={"dt": 0.1, "duration": 100.0})
    assert 3 * 0.1 != 0.3  # the noise the message must not show
    completed = run_cli(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert completed.code == 3
    error = completed.err.splitlines()[-1]
    assert "diverged at step 3 (t = 0.3 s)" in error, error
    assert "0.30000000000000004" not in completed.err


def test_run_table_prints_dt_and_final_time_without_noise(tmp_path: Path) -> None:
    """dt = 0.1 s for 1.2 s: the last time is 12 * 0.1 = 1.2000000000000002 s."""
    path = write_scenario(tmp_path / "short.toml", "short",
                          simulation={"dt": 0.1, "duration": 1.2})
    assert 12 * 0.1 != 1.2
    completed = run_cli(["run", str(path), "--out", str(tmp_path / "out")])
    assert completed.code == 0, completed.err
    first = completed.out.splitlines()[0]
    assert first.startswith("short: 12 steps of 0.1 s (t = 1.2 s),"), first


# ------------------------------------------------------------------------------ [initial] errors
@pytest.mark.parametrize("command", ["run", "check"])
def test_initial_position_outside_the_envelope_is_an_initial_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    """|x| > 1e7 m: the native Simulator refuses it; the CLI names [initial] and the key."""
    refuse_to_run(monkeypatch)
    path = write_scenario(tmp_path / "far.toml", initial={"hand_position": [2e7, 50.0]})
    extra = ["--out", str(tmp_path / "out")] if command == "run" else []
    completed = run_cli([command, str(path), *extra])
    assert completed.code == 2
    assert completed.err.startswith(
        f"handpos: error: {path}: [initial] hand_position[0]: the pivot point's x (m) must be "
        "inside the envelope in the initial state"), completed.err
    assert "[simulation]" not in completed.err
    assert_no_traceback(completed)


# ------------------------------------------------------------------------------ schema, scenarios, by name
def test_schema_prints_the_shipped_json_schema() -> None:
    completed = run_cli(["schema"])
    assert completed.code == 0 and completed.err == ""
    schema = json.loads(completed.out)
    assert schema == handpos.scenario.json_schema()
    shipped = Path(handpos.scenario.__file__).parent / "scenario.schema.json"
    assert completed.out == shipped.read_text(encoding="utf-8")


def test_scenarios_lists_the_shipped_ones_with_their_description() -> None:
    completed = run_cli(["scenarios"])
    assert completed.code == 0 and completed.err == ""
    lines = completed.out.splitlines()
    # Names are padded to the longest one, so match any run of spaces after the name.
    assert any(re.match(r"paper +The case study of the paper's Sec\. VII", line) for line in lines)
    for name in ("lauv-realistic", "lauv-survey"):
        assert any(re.match(rf"{name} +\S", line) for line in lines), name
    assert len(lines) == len(handpos.scenario.shipped_scenarios())


def test_check_by_name_is_check_of_the_file() -> None:
    by_name, default = run_cli(["check", "paper"]), run_cli(["check"])
    assert by_name.code == default.code == 1  # (13) fails in the paper's case
    assert by_name.out == default.out and "paper-case-study" in by_name.out


def test_run_by_name(tmp_path: Path) -> None:
    completed = run_cli(["run", "paper", "--out", str(tmp_path), "--quiet",
                         "--record-every", "1000"])
    assert completed.code == 0, completed.err
    assert json.loads((tmp_path / "summary.json").read_text())["name"] == "paper-case-study"


@pytest.mark.parametrize("command", ["run", "check"])
def test_unknown_name_lists_the_shipped_scenarios(command: str, tmp_path: Path) -> None:
    completed = run_cli([command, "papr", *(["--out", str(tmp_path)] if command == "run" else [])])
    assert completed.code == 2
    assert completed.err == ("handpos: error: papr: neither a scenario file nor a shipped "
                             "scenario (shipped: lauv-realistic, lauv-realistic-tuned, lauv-survey, "
                             "lauv-survey-rounded, lauv-survey-tuned, paper, paper-tuned, usv, usv-tuned)\n")
    assert_no_traceback(completed)


def test_a_waypoint_scenario_runs_from_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "wp.toml"
    text = Scenario.paper().to_toml_str().replace(
        'kind = "line"\nstart = [0.0, 0.0]\ncourse_deg = 0.0\nspeed = 1.0',
        'kind = "waypoints"\npoints = [[0.0, 0.0], [100.0, 0.0], [100.0, 60.0]]\nspeed = 1.0')
    assert "waypoints" in text
    path.write_text(text, encoding="utf-8")
    assert run_cli(["check", str(path)]).code == 1  # (13), as the paper's case
    completed = run_cli(["run", str(path), "--out", str(tmp_path / "o")])
    assert completed.code == 0, completed.err
    table = np.loadtxt(tmp_path / "o" / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape[1] == 32
