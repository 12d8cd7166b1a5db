"""The native API seen from Python: exports, vessel model, step() versus run(), errors,
divergence, the paper's case study against an independent reference run.

Needs handpos._handpos (skipped by conftest.py until it is built).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import handpos
from handpos import Result, Scenario, ScenarioError
from handpos.result import CSV_COLUMNS

DATA = Path(__file__).resolve().parents[2] / "data"
# Inside the core crate, so that its packaged tests have it too.
CORE_TEST_DATA = Path(__file__).resolve().parents[2] / "crates" / "handpos-core" / "tests" / "data"
# The LAUV as published (data/vessels/lauv.toml, about its centre), independent of the preset.
_LAUV_FILE = tomllib.loads((DATA / "vessels" / "lauv.toml").read_text(encoding="utf-8"))
LAUV_CENTRE = {key: _LAUV_FILE[key] for key in ("mass", "damping", "actuation")}

# An independent reference run of the paper's case study, every 10 s: the continuous-time
# closed loop integrated with scipy DOP853 at rtol = atol = 1e-12
# (crates/handpos-core/tests/data/case-study-reference.csv; x, y: pivot point; eI: line-frame integral of the
# error of h; SI units, radians).
_REFERENCE_LINES = [line for line in (CORE_TEST_DATA / "case-study-reference.csv")
                    .read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
REFERENCE_COLUMNS = tuple(_REFERENCE_LINES[0].split(","))
REFERENCE_ROWS = [tuple(float(x) for x in line.split(",")) for line in _REFERENCE_LINES[1:]]
CRAB_DEG = math.degrees(math.atan2(-0.16, 1.05))  # -8.664 deg


def with_changes(s: Scenario, **tables: dict[str, Any]) -> Scenario:
    """The scenario with some fields of some tables replaced (dataclasses.replace per table)."""
    changes = {name: dataclasses.replace(getattr(s, name), **fields)
               for name, fields in tables.items()}
    return dataclasses.replace(s, **changes)


def short_paper(duration_s: float = 5.0, **simulation: Any) -> Scenario:
    return with_changes(Scenario.paper(), simulation={"duration_s": duration_s, **simulation})


def divergent_scenario() -> Scenario:
    """kv * dt = 5: the sampled velocity loop multiplies its error by 1 - kv dt = -4 a step."""
    s = with_changes(Scenario.paper(), controller={"kv": (100.0, 100.0)},
                     simulation={"dt_s": 0.05, "duration_s": 100.0})
    return Scenario.from_dict(s.to_dict(), source="divergent.toml")


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, Result]:
    """The paper's case study, run once per session for each sampling."""
    base = Scenario.paper()
    return {
        sampling: with_changes(base, simulation={"sampling": sampling}).run()
        for sampling in ("hold", "continuous")
    }


# ------------------------------------------------------------------------------ package
def test_exports_and_exception_hierarchy() -> None:
    for name in handpos.__all__:
        assert hasattr(handpos, name), name
    assert isinstance(handpos.__version__, str) and handpos.__version__
    assert issubclass(ScenarioError, handpos.ConfigError)
    for error in (handpos.ModelError, handpos.ConfigError, handpos.DivergenceError):
        assert issubclass(error, handpos.HandposError)
    assert issubclass(handpos.HandposError, ValueError)


def test_run_keys_start_with_the_csv_columns() -> None:
    assert tuple(handpos.RUN_KEYS[:21]) == CSV_COLUMNS
    assert len(set(handpos.RUN_KEYS)) == len(handpos.RUN_KEYS)


# ------------------------------------------------------------------------------ vessel
def test_lauv_preset_at_its_pivot_point() -> None:
    """vessels/lauv.toml [reference_values], derived at the pivot point."""
    vessel = handpos.Vessel.lauv()
    c = vessel.coefficients
    assert vessel.pivot_offset_m == pytest.approx(0.1544, abs=1e-4)
    assert c["m23"] == pytest.approx(-5.250, abs=1e-3)
    assert (c["X1"], c["X2"], c["Y1"], c["Y2"]) == pytest.approx(
        (0.3885, -0.2353, 1.1029, 0.9044), abs=1e-4)
    assert c["det"] == pytest.approx(c["m22"] * c["m33"] - c["m23"] ** 2, rel=1e-12)


def test_centre_matrices_reproduce_the_preset() -> None:
    preset = handpos.Vessel.lauv()
    centre = handpos.Vessel(LAUV_CENTRE["mass"], LAUV_CENTRE["damping"], LAUV_CENTRE["actuation"])
    pivot = handpos.Vessel(preset.mass, preset.damping, preset.actuation, frame="pivot")
    assert centre.pivot_offset_m == pytest.approx(preset.pivot_offset_m, abs=1e-12)
    assert pivot.pivot_offset_m == pytest.approx(0.0, abs=1e-12)
    for vessel in (centre, pivot):
        coefficients: dict[str, Any] = {**vessel.coefficients}
        for key, value in preset.coefficients.items():
            assert coefficients[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    # Assumption 5: M^-1 B f has no sway component at the pivot point
    g = np.linalg.solve(preset.mass, preset.actuation)
    assert np.abs(g[1]).max() < 1e-12


def test_tau_and_f_are_inverse() -> None:
    vessel = handpos.Vessel.lauv()
    f = np.array([3.0, -0.2])
    tau = vessel.tau_from_f(f)
    np.testing.assert_allclose(vessel.f_from_tau(tau), f, rtol=1e-12)
    c = vessel.coefficients
    np.testing.assert_allclose(tau, [c["tau_u_per_thrust"] * 3.0, c["tau_r_per_rudder"] * -0.2],
                               rtol=1e-12)


# ------------------------------------------------------------------------------ paper case
def test_initial_sample_is_the_paper_initial_condition(paper_runs: dict[str, Result]) -> None:
    result = paper_runs["hold"]
    assert result["t"][0] == 0.0
    assert (result["hx"][0], result["hy"][0]) == pytest.approx((-10.0, 50.0), abs=1e-12)
    assert result["psi"][0] == pytest.approx(math.pi / 4, abs=1e-15)
    assert (result["ref_x"][0], result["ref_y"][0]) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("sampling", "tol_m", "tol_rad", "tol_other"),
    [("continuous", 1e-5, 1e-6, 1e-6), ("hold", 0.05, 1e-3, 1e-3)],
)
def test_paper_case_against_the_reference_run(
    paper_runs: dict[str, Result], sampling: str, tol_m: float, tol_rad: float, tol_other: float
) -> None:
    """Continuous sampling is the closed loop of Theorem 1 and must match tightly; the
    zero-order hold at 100 Hz drifts from it by about a centimetre."""
    result = paper_runs[sampling]
    reference = {c: np.array([row[i] for row in REFERENCE_ROWS], dtype=float)
                 for i, c in enumerate(REFERENCE_COLUMNS)}
    index = np.round(reference["t"] / 0.01).astype(int)
    np.testing.assert_allclose(result["t"][index], reference["t"], atol=1e-9)
    for column, tol in (("x", tol_m), ("y", tol_m), ("hx", tol_m), ("hy", tol_m),
                        ("psi", tol_rad), ("r", tol_rad), ("u_r", tol_other),
                        ("v_r", tol_other), ("tau_u", tol_other), ("tau_r", tol_other)):
        np.testing.assert_allclose(result[column][index], reference[column], rtol=0, atol=tol,
                                   err_msg=column)
    # current estimate V = kI * int(e) / kv (errata item 5), line along north
    np.testing.assert_allclose(result["current_x_est"][index], 0.007 * reference["eI_x"] / 10,
                               atol=tol_other)
    np.testing.assert_allclose(result["current_y_est"][index], 0.007 * reference["eI_y"] / 10,
                               atol=tol_other)


def test_paper_case_summary(paper_runs: dict[str, Result]) -> None:
    result = paper_runs["hold"]
    s = result.summary
    assert len(result) == 60_001 and s["steps"] == 60_000
    np.testing.assert_allclose(np.diff(result["t"]), 0.01, rtol=1e-9)
    assert s["crab_angle_deg"] == pytest.approx(-8.664, abs=0.01)
    assert s["crab_angle_deg"] == pytest.approx(CRAB_DEG, abs=1e-9)
    assert s["final_heading_deg"] == pytest.approx(s["crab_angle_deg"], abs=0.01)
    assert s["current_estimate"] == pytest.approx([-0.05, 0.16], abs=1e-3)
    assert abs(s["final_cross_track_error_m"]) < 1e-3
    assert abs(s["final_along_track_error_m"]) < 1e-3
    assert s["pivot_offset_m"] == pytest.approx(0.1544, abs=1e-4)
    assert not s["diverged"] and s["error"] is None
    # Theorem 1's steady state (errata): v_r -> 0, r -> 0, u_r -> U_d, tau_r -> 0
    assert abs(result["v_r"][-1]) < 1e-6 and abs(result["r"][-1]) < 1e-6
    assert result["u_r"][-1] == pytest.approx(math.hypot(1.05, 0.16), abs=1e-4)


def test_columns_are_consistent(paper_runs: dict[str, Result]) -> None:
    """h = p + l (cos psi, sin psi); the reference moves along x at 1 m/s; errors are h - ref."""
    r = paper_runs["hold"]
    np.testing.assert_allclose(r["hx"], r["x"] + np.cos(r["psi"]), atol=1e-9)
    np.testing.assert_allclose(r["hy"], r["y"] + np.sin(r["psi"]), atol=1e-9)
    np.testing.assert_allclose(r["ref_x"], r["t"], atol=1e-9)
    np.testing.assert_allclose(r["along_track_error"], r["hx"] - r["ref_x"], atol=1e-9)
    np.testing.assert_allclose(r["cross_track_error"], r["hy"] - r["ref_y"], atol=1e-9)


# ------------------------------------------------------------------------------ conditions
def test_check_conditions_of_the_paper_case() -> None:
    """docs/ERRATA.md: the paper's own case violates (13), U_d = 1.062 > Y2/Y1 = 0.82."""
    s = Scenario.paper()
    _, controller, _ = s.build()
    report = handpos.check_conditions(controller, s.current.velocity_m_s)
    assert report == controller.check(s.current.velocity_m_s)
    assert report["ok"] is False
    failed = [c for c in report["conditions"] if not c["holds"]]
    eq13 = [c for c in failed if "13" in c["name"] + c["equation"]]
    assert len(eq13) == 1
    assert eq13[0]["value"] == pytest.approx(math.hypot(1.05, 0.16), abs=1e-9)
    assert eq13[0]["bound"] == pytest.approx(0.9044 / 1.1029, abs=1e-3)
    # Anything else that fails is (13) in another form (the proof's d > c is Y2 > Y1 U_d):
    # at half speed every condition holds (test_conditions_hold_at_half_speed).
    steady = report["steady_state"]
    coefficients = handpos.Vessel.lauv().coefficients
    u_d = math.hypot(1.05, 0.16)
    assert steady["heading_rad"] == pytest.approx(math.atan2(-0.16, 1.05), abs=1e-12)
    assert steady["crab_angle_rad"] == pytest.approx(math.atan2(-0.16, 1.05), abs=1e-12)
    assert steady["relative_speed_m_s"] == pytest.approx(u_d, rel=1e-12)
    assert steady["tau_u"] == pytest.approx(coefficients["d11"] * u_d / coefficients["m11"],
                                            rel=1e-12)
    assert steady["tau_r"] == pytest.approx(0.0, abs=1e-12)
    assert steady["rudder_rad"] == pytest.approx(0.0, abs=1e-12)


def test_conditions_hold_at_half_speed() -> None:
    s = with_changes(Scenario.paper(), trajectory={"speed_m_s": 0.5})
    report = s.check()
    assert report["ok"] is True, report["conditions"]
    assert all(c["holds"] for c in report["conditions"])


def test_course_rotates_the_steady_state_heading() -> None:
    # line along east; NED current (-0.16, -0.05) is (-0.05, 0.16) in the line frame
    s = with_changes(Scenario.paper(), trajectory={"course_deg": 90.0},
                     current={"velocity_m_s": (-0.16, -0.05)})
    steady = s.check()["steady_state"]
    assert steady["crab_angle_rad"] == pytest.approx(math.atan2(-0.16, 1.05), abs=1e-12)
    assert steady["heading_rad"] == pytest.approx(math.pi / 2 + math.atan2(-0.16, 1.05),
                                                  abs=1e-12)


# ------------------------------------------------------------------------------ step / run
@pytest.mark.parametrize("sampling", ["hold", "continuous"])
def test_step_loop_agrees_with_run(sampling: str) -> None:
    s = short_paper(3.0, sampling=sampling)
    recorded = s.build()[2].run(3.0)
    _, _, sim = s.build()
    rows: dict[str, list[float]] = {c: [] for c in CSV_COLUMNS}

    def record() -> None:
        out = sim.output
        values = [sim.t_s, *sim.state, *out["hand_position_m"], *out["reference_m"], *out["tau"],
                  *out["f"], *out["current_estimate_m_s"], out["error_m"][1], out["error_m"][0],
                  *out["f"]]  # no limits: the applied inputs are the commands
        for column, value in zip(CSV_COLUMNS, values):
            rows[column].append(float(value))

    record()
    for _ in range(300):
        sim.step()
        record()
    assert sim.steps == 300
    assert sim.t_s == pytest.approx(3.0, abs=1e-12)
    for column in CSV_COLUMNS:
        np.testing.assert_allclose(rows[column], recorded[column], rtol=0, atol=1e-12,
                                   err_msg=column)


def test_scenario_run_equals_one_native_run() -> None:
    s = short_paper(7.77)
    whole = s.build()[2].run(7.77)
    result = s.run()
    assert len(result) == len(whole["t"]) == 778
    # Exact navigation: every column but the measured ones (which would repeat the true ones).
    assert set(whole) == {k for k in handpos.RUN_KEYS if not k.endswith("_meas")}
    for key in whole:
        np.testing.assert_array_equal(result[key], whole[key], err_msg=key)


def test_record_every() -> None:
    _, _, sim = short_paper().build()
    data = sim.run(1.0, record_every=10)
    np.testing.assert_allclose(data["t"], np.arange(11) * 0.1, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(heading_deg=st.floats(-180, 180), east_m=st.floats(-100, 100),
       l_m=st.floats(0.3, 5.0), course_deg=st.floats(-180, 180))
def test_generated_initial_conditions_run(heading_deg: float, east_m: float, l_m: float,
                                          course_deg: float) -> None:
    s = with_changes(short_paper(2.0), initial={"heading_deg": heading_deg,
                                                "hand_position_m": (0.0, east_m)},
                     controller={"hand_distance_m": l_m}, trajectory={"course_deg": course_deg})
    r = s.run()
    assert (r["hx"][0], r["hy"][0]) == pytest.approx((0.0, east_m), abs=1e-9)
    np.testing.assert_allclose(r["hx"], r["x"] + l_m * np.cos(r["psi"]), atol=1e-9)
    assert all(np.isfinite(r[c]).all() for c in CSV_COLUMNS)


def test_path_following_has_no_along_track_current_estimate() -> None:
    s = with_changes(short_paper(20.0), controller={"mode": "path_following"})
    result = s.run()
    assert np.isnan(result["current_x_est"]).all()
    assert result.summary["current_estimate"][0] is None
    assert result.summary["mode"] == "path_following"


# ------------------------------------------------------------------------------ errors
def bad_line() -> None:
    handpos.Line((0.0, 0.0), 0.0, -1.5)


def paper_objects() -> tuple[Any, Any]:
    vessel = handpos.Vessel.lauv()
    return vessel, handpos.Line((0.0, 0.0), 0.0, 1.0)


def make_controller(**overrides: Any) -> Any:
    vessel, line = paper_objects()
    options: dict[str, Any] = {"hand_distance_m": 1.0, "kp": (0.5, 0.5), "kv": (10.0, 10.0),
                               "ki": (0.007, 0.007), "mode": "tracking"}
    options.update(overrides)
    return handpos.Controller(vessel, line, **options)


def make_simulator(**overrides: Any) -> Any:
    vessel, _ = paper_objects()
    options: dict[str, Any] = {"world": (-0.05, 0.16),
                               "initial_state": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "dt_s": 0.01,
                               "sampling": "hold"}
    options.update(overrides)
    return handpos.Simulator(vessel, make_controller(), **options)


ERROR_CASES: list[tuple[str, Callable[[], Any], type[Exception], str]] = [
    ("negative speed", bad_line, handpos.ConfigError, "-1.5"),
    ("nan speed", lambda: handpos.Line((0.0, 0.0), 0.0, math.nan), handpos.ConfigError, "nan"),
    ("negative l", lambda: make_controller(hand_distance_m=-2.5), handpos.ConfigError, "-2.5"),
    ("negative kp", lambda: make_controller(kp=(0.5, -0.25)), handpos.ConfigError, "-0.25"),
    ("bad mode", lambda: make_controller(mode="bogus"), handpos.ConfigError, "bogus"),
    ("negative dt", lambda: make_simulator(dt_s=-0.01), handpos.ConfigError, "-0.01"),
    ("bad sampling", lambda: make_simulator(sampling="bogus"), handpos.ConfigError, "bogus"),
    ("nan state", lambda: make_simulator(initial_state=(0, 0, math.nan, 0, 0, 0)),
     handpos.ConfigError, "nan"),
    ("asymmetric mass", lambda: handpos.Vessel([[19, 0, 0], [0, 34, 3.25], [0, 0, 2.1]],
                                               LAUV_CENTRE["damping"], LAUV_CENTRE["actuation"]),
     handpos.ModelError, "symmetric"),
    ("indefinite mass", lambda: handpos.Vessel([[19, 0, 0], [0, -34, 0], [0, 0, 2.1]],
                                               LAUV_CENTRE["damping"], LAUV_CENTRE["actuation"]),
     handpos.ModelError, "positive"),
    ("wrong shape", lambda: handpos.Vessel([[19, 0], [0, 34]], LAUV_CENTRE["damping"],
                                           LAUV_CENTRE["actuation"]), handpos.HandposError, "3"),
]


@pytest.mark.parametrize(("make", "error", "needle"), [c[1:] for c in ERROR_CASES],
                         ids=[c[0] for c in ERROR_CASES])
def test_errors_are_handpos_errors_naming_the_value(
    make: Callable[[], Any], error: type[Exception], needle: str
) -> None:
    with pytest.raises(error) as info:
        make()
    assert isinstance(info.value, handpos.HandposError)
    assert needle in str(info.value).lower()


def test_native_errors_become_scenario_errors_naming_the_table() -> None:
    data = Scenario.paper().to_dict()
    data["vessel"] = {**LAUV_CENTRE, "mass": [[19, 0, 0], [0, 34, 3.25], [0, 0, 2.1]]}
    s = Scenario.from_dict(data, source="asym.toml")  # the loader does not judge the physics
    with pytest.raises(ScenarioError, match=r"^asym\.toml: \[vessel\]: ") as info:
        s.build()
    assert isinstance(info.value.__cause__, handpos.ModelError)


# ------------------------------------------------------------------------------ divergence
def test_divergence_error_carries_partial_data() -> None:
    _, _, sim = divergent_scenario().build()
    with pytest.raises(handpos.DivergenceError) as info:
        sim.run(100.0)
    err = info.value
    assert set(err.partial) == {k for k in handpos.RUN_KEYS if not k.endswith("_meas")}
    lengths = {len(v) for v in err.partial.values()}
    assert len(lengths) == 1 and lengths.pop() >= 1
    assert all(np.isfinite(err.partial[c]).all() for c in ("t", "x", "y", "psi"))
    assert err.step > 0
    assert err.t_s == pytest.approx(err.step * 0.05, abs=1e-9)
    assert err.partial["t"][-1] <= err.t_s
    assert str(err)


def test_scenario_run_keeps_the_partial_data() -> None:
    result = divergent_scenario().run()
    assert result.diverged and result.error
    s = result.summary
    assert s["diverged"] is True and s["error"] == result.error
    assert s["divergence"]["step"] > 0
    assert 1 <= len(result) <= s["divergence"]["step"] + 1
    assert result["t"][-1] <= s["divergence"]["t_s"]
    assert np.all(np.diff(result["t"]) > 0)


# ------------------------------------------------------------------------------ Ctrl-C
def test_ctrl_c_in_progress_keeps_what_was_recorded() -> None:
    # Ctrl-C landing in the progress callback (Python code, where it often lands) stops the
    # native run, which hands its data over in the KeyboardInterrupt's `partial`.
    calls: list[float] = []

    def progress(fraction: float) -> None:
        calls.append(fraction)
        if len(calls) == 2:
            raise KeyboardInterrupt

    s = short_paper(3000.0)  # 300,000 steps: several stretches of at most 100,000
    result = s.run(progress=progress)
    assert result.interrupted and not result.diverged
    assert 0 < calls[0] < calls[1] < 1
    steps = round(calls[1] * s.simulation.steps)
    assert len(result) == steps + 1 and result.summary["steps"] == steps
    np.testing.assert_array_equal(result["t"], np.arange(steps + 1) * 0.01)
    assert result.error == f"interrupted by the user at t = {steps * 0.01:.6g} s"


def test_a_run_too_long_to_record_is_refused_before_it_starts() -> None:
    # 1e9 s at dt = 0.01 s is 1e11 samples (17 TiB of arrays): refused up front, with the way out.
    sim = short_paper().build()[2]
    with pytest.raises(handpos.ConfigError, match="would record .* samples .*raise record_every"):
        sim.run(1e9)
    assert sim.steps == 0


def test_ctrl_c_stops_a_direct_run_and_keeps_what_was_recorded() -> None:
    # Simulator.run releases the GIL; it looks for pending signals every 100,000 steps.
    import os
    import signal
    import threading

    sim = short_paper().build()[2]
    total_steps = 10_000_000  # 1e5 s at dt = 0.01 s: some 1.5 s uninterrupted
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as caught:
            sim.run(total_steps * 0.01, record_every=100)
    finally:
        timer.cancel()
    partial = caught.value.partial  # type: ignore[attr-defined]
    assert 0 < sim.steps < total_steps
    assert partial["t"][-1] == pytest.approx(sim.t_s)  # it ends on the last good sample
    assert np.isfinite(partial["x"]).all()


def test_crab_angle_is_relative_to_the_line_and_the_heading_is_wrapped() -> None:
    # A line heading south (course 180 deg): in its frame the current (0.05, 0.16) is
    # (-0.05, -0.16), so phi = atan2(0.16, 1.05) = +8.664 deg and the steady heading is
    # 180 + 8.664 deg, i.e. -171.336 deg wrapped, where the run must end.
    s = with_changes(Scenario.paper(), trajectory={"course_deg": 180.0},
                     current={"velocity_m_s": (0.05, 0.16)})
    summary = s.run().summary
    crab_deg = math.degrees(math.atan2(0.16, 1.05))
    assert summary["crab_angle_deg"] == pytest.approx(crab_deg, abs=1e-9)
    assert summary["predicted_heading_deg"] == pytest.approx(crab_deg - 180.0, abs=1e-9)
    assert summary["final_heading_deg"] == pytest.approx(summary["predicted_heading_deg"], abs=0.01)
    assert summary["current_estimate"] == pytest.approx([0.05, 0.16], abs=1e-3)


def test_path_following_estimates_the_current_across_the_line_only() -> None:
    # Corollary 1: eq. (34) keeps only the cross-track integral, so only V across the line
    # (NED y for this line along x) is estimated; the along-line part is reported as unknown.
    s = with_changes(Scenario.paper(), controller={"mode": "path_following"},
                     simulation={"duration_s": 800.0})
    summary = s.run().summary
    assert summary["cross_current_estimate_m_s"] == pytest.approx(0.16, abs=1e-3)
    assert summary["current_estimate"] == [None, None]
    assert abs(summary["final_cross_track_error_m"]) < 1e-3
