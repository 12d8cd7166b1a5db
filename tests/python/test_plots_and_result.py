"""Result, its files and its figures, on synthetic data (no native module needed)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handpos import _atomic, plots
from handpos.result import CSV_COLUMNS, Result, to_json_safe

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURE_FILES = ("path.png", "states.png", "errors.png", "inputs.png")
CRAB_RAD = math.atan2(-0.16, 1.05)

REPORT: dict[str, Any] = {
    "ok": False,
    "conditions": [
        {"name": "(13)", "equation": "0 < U_d < Y2/Y1", "description": "sway stability",
         "value": 1.062, "bound": 0.82, "holds": False},
        {"name": "(15) x", "equation": "k_vx k_px > k_Ix", "description": "Hurwitz",
         "value": 5.0, "bound": 0.007, "holds": True},
    ],
    "steady_state": {"crab_angle_rad": CRAB_RAD, "heading_rad": CRAB_RAD,
                     "relative_speed_m_s": 1.062, "tau_u": 0.134, "tau_r": 0.0,
                     "thrust_N": 2.55, "rudder_rad": 0.0},
}


def synthetic_data(n: int = 401, t_end_s: float = 200.0) -> dict[str, np.ndarray]:
    """A converging run shaped like the paper's case study (not a simulation)."""
    t = np.linspace(0.0, t_end_s, n)
    decay = np.exp(-t / 20.0)
    psi = CRAB_RAD + (math.pi / 4 - CRAB_RAD) * decay * np.cos(t / 15.0)
    hx = t - 10.0 * decay
    hy = 5.0 * decay
    data = {
        "t": t,
        "psi": psi,
        "hx": hx,
        "hy": hy,
        "x": hx - np.cos(psi),
        "y": hy - np.sin(psi),
        "u_r": 1.062 * (1.0 - decay) + 1.0 / 3.0,  # 1/3 checks full precision in the CSV
        "v_r": -0.004 * decay,
        "r": np.gradient(psi, t),
        "ref_x": t,
        "ref_y": np.zeros_like(t),
        "tau_u": 0.134 + decay,
        "tau_r": -0.05 * decay,
        "thrust": 2.55 + 19.0 * decay,
        "rudder": -0.1 * decay,
        "current_x_est": -0.05 * (1.0 - decay),
        "current_y_est": 0.16 * (1.0 - decay),
        "cross_track_error": hy,
        "along_track_error": hx - t,
        "thrust_cmd": 2.55 + 19.0 * decay,
        "rudder_cmd": -0.1 * decay,
        "integral_along": np.cumsum(hx - t),  # extra native key, not a CSV column
    }
    return data


def make_result(data: dict[str, np.ndarray] | None = None, **overrides: Any) -> Result:
    options: dict[str, Any] = {
        "name": "synthetic", "report": REPORT, "true_current_m_s": (-0.05, 0.16),
        "pivot_offset_m": 0.1544, "mode": "tracking", "dt_s": 0.5, "duration_s": 200.0,
        "sampling": "hold",
    }
    options.update(overrides)
    return Result.from_run(synthetic_data() if data is None else data, **options)


def reject_constant(token: str) -> None:
    raise AssertionError(f"summary.json contains {token}")


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=reject_constant)


def leftover_temp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(_atomic.TEMP_SUFFIX))


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path, list[Path]]:
    data = synthetic_data()
    data["current_x_est"] = data["current_x_est"].copy()
    data["current_x_est"][-1] = math.nan  # e.g. path following: not observable
    result = make_result(data)
    out = tmp_path_factory.mktemp("out")
    return result, out, result.write(out)


# ------------------------------------------------------------------------------ Result
def test_columns_and_access() -> None:
    result = make_result()
    # The CSV's columns: the 21 every Result has first, then every other one it has.
    assert result.columns[:21] == CSV_COLUMNS and set(result.columns) == set(result.keys())
    assert len(CSV_COLUMNS) == 21
    assert len(result) == 401
    assert result["t"][-1] == 200.0
    assert "integral_along" in result and "nope" not in result
    with pytest.raises(KeyError, match="'nope' is not recorded"):
        result["nope"]
    with pytest.raises(ValueError):
        result["t"][0] = 1.0  # read-only


def test_summary_content() -> None:
    summary = make_result().summary
    assert summary["name"] == "synthetic"
    assert summary["crab_angle_deg"] == pytest.approx(math.degrees(CRAB_RAD))
    assert summary["final_heading_deg"] == pytest.approx(math.degrees(CRAB_RAD), abs=1e-2)
    assert summary["current_estimate"] == pytest.approx([-0.05, 0.16], abs=1e-3)
    assert summary["true_current"] == [-0.05, 0.16]
    assert abs(summary["final_cross_track_error_m"]) < 1e-3
    assert abs(summary["final_along_track_error_m"]) < 1e-3
    assert summary["pivot_offset_m"] == 0.1544
    assert summary["report"]["ok"] is False
    assert [c["name"] for c in summary["report"]["conditions"]] == ["(13)", "(15) x"]
    assert set(summary["report"]["conditions"][0]) >= {"equation", "value", "bound", "holds"}
    assert summary["report"]["steady_state"]["heading_rad"] == CRAB_RAD
    assert (summary["steps"], summary["dt"], summary["duration"]) == (400, 0.5, 200.0)
    assert summary["sampling"] == "hold"
    assert summary["diverged"] is False and summary["error"] is None
    assert summary["final_time_s"] == 200.0


def test_final_heading_is_wrapped() -> None:
    data = synthetic_data()
    data["psi"] = data["psi"] + 4 * math.pi
    assert make_result(data).summary["final_heading_deg"] == pytest.approx(
        math.degrees(CRAB_RAD), abs=1e-2)


def test_divergence_summary() -> None:
    result = make_result(diverged=True, error="state left the envelope", divergence_step=400,
                         divergence_t_s=200.0)
    assert result.diverged and not result.interrupted
    assert result.error == "state left the envelope"
    assert result.summary["divergence"] == {"step": 400, "t_s": 200.0}


def test_summary_is_a_copy() -> None:
    result = make_result()
    result.summary["name"] = "changed"
    assert result.summary["name"] == "synthetic"


def test_result_refuses_bad_data() -> None:
    data = synthetic_data()
    del data["rudder"]
    with pytest.raises(ValueError, match="missing columns: rudder"):
        make_result(data)
    data = synthetic_data()
    data["x"] = data["x"][:-1]
    with pytest.raises(ValueError, match="column 'x'"):
        make_result(data)
    data = synthetic_data()
    data["y"] = np.zeros((401, 2))
    with pytest.raises(ValueError, match="1-D"):
        make_result(data)


def test_to_json_safe() -> None:
    value = {"a": [1.0, math.nan, {"b": np.float64(math.inf)}], "c": np.arange(2), "d": True}
    assert to_json_safe(value) == {"a": [1.0, None, {"b": None}], "c": [0, 1], "d": True}
    with pytest.raises(TypeError):
        to_json_safe({"x": object()})


# ------------------------------------------------------------------------------ files
def test_written_files(written: tuple[Result, Path, list[Path]]) -> None:
    _, out, paths = written
    assert [p.name for p in paths] == ["trajectory.csv", "summary.json", *FIGURE_FILES]
    assert all(p.parent == out and p.is_file() for p in paths)
    assert leftover_temp_files(out) == []


def test_csv_header_and_full_precision(written: tuple[Result, Path, list[Path]]) -> None:
    result, out, _ = written
    text = (out / "trajectory.csv").read_text(encoding="utf-8")
    assert text.splitlines()[0] == ",".join(result.columns)
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape == (401, len(result.columns))
    for i, column in enumerate(result.columns):
        np.testing.assert_array_equal(table[:, i], result[column])  # exact, NaN included
    assert f",{float(result['u_r'][-1])!r}," in text  # 17 significant digits survive


def test_summary_json_has_no_nan(written: tuple[Result, Path, list[Path]]) -> None:
    result, out, _ = written
    summary = read_json(out / "summary.json")
    assert summary == result.summary
    assert summary["current_estimate"][0] is None  # NaN became null
    assert summary["current_estimate"][1] == pytest.approx(0.16, abs=1e-3)


@pytest.mark.parametrize("name", FIGURE_FILES)
def test_figures_are_png(written: tuple[Result, Path, list[Path]], name: str) -> None:
    _, out, _ = written
    data = (out / name).read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 20_000


def test_write_without_figures(tmp_path: Path) -> None:
    paths = make_result().write(tmp_path / "new" / "folder", figures=False)
    assert [p.name for p in paths] == ["trajectory.csv", "summary.json"]


@pytest.mark.parametrize("n", [0, 1])
def test_tiny_results_write(tmp_path: Path, n: int) -> None:
    data = {k: v[:n] for k, v in synthetic_data().items()}
    result = make_result(data, diverged=True, error="diverged at once")
    result.write(tmp_path)
    summary = read_json(tmp_path / "summary.json")
    assert summary["steps"] == 0
    if n == 0:
        assert summary["final_heading_deg"] is None and summary["current_estimate"] == [None, None]
    lines = (tmp_path / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 1 + n
    for name in FIGURE_FILES:
        assert (tmp_path / name).read_bytes().startswith(PNG_SIGNATURE)


def test_interrupted_write_keeps_the_old_file(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    make_result().write(tmp_path)
    before = {name: (tmp_path / name).read_bytes() for name in ("trajectory.csv", "summary.json",
                                                                "path.png")}

    def failing_replace(src: Any, dst: Any) -> None:
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(os, "replace", failing_replace)
    other = make_result(name="other run")
    with pytest.raises(OSError, match="simulated"):
        other.write(tmp_path)
    with pytest.raises(OSError, match="simulated"):
        other.write_summary(tmp_path / "summary.json")
    with pytest.raises(OSError, match="simulated"):
        plots.write_figures(other, tmp_path)
    for name, content in before.items():
        assert (tmp_path / name).read_bytes() == content
    assert leftover_temp_files(tmp_path) == []


def test_ctrl_c_while_writing_leaves_no_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "file.csv"
    target.write_text("old\n", encoding="utf-8")
    with pytest.raises(KeyboardInterrupt), _atomic.atomic_open(target) as handle:
        handle.write("new, half written")
        raise KeyboardInterrupt
    assert target.read_text(encoding="utf-8") == "old\n"
    assert leftover_temp_files(tmp_path) == []
    _atomic.atomic_write_text(tmp_path / "fresh.txt", "x\n")
    assert (tmp_path / "fresh.txt").read_text(encoding="utf-8") == "x\n"


# ------------------------------------------------------------------------------ figures
def test_hull_outline_points_along_the_heading() -> None:
    east, north = plots.hull_outline(100.0, 50.0, 0.0, 2.0)
    assert north.max() == pytest.approx(101.0) and east[np.argmax(north)] == pytest.approx(50.0)
    east, north = plots.hull_outline(100.0, 50.0, math.pi / 2, 2.0)  # heading east
    assert east.max() == pytest.approx(51.0) and north[np.argmax(east)] == pytest.approx(100.0)
    assert (east[0], north[0]) == (east[-1], north[-1])  # closed polygon


def test_figures_have_titles_labels_legends_and_grid() -> None:
    result = make_result()
    for name, draw in plots.FIGURES.items():
        figure = draw(result)
        axes = figure.get_axes()
        assert axes, name
        has_title = bool(figure.get_suptitle()) or any(ax.get_title() for ax in axes)
        assert has_title, name
        for ax in axes:
            assert ax.get_ylabel(), name
            assert ax.get_legend() is not None, name
            assert any(line.get_visible() for line in ax.get_xgridlines()), name
        assert any("[s]" in ax.get_xlabel() or "[m]" in ax.get_xlabel() for ax in axes), name
    path_axes = plots.path_figure(result).get_axes()[0]
    assert "east" in path_axes.get_xlabel() and "north" in path_axes.get_ylabel()
    assert path_axes.get_aspect() == 1.0
    legend = path_axes.get_legend()
    assert legend is not None
    legend_texts = [t.get_text() for t in legend.get_texts()]
    assert any("outline" in t for t in legend_texts) and any("reference" in t for t in legend_texts)


def test_states_figure_shows_the_predicted_crab_angle() -> None:
    ax = plots.states_figure(make_result()).get_axes()[0]
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert dashed and np.allclose(dashed[0].get_ydata(), math.degrees(CRAB_RAD))


# ------------------------------------------------------------------------------ decimation
def spiky_series(n: int = 60_001, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A noisy decay with one-sample spikes up and down (a step of a hold-sampled input)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    y = np.exp(-t / 100.0) + 0.01 * rng.standard_normal(n)
    y[12_345] = 7.0   # the global maximum, one sample wide
    y[54_321] = -3.0  # the global minimum
    return t, y


def test_decimated_series_keeps_the_global_min_max_and_its_ends() -> None:
    t, y = spiky_series()
    td, yd = plots.decimate(t, y)
    assert len(yd) <= plots.MAX_POINTS + 2 < len(y)
    assert yd.max() == y.max() == 7.0 and yd.min() == y.min() == -3.0
    assert (td[0], yd[0], td[-1], yd[-1]) == (t[0], y[0], t[-1], y[-1])
    assert np.all(np.diff(td) > 0)  # still a function of time, in order
    # Every kept point is a sample of the original (not an average).
    index = np.rint(td / 0.01).astype(int)
    np.testing.assert_array_equal(y[index], yd)
    # Plain striding to the same number of points would have lost both spikes.
    stride = len(y) // len(yd) + 1
    assert y[::stride].max() < 7.0 and y[::stride].min() > -3.0


def test_decimation_keeps_the_envelope_of_every_stretch() -> None:
    """Over any stretch of 1 % of the run, the decimated line reaches (to the noise level) the
    same extremes as the original: no stretch loses its spikes."""
    t, y = spiky_series(seed=2)
    td, yd = plots.decimate(t, y)
    edges = np.linspace(t[0], t[-1], 101)
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside, kept = (t >= lo) & (t <= hi), (td >= lo) & (td <= hi)
        # A kept bin may straddle the stretch's edge: allow the noise at the edges (4 sigma).
        assert yd[kept].max() >= y[inside].max() - 0.04
        assert yd[kept].min() <= y[inside].min() + 0.04


def test_short_series_are_not_decimated_and_gaps_stay_gaps() -> None:
    t, y = spiky_series()
    td, yd = plots.decimate(t[:plots.MAX_POINTS], y[:plots.MAX_POINTS])
    np.testing.assert_array_equal(yd, y[:plots.MAX_POINTS])
    np.testing.assert_array_equal(td, t[:plots.MAX_POINTS])
    t, y = spiky_series()
    y[30_000:30_010] = math.nan  # e.g. a value that was not computed: a gap in the line
    _, yd = plots.decimate(t, y)
    assert np.isnan(yd).sum() >= 1 and np.nanmax(yd) == 7.0
    with pytest.raises(ValueError, match="different lengths"):
        plots.envelope_indices(t, y[:-1])


def test_a_path_keeps_its_extremes_in_both_coordinates() -> None:
    t, north = spiky_series(seed=3)
    east = np.sin(t / 50.0)
    east[40_000] = 9.0
    keep = plots.envelope_indices(north, east)
    assert len(keep) <= plots.MAX_POINTS + 4
    assert {12_345, 54_321, 40_000, 0, len(t) - 1} <= set(keep.tolist())


def long_result(**overrides: Any) -> Result:
    """The synthetic run at the paper's 60,001 samples, with a one-sample spike in r."""
    data = synthetic_data(n=60_001, t_end_s=600.0)
    data["r"] = data["r"].copy()
    data["r"][33_333] = 2.0  # rad/s
    return make_result(data, **overrides)


def test_every_line_of_every_figure_is_decimated() -> None:
    result = long_result()
    for name, draw in plots.FIGURES.items():
        for ax in draw(result).get_axes():
            for line in ax.get_lines():
                assert len(line.get_xdata()) <= plots.MAX_POINTS + 4, (name, line.get_label())
    rate = next(line for line in plots.states_figure(result).get_axes()[1].get_lines()
                if line.get_label() == "yaw rate $r$")
    assert np.max(rate.get_ydata()) == pytest.approx(math.degrees(2.0))  # the spike is drawn


# ------------------------------------------------------------------------------ figure content
COURSE_RAD = math.radians(30.0)


def report_on_course(course_rad: float) -> dict[str, Any]:
    """REPORT for a line at ``course_rad``: the heading is the course plus the crab angle."""
    report = dict(REPORT)
    report["steady_state"] = {**REPORT["steady_state"], "heading_rad": course_rad + CRAB_RAD}
    return report


def path_following_result(with_cross_estimate: bool = True) -> Result:
    data = synthetic_data()
    t = data["t"]
    data["current_x_est"] = np.full_like(t, math.nan)  # not observable in path following
    data["current_y_est"] = np.full_like(t, math.nan)
    data["along_track_error"] = -10.0 - 0.05 * t  # free: drifts, is no error
    if with_cross_estimate:
        data["current_cross_est"] = 0.18 * (1.0 - np.exp(-t / 30.0)) + 0.1 * np.exp(-t / 5.0)
    return make_result(data, mode="path_following", report=report_on_course(COURSE_RAD))


def test_path_following_current_panel_shows_the_cross_current_estimate() -> None:
    result = path_following_result()
    ax = plots.errors_figure(result).get_axes()[1]
    estimate = result["current_cross_est"]
    drawn = [line for line in ax.get_lines() if len(line.get_xdata()) > 2]
    assert len(drawn) == 1
    np.testing.assert_array_equal(drawn[0].get_ydata(), estimate)  # 401 samples: all drawn
    # The true current across a line at 30 deg, to starboard: (-sin 30, cos 30) . (-0.05, 0.16).
    true_cross = 0.05 * 0.5 + 0.16 * math.sqrt(3.0) / 2.0
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 1 and np.allclose(dashed[0].get_ydata(), true_cross)
    assert f"{true_cross:.4g} m/s" in str(dashed[0].get_label())


def test_path_following_does_not_plot_the_free_along_track_position_as_an_error() -> None:
    result = path_following_result()
    ax = plots.errors_figure(result).get_axes()[0]
    labels = [str(line.get_label()) for line in ax.get_lines()]
    assert not any("along" in label for label in labels)
    for line in ax.get_lines():
        assert not np.array_equal(line.get_ydata(), result["along_track_error"])
    cross = [line for line in ax.get_lines() if line.get_label() == "cross-track error"]
    assert len(cross) == 1
    np.testing.assert_array_equal(cross[0].get_ydata(), result["cross_track_error"])
    assert "free" in ax.get_title()
    # Tracking keeps both errors.
    tracking = plots.errors_figure(make_result()).get_axes()[0]
    assert {"along-track error", "cross-track error"} <= {
        str(line.get_label()) for line in tracking.get_lines()}


def test_path_following_without_the_recorded_cross_estimate_still_draws() -> None:
    ax = plots.errors_figure(path_following_result(with_cross_estimate=False)).get_axes()[1]
    assert ax.get_legend() is not None
    assert any("not recorded" in text.get_text() for text in ax.texts)


def test_heading_legend_names_the_value_its_line_is_drawn_at() -> None:
    """On a line at 30 deg the crab angle (-8.66 deg, relative to the line) and the heading
    (21.34 deg) differ; the dashed line is at the heading, and its label says both."""
    result = make_result(report=report_on_course(COURSE_RAD))
    ax = plots.states_figure(result).get_axes()[0]
    dashed = next(line for line in ax.get_lines() if line.get_linestyle() == "--")
    level = float(np.asarray(dashed.get_ydata())[0])
    label = str(dashed.get_label())
    # The recorded psi ends near the crab angle, so the drawn branch is 2 pi away: only the
    # wrapped value is the predicted heading.
    assert math.remainder(level - math.degrees(COURSE_RAD + CRAB_RAD), 360.0) == pytest.approx(
        0.0, abs=1e-9)
    assert label == (f"predicted heading (course + crab angle {math.degrees(CRAB_RAD):.3f} deg) "
                     f"= {level:.3f} deg")


def test_pivot_point_is_drawn_over_h_and_the_legend_says_how_close() -> None:
    ax = plots.path_figure(make_result()).get_axes()[0]
    lines = {str(line.get_label()): line for line in ax.get_lines()}
    hand = lines["hand position $\\mathbf{h}$"]
    pivot = next(line for label, line in lines.items() if label.startswith("pivot point"))
    assert pivot.get_zorder() > hand.get_zorder()
    assert pivot.get_linestyle() != "-" and pivot.get_linewidth() < hand.get_linewidth()
    # synthetic_data puts the pivot point l = 1 m behind h.
    assert "within 1 m of" in str(pivot.get_label())
