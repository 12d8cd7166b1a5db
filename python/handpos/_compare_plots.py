"""The figures of ``handpos compare`` (matplotlib, Agg canvas, no pyplot state):

* ``compare-path.png``: the three pivot paths on one plot with the legs and waypoints (NED,
  east right, north up, equal aspect);
* ``compare-cross-track.png``: |pivot cross-track error| over time, log scale, with the 0.5 m
  settling tolerance;
* ``compare-inputs.png``: the applied thrust and rudder of the three runs with their limits;
* ``compare.gif``: the three vessels side by side, one panel per controller (about
  :data:`GIF_FRAMES` frames at a low dpi).

It draws a :class:`Compared` (a :class:`handpos.comparison.Comparison`, which writes itself
with this module; so this module does not import that one).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from handpos.plots import (RecordedRun, _finish, _new_figure, _plot, envelope_indices,
                           hull_outline, write_drawn)
from handpos.result import SETTLING_TOLERANCE_M
from handpos.scenario import Scenario, WaypointsConfig, curve_of

FloatArray = npt.NDArray[np.float64]

COLOURS = {"tracking": "tab:blue", "path_following": "tab:orange", "ilos": "tab:green"}
GIF_FRAMES = 120
GIF_DPI = 60
GIF_FPS = 20
GIF_COLOURS = 32


class Compared(Protocol):
    """What the figures read of a comparison (:class:`handpos.comparison.Comparison`): the
    scenario, each controller's run, its label, and the pivot cross-track errors."""

    @property
    def scenario(self) -> Scenario: ...

    @property
    def results(self) -> Mapping[str, RecordedRun]: ...

    @property
    def labels(self) -> Mapping[str, str]: ...

    def cross_track_errors(self) -> Mapping[str, FloatArray]: ...


LOG_FLOOR_M = 1e-9
"""|errors| below this are drawn at it on the log scale (an exact 0 has no logarithm)."""


def _legs_ne(comparison: Compared) -> tuple[FloatArray, FloatArray, bool]:
    """(north, east) of the path to draw and whether it is waypoints. For a line: from its
    start to the farthest the runs went along it."""
    trajectory = comparison.scenario.trajectory
    curve = curve_of(trajectory)
    if curve is not None:  # a curved path (rounded corners too): drawn from its own equation
        from handpos import _handpos as native

        drawn = native.path_points(curve["path"])
        return drawn["x_m"], drawn["y_m"], False
    if isinstance(trajectory, WaypointsConfig):
        points = np.asarray(trajectory.points_m, dtype=np.float64)
        return points[:, 0], points[:, 1], True
    x0, y0 = trajectory.start_m
    chi = trajectory.course_rad
    along = [0.0]
    for result in comparison.results.values():
        s = (result["x"] - x0) * math.cos(chi) + (result["y"] - y0) * math.sin(chi)
        s = s[np.isfinite(s)]
        if s.size:
            along += [float(s.min()), float(s.max())]
    lo, hi = min(along), max(along)
    return (np.array([x0 + lo * math.cos(chi), x0 + hi * math.cos(chi)]),
            np.array([y0 + lo * math.sin(chi), y0 + hi * math.sin(chi)]), False)


def _draw_legs(ax: Axes, comparison: Compared, label: bool = True) -> None:
    north, east, waypoints = _legs_ne(comparison)
    ax.plot(east, north, color="0.45", linestyle="--", linewidth=1.0, zorder=1,
            label=("legs" if waypoints else "reference path") if label else None)
    if waypoints:
        ax.plot(east, north, linestyle="none", marker="D", markersize=4, color="0.45",
                zorder=1, label="waypoints" if label else None)


def path_figure(comparison: Compared) -> Figure:
    labels = comparison.labels
    figure = _new_figure(8.0, 7.0)
    ax = figure.subplots()
    _draw_legs(ax, comparison)
    for name, result in comparison.results.items():
        x, y = result["x"], result["y"]
        keep = envelope_indices(x, y)
        ax.plot(y[keep], x[keep], color=COLOURS[name], linewidth=1.2, label=labels[name])
    first = next(iter(comparison.results.values()))
    if len(first):
        ax.plot(first["y"][:1], first["x"][:1], "o", color="black", label="start (all three)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("pivot point paths (NED: north up, east right)")
    _finish(ax, "east y [m]", "north x [m]")
    figure.suptitle(f"{comparison.scenario.name}: three controllers, one scenario")
    return figure


def cross_track_figure(comparison: Compared) -> Figure:
    labels = comparison.labels
    figure = _new_figure(9.0, 4.8)
    ax = figure.subplots()
    for name, cross in comparison.cross_track_errors().items():
        t = comparison.results[name]["t"]
        magnitude = np.maximum(np.abs(cross), LOG_FLOOR_M)
        _plot(ax, t, magnitude, color=COLOURS[name], linewidth=1.0, label=labels[name])
    ax.axhline(SETTLING_TOLERANCE_M, color="black", linestyle="--", linewidth=0.8,
               label=f"settling tolerance {SETTLING_TOLERANCE_M} m")
    ax.set_yscale("log")
    ax.set_title(f"|cross-track error| of the pivot point to the active leg (drawn at "
                 f"{LOG_FLOOR_M:g} m when below)")
    _finish(ax, "time t [s]", "|pivot cross-track error| [m]")
    figure.suptitle(comparison.scenario.name)
    return figure


def inputs_figure(comparison: Compared) -> Figure:
    labels = comparison.labels
    actuators = comparison.scenario.actuators
    figure = _new_figure(9.0, 6.5)
    axes = figure.subplots(2, 1, sharex=True)
    for ax, column, scale, limits, ylabel in (
        (axes[0], "thrust", 1.0, actuators.thrust_n, "applied thrust $T_u$ [N]"),
        (axes[1], "rudder", math.degrees(1.0), actuators.rudder_deg and
         tuple(math.radians(v) for v in actuators.rudder_deg), "applied rudder $T_r$ [deg]"),
    ):
        for name, result in comparison.results.items():
            _plot(ax, result["t"], result[column] * scale, color=COLOURS[name],
                  linewidth=0.8, alpha=0.75, label=labels[name])
        if limits is not None:
            for i, bound in enumerate(limits):
                ax.axhline(float(bound) * scale, color="tab:red", linestyle="-.", linewidth=1.0,
                           label=None if i else "actuator limits")
            low, high = (float(b) * scale for b in limits)
            ax.set_ylim(low - 0.15 * (high - low), high + 0.15 * (high - low))
        _finish(ax, "time t [s]" if column == "rudder" else None, ylabel)
    if actuators.limited:
        axes[0].set_title("inputs applied (after the actuator limits)")
    else:
        axes[0].set_title("inputs applied (no actuator limits in this scenario)")
    figure.suptitle(f"{comparison.scenario.name}: thrust and rudder")
    return figure


def _extent(comparison: Compared) -> tuple[float, float, float, float]:
    """(east min, east max, north min, north max) of every path and leg, with a margin."""
    north, east, _ = _legs_ne(comparison)
    es, ns = [east], [north]
    for result in comparison.results.values():
        es.append(result["y"][np.isfinite(result["y"])])
        ns.append(result["x"][np.isfinite(result["x"])])
    e, n = np.concatenate(es), np.concatenate(ns)
    e0, e1, n0, n1 = float(e.min()), float(e.max()), float(n.min()), float(n.max())
    size = max(e1 - e0, n1 - n0, 10.0)
    ce, cn = 0.5 * (e0 + e1), 0.5 * (n0 + n1)
    half = 0.55 * size
    return ce - half, ce + half, cn - half, cn + half


def write_gif(comparison: Compared, target: Path, frames: int | None = None,
              dpi: int | None = None) -> Path:
    """The three vessels side by side, one panel each, each panel a window of the same size
    that follows its vessel (the whole paths are in ``compare-path.png``), written to a
    temporary file next to ``target``, then moved over it.

    The frames are blitted: the panels' frames and titles are drawn once, and each frame
    draws only the legs, trails, hulls and clock over that background (redrawing the whole figure, as
    matplotlib.animation's FuncAnimation with PillowWriter does, took about 0.1 s a frame
    here). Pillow writes the GIF as PillowWriter does (looping), every frame with one palette of
    :data:`GIF_COLOURS` colours, undithered (the frames are flat colours)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    labels = comparison.labels
    frames = GIF_FRAMES if frames is None else frames
    dpi = GIF_DPI if dpi is None else dpi
    names = list(comparison.results)
    # A fixed layout: constrained layout would be solved again for every frame.
    figure = Figure(figsize=(3.2 * len(names), 3.6), dpi=dpi)
    canvas = FigureCanvasAgg(figure)
    axes = figure.subplots(1, len(names))
    figure.subplots_adjust(left=0.01, right=0.99, bottom=0.02, top=0.84, wspace=0.04)
    e0, e1, _, _ = _extent(comparison)
    half_m = float(np.clip(0.1 * (e1 - e0), 15.0, 60.0))  # half the window's side
    hull_m = 0.12 * half_m  # drawn larger than the LAUV's 2.4 m
    legs_north, legs_east, _ = _legs_ne(comparison)
    t_end = max(float(r["t"][-1]) for r in comparison.results.values() if len(r))
    times = np.linspace(0.0, t_end, frames)
    artists: list[tuple[Any, Any, Any, Any]] = []
    for ax, name in zip(np.atleast_1d(axes), names):
        (legs,) = ax.plot(legs_east, legs_north, color="0.45", linestyle="--", linewidth=1.0,
                          animated=True)
        (trail,) = ax.plot([], [], color=COLOURS[name], linewidth=1.2, animated=True)
        (hull,) = ax.fill([0.0], [0.0], facecolor=COLOURS[name], edgecolor="black",
                          linewidth=0.6, animated=True)
        ax.set_xlim(-half_m, half_m)
        ax.set_ylim(-half_m, half_m)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(labels[name], fontsize="small")
        artists.append((comparison.results[name], legs, trail, hull))
    clock = figure.suptitle("", animated=True, fontsize="small")
    canvas.draw()  # the background: everything but the animated artists
    background = canvas.copy_from_bbox(figure.bbox)

    def draw(frame: int) -> None:
        t_now = times[frame]
        canvas.restore_region(background)
        for ax, (result, legs, trail, hull) in zip(np.atleast_1d(axes), artists):
            if not len(result):
                continue
            i = int(np.clip(np.searchsorted(result["t"], t_now, side="right") - 1, 0,
                            len(result) - 1))
            x, y, psi = result["x"][: i + 1], result["y"][: i + 1], result["psi"][i]
            keep = envelope_indices(x, y, max_points=600)
            trail.set_data(y[keep], x[keep])
            east, north = hull_outline(float(x[-1]), float(y[-1]), float(psi), hull_m)
            hull.set_xy(np.column_stack([east, north]))
            ax.set_xlim(float(y[-1]) - half_m, float(y[-1]) + half_m)
            ax.set_ylim(float(x[-1]) - half_m, float(x[-1]) + half_m)
            ax.draw_artist(legs)
            ax.draw_artist(trail)
            ax.draw_artist(hull)
        clock.set_text(f"{comparison.scenario.name}: t = {t_now:.0f} s; each window "
                       f"{2 * half_m:.0f} m wide, north up, follows its vessel (hull enlarged)")
        figure.draw_artist(clock)

    temp = target.with_name(f".{target.name}.partial.gif")
    images: list[Any] = []
    for frame in range(frames):
        draw(frame)
        image = Image.frombuffer("RGBA", canvas.get_width_height(), bytes(canvas.buffer_rgba()),
                                 "raw", "RGBA", 0, 1).convert("RGB")
        # One palette for every frame (the last's has every colour drawn): Pillow then
        # stores only the part of a frame that changed.
        images.append(image)
    palette = images[-1].quantize(colors=GIF_COLOURS, dither=Image.Dither.NONE)
    images = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    try:
        images[0].save(os.fspath(temp), format="GIF", save_all=True, append_images=images[1:],
                       duration=int(1000 / GIF_FPS), loop=0)
        os.replace(temp, target)
    finally:
        if temp.exists():
            temp.unlink()
    return target


FIGURES = {
    "compare-path.png": path_figure,
    "compare-cross-track.png": cross_track_figure,
    "compare-inputs.png": inputs_figure,
}


def write_figures(comparison: Compared, out_dir: str | os.PathLike[str], *, gif: bool = True,
                  dpi: int = 110) -> list[Path]:
    folder = Path(out_dir)
    written = write_drawn(FIGURES, comparison, folder, dpi)
    if gif:
        written.append(write_gif(comparison, folder / "compare.gif"))
    return written
