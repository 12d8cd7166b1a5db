"""run_batch: many Simulators in parallel, one summary row each, judged as a single run is."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import handpos
from handpos import _handpos as native


def _scenario(heading_deg: float, duration_s: float | None = None) -> handpos.Scenario:
    base = handpos.Scenario.shipped("paper")
    scenario = dataclasses.replace(base, initial=dataclasses.replace(base.initial, heading_deg=heading_deg))
    if duration_s is not None:
        scenario = dataclasses.replace(
            scenario, simulation=dataclasses.replace(scenario.simulation, duration_s=duration_s))
    return scenario


def _simulator(scenario: handpos.Scenario) -> native.Simulator:
    return scenario.build()[2]


@pytest.mark.parametrize("duration_s", [600.0, 150.0])
def test_rows_agree_with_the_single_run_summary(duration_s: float) -> None:
    scenarios = [_scenario(h, duration_s) for h in (0.0, 120.0, 240.0)]
    table = native.run_batch([_simulator(s) for s in scenarios], duration_s, workers=2)
    assert list(table) == native.BATCH_COLUMNS
    assert all(len(column) == len(scenarios) for column in table.values())
    assert table["converged"].dtype == np.bool_ and table["steps_run"].dtype == np.int64
    assert table["settling_time_s"].dtype == np.float64
    for i, scenario in enumerate(scenarios):
        summary = scenario.run().summary
        assert bool(table["converged"][i]) is summary["converged"], (i, summary["convergence"])
        assert table["failed"][i] == summary["convergence"]["failed"]
        assert table["samples_judged"][i] == summary["convergence"]["samples_judged"]
        dt = scenario.simulation.dt_s
        settling = summary["settling_time_s"]
        if settling is None:
            assert math.isnan(table["settling_time_s"][i])
        else:
            assert abs(table["settling_time_s"][i] - settling) <= dt * scenario.simulation.record_every
        assert table["steps_run"][i] == round(duration_s / dt)
        assert not table["diverged"][i]
    assert table["converged"].all() == (duration_s == 600.0)


def test_the_table_is_the_same_for_one_and_two_workers_and_the_simulators_are_not_changed() -> None:
    sims = [_simulator(_scenario(h, 30.0)) for h in (0.0, 90.0, 200.0)]
    before = [s.state.copy() for s in sims]
    one = native.run_batch(sims, 30.0, workers=1)
    two = native.run_batch(sims, 30.0, workers=2)
    for key in one:
        if one[key].dtype == np.float64:
            assert one[key].tobytes() == two[key].tobytes(), key
        else:
            assert list(one[key]) == list(two[key]), key
    for s, state in zip(sims, before):
        assert s.steps == 0 and (s.state == state).all()


def test_a_diverging_run_does_not_stop_the_others() -> None:
    good = _simulator(_scenario(45.0, 20.0))
    # dt = 0.2 s with the paper's gains: the hold loop diverges within a few steps.
    bad = dataclasses.replace(_scenario(45.0, 20.0),
                              simulation=dataclasses.replace(_scenario(45.0).simulation,
                                                             dt_s=0.2, duration_s=20.0))
    table = native.run_batch([good, _simulator(bad), good], 20.0)
    assert list(table["diverged"]) == [False, True, False]
    assert not table["converged"][1] and table["steps_run"][1] < 100
    assert "diverged" in table["error"][1]
    assert list(table["steps_run"][[0, 2]]) == [2000, 2000]


def test_progress_counts_runs_and_its_exception_carries_the_finished_rows() -> None:
    sims = [_simulator(_scenario(h, 10.0)) for h in (0.0, 90.0)]
    seen: list[int] = []
    native.run_batch(sims, 10.0, progress=seen.append)
    assert seen and seen[-1] == 2 and seen == sorted(seen)

    def stop(done: int) -> None:
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError) as info:
        native.run_batch(sims, 10.0, progress=stop)
    partial = info.value.partial  # type: ignore[attr-defined]
    assert partial["index"].dtype == np.int64
    assert len(partial["index"]) == len(partial["converged"]) <= 2


def test_empty_batch_gives_empty_columns() -> None:
    table = native.run_batch([], 10.0)
    assert list(table) == native.BATCH_COLUMNS and all(len(c) == 0 for c in table.values())


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"duration_s": 0.0}, "duration_s"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"workers": 0}, "workers"),
        ({"workers": 1.5}, "workers"),
        ({"window_fraction": 2.0}, "window fraction"),
        ({"position_tolerance_m": -1.0}, "position tolerance"),
        ({"progress": 3}, "progress"),
    ],
)
def test_bad_arguments_are_handpos_errors_naming_the_value(kwargs: dict[str, object], words: str) -> None:
    args: dict[str, object] = {"duration_s": 10.0, **kwargs}
    duration = args.pop("duration_s")
    with pytest.raises(native.HandposError, match=words):
        native.run_batch([_simulator(_scenario(0.0, 10.0))], duration, **args)  # type: ignore[arg-type]


def test_a_non_simulator_item_is_named() -> None:
    with pytest.raises(native.HandposError, match=r"simulators\[1\] must be a handpos.Simulator"):
        native.run_batch([_simulator(_scenario(0.0, 10.0)), "boat"], 10.0)  # type: ignore[list-item]
    with pytest.raises(native.HandposError, match="simulators must be a sequence"):
        native.run_batch(3, 10.0)  # type: ignore[arg-type]


def test_a_duration_shorter_than_a_step_names_the_simulator() -> None:
    with pytest.raises(native.HandposError, match=r"simulators\[0\]: duration"):
        native.run_batch([_simulator(_scenario(0.0, 10.0))], 0.001)


def test_ctrl_c_stops_the_workers_and_keeps_the_finished_runs() -> None:
    import _thread
    import threading
    import time

    sim = _simulator(_scenario(45.0))
    sims = [sim] * 400  # each is copied: one object may be given many times
    timer = threading.Timer(0.3, _thread.interrupt_main)
    began = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            native.run_batch(sims, 600.0, workers=2)
    finally:
        timer.cancel()
    assert time.perf_counter() - began < 3.0
    partial = info.value.partial  # type: ignore[attr-defined]
    index = partial["index"]
    assert len(index) < len(sims) and list(index) == sorted(set(index))
    assert set(partial) == {"index", *native.BATCH_COLUMNS}
    assert partial["converged"].all()


def test_a_settling_time_needs_the_verdicts_window_in_both_engines() -> None:
    """The batch row and the single run apply one rule: a run that enters the 0.5 m band for
    good at t_in and ends 5 % of t_in later has no settling time (NaN, None); ended 50 %
    later, both report t_in."""
    def scenario(steps: int) -> handpos.Scenario:
        base = _scenario(0.0)
        return dataclasses.replace(base, simulation=dataclasses.replace(
            base.simulation, dt_s=0.05, duration_s=steps * 0.05))

    long = scenario(12_000).run()
    inside = (np.abs(long["cross_track_error"]) < 0.5) & (np.abs(long["along_track_error"]) < 0.5)
    steps_in = int(np.flatnonzero(~inside)[-1]) + 1
    assert 100 < steps_in < 6_000
    t_in = float(long["t"][steps_in])
    for steps, settles in ((steps_in + steps_in // 20, False), (steps_in + steps_in // 2, True)):
        s = scenario(steps)
        row = native.run_batch([_simulator(s)], s.simulation.duration_s, workers=1)
        single = s.run().summary["settling_time_s"]
        if settles:
            assert row["settling_time_s"][0] == t_in
            assert single == pytest.approx(t_in, abs=1e-9)
        else:
            assert math.isnan(row["settling_time_s"][0]), (t_in, row["settling_time_s"])
            assert single is None
