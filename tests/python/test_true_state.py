"""Verdicts that read the vehicle (issue 17): what is recorded and judged is the true state,
the measurement beside it; one verdict whatever is recorded, the same as the batch's; the
sampled loop checked as it runs, with a pre-flight of the start."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handpos
from handpos import Scenario

MEAS = ("hx_meas", "hy_meas", "cross_track_error_meas", "along_track_error_meas")


def scenario(**tables: dict[str, Any]) -> Scenario:
    data = Scenario.paper().to_dict()
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    return Scenario.from_dict(data)


def noisy(position_m: float = 0.1, duration_s: float = 120.0) -> Scenario:
    return scenario(
        noise={"position_m": position_m, "heading_deg": 0.1, "speed_m_s": 0.005, "yaw_rate_deg_s": 0.05, "seed": 3},
        simulation={"duration": duration_s},
    )


def test_the_recorded_hand_position_and_errors_are_the_vehicles_and_the_measured_ones_beside_them() -> None:
    s = noisy()
    result = s.run()
    l = s.controller.hand_distance_m
    # eq. (6): h = p + l (cos psi, sin psi), from the true pivot and heading recorded.
    hx = result["x"] + l * np.cos(result["psi"])
    hy = result["y"] + l * np.sin(result["psi"])
    np.testing.assert_allclose(result["hx"], hx, atol=1e-9)
    np.testing.assert_allclose(result["hy"], hy, atol=1e-9)
    # The line runs north from the origin at u_d: along = hx - u_d t, cross = hy.
    u_d = s.trajectory.speed_m_s
    np.testing.assert_allclose(result["along_track_error"], hx - u_d * result["t"], atol=1e-9)
    np.testing.assert_allclose(result["cross_track_error"], hy, atol=1e-9)
    # The measured ones differ by the noise (0.1 m sigma on the pivot, and the heading's).
    d = np.hypot(result["hx_meas"] - result["hx"], result["hy_meas"] - result["hy"])
    assert 0.08 < float(np.sqrt(np.mean(d**2))) / math.sqrt(2) < 0.13
    np.testing.assert_allclose(result["cross_track_error_meas"], result["hy_meas"], atol=1e-9)


def test_without_noise_there_are_no_measured_columns_and_the_csv_has_every_column(tmp_path: Path) -> None:
    exact = scenario(simulation={"duration": 5.0}).run()
    assert not any(k in exact.keys() for k in MEAS)
    result = noisy(duration_s=5.0).run()
    assert all(k in result.keys() for k in MEAS)
    path = result.write_csv(tmp_path / "trajectory.csv")
    with path.open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == result.columns == tuple(result.keys())
    assert len(rows[0]) == len(handpos.RUN_KEYS)
    for j, name in enumerate(rows[0]):
        np.testing.assert_array_equal(np.array([float(r[j]) for r in rows[1:]]), result[name])


def test_noise_no_longer_fails_a_run_whose_vehicle_converged() -> None:
    # 0.02 m of position noise: the measured error alone is over the 0.1 m tolerance now and
    # then (4 sigma), the vehicle's is not.
    s = scenario(noise={"position_m": 0.03, "seed": 5}, simulation={"duration": 600.0})
    result = s.run()
    window = result["t"] >= 540.0
    true_worst = float(np.max(np.hypot(result["along_track_error"], result["cross_track_error"])[window]))
    measured_worst = float(np.max(np.hypot(result["along_track_error_meas"], result["cross_track_error_meas"])[window]))
    assert measured_worst > 0.1 > true_worst
    assert result.converged is True
    assert result.summary["convergence"]["worst_position_error_m"] == pytest.approx(true_worst, rel=1e-12)


def test_the_verdict_is_the_same_whatever_is_recorded_and_the_same_as_the_batch() -> None:
    # 311.77 s of the paper's case: the error is still near the tolerance in the window, so a
    # verdict on the recorded samples alone changed with record_every (1: not converged, worst
    # 0.109 m; 1000: converged on 4 samples).
    verdicts = []
    for every in (1, 7, 1000):
        s = scenario(simulation={"duration": 311.77, "record_every": every})
        verdicts.append(s.run().summary["convergence"])
    first = verdicts[0]
    for v in verdicts[1:]:
        assert v["converged"] == first["converged"]
        assert v["worst_position_error_m"] == first["worst_position_error_m"]
        assert v["samples_judged"] == first["samples_judged"]
    # Every step of the window is judged: 10 % of 31177 steps.
    assert first["samples_judged"] == 3118
    _, _, sim = scenario(simulation={"duration": 311.77}).build()
    rows = handpos._handpos.run_batch([sim], 311.77)
    assert bool(rows["converged"][0]) == first["converged"]
    assert float(rows["worst_position_error_m"][0]) == first["worst_position_error_m"]


def test_python_and_the_engine_count_the_same_steps() -> None:
    # 600.0625 s at 0.125 s is 4800.5 steps: the engine rounds half away from zero (4801),
    # Python's round() to even (4800); the verdict now plans what the engine runs.
    s = scenario(simulation={"dt": 0.125, "duration": 600.0625})
    _, _, sim = s.build()
    assert sim.steps_for(600.0625) == 4801
    result = s.run()
    assert result.summary["steps"] == 4801 == len(result) - 1
    conv = result.summary["convergence"]
    assert conv["planned_steps"] == 4801
    assert conv["window_start_s"] == pytest.approx(4801 * 0.125 * 0.9)


def test_check_flies_the_start_and_refuses_a_step_the_run_does_not_survive() -> None:
    # l = 0.3 m at 10 Hz: the outer-loop conditions hold, the start diverges at step 7.
    s = scenario(controller={"hand_distance": 0.3}, simulation={"dt": 0.1},
                 trajectory={"speed": 0.5}, current={"velocity": [0.0, 0.1]})
    report = s.check()
    failed = [c["name"] for c in report["conditions"] if not c["holds"]]
    assert failed == ["preflight_envelope"]
    assert report["preflight"]["left_envelope"][0] == 7
    result = s.run()
    assert result.diverged and result.summary["divergence"]["step"] == 7
    # The summary holds the report check gives.
    assert [c["name"] for c in result.summary["report"]["conditions"]] == [c["name"] for c in report["conditions"]]
    # At 50 Hz the same start works, and check says so.
    ok = scenario(controller={"hand_distance": 0.3}, simulation={"dt": 0.02},
                  trajectory={"speed": 0.5}, current={"velocity": [0.0, 0.1]})
    assert all(c["holds"] for c in ok.check()["conditions"] if c["name"].startswith(("sampled", "preflight")))
    assert not ok.run().diverged


def test_ilos_check_uses_its_step() -> None:
    vessel = handpos.Vessel.lauv()
    ilos = handpos.IlosController(vessel, handpos.Line([0.0, 0.0], 0.0, 1.0))
    at = {dt: {c["name"]: c["holds"] for c in ilos.check(PAPER_CURRENT, dt_s=dt)["conditions"]} for dt in (0.05, 0.8)}
    assert at[0.05]["sampled_loop"] and not at[0.8]["sampled_loop"]
    assert "sampled_loop" not in {c["name"] for c in ilos.check(PAPER_CURRENT)["conditions"]}


PAPER_CURRENT = (-0.05, 0.16)


def test_the_cli_names_the_preflight_and_says_where_the_start_left(tmp_path: Path) -> None:
    from test_cli import run_cli, write_scenario

    path = write_scenario(tmp_path / "l03.toml", controller={"hand_distance": 0.3}, simulation={"dt": 0.1},
                          trajectory={"speed": 0.5}, current={"velocity": [0.0, 0.1]})
    out = run_cli(["check", str(path)])
    assert "preflight_envelope" in out.out
    assert "left the envelope at step 7" in out.out
