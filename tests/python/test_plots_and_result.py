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
    assert result.columns == CSV_COLUMNS
    assert len(CSV_COLUMNS) == 19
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
    assert text.splitlines()[0] == ",".join(CSV_COLUMNS)
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape == (401, 19)
    for i, column in enumerate(CSV_COLUMNS):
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
