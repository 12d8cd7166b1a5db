"""Figures of a sweep, over its first two varied keys (one key: along it), drawn with
matplotlib's Agg canvas as :mod:`handpos.plots` does.

- ``region-of-attraction.png``: where the runs converged and where not (the fraction converged
  where several runs share a point, over the other keys), or the metric ``[figures] metric``
  names (``--metric``: a worst or RMS error, the settling time ..., the median at a point);
- ``settling-time.png``: the settling time of the converged runs (the median at a point);
- ``condition-13.png``, when the sweep varies u_d, the current or the hand distance: where
  condition (13) of Theorem 1 holds next to where the runs converged.

Over the two entries of a NED position (``initial.hand_position`` ...) a map is drawn as the
paths are (:mod:`handpos.plots`): east (y) to the right, north (x) up, equal aspect.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure

from handpos._sweep_spec import CONDITION_COLUMN, METRICS, condition_columns
from handpos.plots import DPI, _new_figure, write_drawn

if TYPE_CHECKING:
    from handpos._sweep_spec import SweepResult

__all__ = ["FIGURES", "condition_figure", "region_figure", "settling_figure", "write_figures"]

MAX_BINS = 40  # a random key is binned into at most this many intervals along an axis
_NOT_CONVERGED = "#d62728"
_CONVERGED = "#2ca02c"
_OUTCOME = ListedColormap([_NOT_CONVERGED, "#ff7f0e", "#bcbd22", _CONVERGED])


# What a key is, for an axis label (the key itself is what the sweep file says).
_WHAT = {
    "initial.hand_position[0]": "initial hand position x, north [m]",
    "initial.hand_position[1]": "initial hand position y, east [m]",
    "initial.position[0]": "initial pivot point x, north [m]",
    "initial.position[1]": "initial pivot point y, east [m]",
    "initial.heading_deg": "initial heading [deg]",
    "trajectory.speed": "u_d [m/s]",
    "trajectory.course_deg": "course [deg]",
    "current.velocity[0]": "current V_x [m/s]",
    "current.velocity[1]": "current V_y [m/s]",
    "controller.hand_distance": "hand distance l [m]",
    "simulation.dt": "dt [s]",
}


NED_POSITIONS = ("initial.hand_position", "initial.position", "trajectory.start")
"""Keys whose two entries are a NED position [x north, y east] (m)."""


def _north_east(keys: list[str]) -> list[str] | None:
    """``keys`` as [east, north] when they are the two entries of one NED position, else None."""
    for name in NED_POSITIONS:
        if sorted(keys) == [f"{name}[0]", f"{name}[1]"]:
            return [f"{name}[1]", f"{name}[0]"]
    return None


def _label(name: str) -> str:
    what = _WHAT.get(name)
    return f"{name}: {what}" if what else name


def _bins(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each value's bin and the bins' centres: the distinct values of a product key, else
    MAX_BINS equal intervals."""
    distinct = np.unique(x)
    if len(distinct) <= MAX_BINS:
        return np.searchsorted(distinct, x), distinct
    edges = np.linspace(x.min(), x.max(), MAX_BINS + 1)
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, MAX_BINS - 1)
    return index, 0.5 * (edges[:-1] + edges[1:])


def _points(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The distinct (x, y) points, each run's point, and whether every run has its own."""
    pairs = np.stack([x, y], axis=1)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    return unique[:, 0], unique[:, 1], inverse, len(unique) == len(x)


def _size(count: int) -> float:
    return float(np.clip(24000.0 / max(count, 1), 3.0, 120.0))


def _mean_at(groups: np.ndarray, count: int, values: np.ndarray) -> np.ndarray:
    sums = np.bincount(groups, weights=values, minlength=count)
    n = np.bincount(groups, minlength=count)
    return sums / np.maximum(n, 1)


def _median_at(groups: np.ndarray, count: int, values: np.ndarray) -> np.ndarray:
    out = np.full(count, np.nan)
    for g in range(count):
        chosen = values[(groups == g) & np.isfinite(values)]
        if len(chosen):
            out[g] = np.median(chosen)
    return out


def _axes_keys(result: SweepResult, prefer: list[str] | None = None) -> list[str]:
    """The columns of the horizontal and the vertical axis: the first two varied, a NED
    position's as [east, north]."""
    varied = list(result.spec.varied)
    if prefer:
        rest = [k for k in varied if k not in prefer]
        varied = [*prefer, *rest]
    return _north_east(varied[:2]) or varied[:2]


def _frame(ax: Axes, keys: list[str]) -> None:
    """Labels, grid, and a position's map at equal aspect (the paths' frame)."""
    ax.set_xlabel(_label(keys[0]))
    ax.set_ylabel(_label(keys[1]))
    if _north_east(keys) == keys:
        ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def _converged(result: SweepResult) -> np.ndarray:
    return np.asarray(result.table["converged"], dtype=bool)


def _draw_fraction(ax: Axes, result: SweepResult, keys: list[str], ok: np.ndarray,
                   title: str, what: str) -> None:
    """``ok`` run by run over ``keys``: marks (green / red) where each run has its point, else
    the fraction at each point."""
    table = result.table
    if len(keys) == 1:
        x = np.asarray(table[keys[0]], dtype=np.float64)
        index, centres = _bins(x)
        fraction = _mean_at(index, len(centres), ok.astype(np.float64))
        ax.plot(centres, fraction, "o-", color="#1f77b4", markersize=4)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(_label(keys[0]))
        ax.set_ylabel(f"fraction {what}")
        ax.set_title(title)
        ax.grid(True, alpha=0.4)
        return
    x = np.asarray(table[keys[0]], dtype=np.float64)
    y = np.asarray(table[keys[1]], dtype=np.float64)
    px, py, groups, single = _points(x, y)
    if single:
        ax.scatter(x[ok], y[ok], s=_size(len(x)), c=_CONVERGED, marker="o", linewidths=0,
                   label=f"{what} ({int(ok.sum())})")
        ax.scatter(x[~ok], y[~ok], s=_size(len(x)) * 1.5, c=_NOT_CONVERGED, marker="x",
                   label=f"not {what} ({int((~ok).sum())})")
        ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
    else:
        fraction = _mean_at(groups, len(px), ok.astype(np.float64))
        marks = ax.scatter(px, py, c=fraction, cmap="RdYlGn", vmin=0.0, vmax=1.0, marker="s",
                           s=_size(len(px)), linewidths=0)
        ax.figure.colorbar(marks, ax=ax, label=f"fraction {what} (over the other keys)")
    _frame(ax, keys)
    ax.set_title(title)


def _norm(values: np.ndarray) -> Normalize:
    """A log scale for a positive metric over more than two decades (errors that go from 1e-5
    m to metres), else linear."""
    finite = values[np.isfinite(values)]
    if len(finite) and finite.min() > 0 and finite.max() > 100 * finite.min():
        return LogNorm(vmin=float(finite.min()), vmax=float(finite.max()))
    return Normalize(vmin=float(finite.min()) if len(finite) else 0.0,
                     vmax=float(finite.max()) if len(finite) else 1.0)


def _draw_metric(ax: Axes, result: SweepResult, keys: list[str], metric: str,
                 title: str) -> None:
    """The metric run by run over ``keys`` (the median where runs share a point); a run
    without a value (a settling time of a run that never settled, NaN) as a red cross."""
    table = result.table
    value = np.asarray(table[metric], dtype=np.float64)
    what = METRICS[metric]
    if len(keys) == 1:
        x = np.asarray(table[keys[0]], dtype=np.float64)
        known = np.isfinite(value)
        ax.scatter(x[known], value[known], s=8, c="#1f77b4", label="runs")
        index, centres = _bins(x)
        ax.plot(centres, _median_at(index, len(centres), value), "k-", label="median")
        if (~known).any():
            ax.scatter(x[~known], np.zeros(int((~known).sum())), marker="x", c=_NOT_CONVERGED,
                       label="no value")
        if isinstance(_norm(value), LogNorm):
            ax.set_yscale("log")
        ax.set_xlabel(_label(keys[0]))
        ax.set_ylabel(what)
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(True, alpha=0.4)
        ax.set_title(title)
        return
    _draw_map(ax, table, keys, value, what, lambda n: f"no value ({n})", log=True)
    ax.set_title(title)


def _draw_map(ax: Axes, table: Mapping[str, Any], keys: list[str], value: np.ndarray, what: str,
              missing: Callable[[int], str], *, log: bool) -> None:
    """``value`` over the two ``keys`` in colour (the median where runs share a point, on a
    log scale if ``log`` and the values span decades), the runs without one as red crosses
    labelled ``missing(count)``, in the frame of :func:`_frame`."""
    x = np.asarray(table[keys[0]], dtype=np.float64)
    y = np.asarray(table[keys[1]], dtype=np.float64)
    px, py, groups, single = _points(x, y)
    shown = value if single else _median_at(groups, len(px), value)
    xs, ys = (x, y) if single else (px, py)
    known = np.isfinite(shown)
    marks = ax.scatter(xs[known], ys[known], c=shown[known], cmap="viridis",
                       norm=_norm(shown) if log else None, s=_size(len(xs)),
                       marker="o" if single else "s", linewidths=0)
    if known.any():
        ax.figure.colorbar(marks, ax=ax, label=what
                           + ("" if single else " (median over the other keys)"))
    if (~known).any():
        ax.scatter(xs[~known], ys[~known], c=_NOT_CONVERGED, marker="x",
                   s=_size(len(xs)) * 1.5, label=missing(int((~known).sum())))
        ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
    _frame(ax, keys)


def region_figure(result: SweepResult) -> Figure:
    """Where the runs converged, or the metric the sweep names, over the first two keys."""
    figure = _new_figure(7.5, 6.0)
    ax = figure.add_subplot()
    ok = _converged(result)
    metric = result.spec.model.figures.metric
    title = f"Region of attraction: {int(ok.sum())} of {len(ok)} runs converged"
    if metric == "converged":
        _draw_fraction(ax, result, _axes_keys(result), ok, title, "converged")
    else:
        _draw_metric(ax, result, _axes_keys(result), metric, f"{title}\n{METRICS[metric]}")
    return figure


def settling_figure(result: SweepResult) -> Figure:
    figure = _new_figure(7.5, 6.0)
    ax = figure.add_subplot()
    table = result.table
    keys = _axes_keys(result)
    ok = _converged(result)
    settle = np.where(ok, np.asarray(table["settling_time_s"], dtype=np.float64), np.nan)
    if len(keys) == 1:
        x = np.asarray(table[keys[0]], dtype=np.float64)
        ax.scatter(x[ok], settle[ok], s=8, c="#1f77b4", label="converged runs")
        index, centres = _bins(x)
        ax.plot(centres, _median_at(index, len(centres), settle), "k-", label="median")
        if (~ok).any():
            ax.scatter(x[~ok], np.zeros(int((~ok).sum())), marker="x", c=_NOT_CONVERGED,
                       label="not converged")
        ax.set_xlabel(_label(keys[0]))
        ax.set_ylabel("settling time [s]")
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(True, alpha=0.4)
    else:
        _draw_map(ax, table, keys, settle, "settling time [s]", lambda _: "not converged", log=False)
    ax.set_title("Settling time of the converged runs")
    return figure


def condition_figure(result: SweepResult) -> Figure:
    figure = _new_figure(13.0, 5.5)
    keys = _axes_keys(result, condition_columns(result.spec))
    holds = np.asarray(result.table[CONDITION_COLUMN], dtype=bool)
    ok = _converged(result)
    left, right = figure.subplots(1, 2, sharex=True, sharey=len(keys) == 2)
    _draw_fraction(left, result, keys, holds,
                   f"Condition (13) of Theorem 1 holds: {int(holds.sum())} of {len(holds)} runs",
                   "where (13) holds")
    _draw_fraction(right, result, keys, ok,
                   f"Converged: {int(ok.sum())} of {len(ok)} runs", "converged")
    return figure


FIGURES: dict[str, Callable[[SweepResult], Figure]] = {
    "region-of-attraction.png": region_figure,
    "settling-time.png": settling_figure,
    "condition-13.png": condition_figure,
}


def write_figures(result: SweepResult, out: Path, dpi: int = DPI) -> list[Path]:
    """Draw the figures that apply to the sweep and write each atomically into ``out``
    (condition-13.png only where the sweep varies a key of (13))."""
    if not result.spec.varied:
        return []
    figures = {name: draw for name, draw in FIGURES.items()
               if name != "condition-13.png" or CONDITION_COLUMN in result.table}
    return write_drawn(figures, result, out, dpi)
