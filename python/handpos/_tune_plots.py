"""The figures of ``handpos tune`` (:func:`handpos.tuning.write_report`), drawn with matplotlib's
Agg canvas as :mod:`handpos.plots` does:

- ``poles.png``: each axis's closed-loop poles (the roots of condition (15)'s polynomial) with
  the gains before and after, on a logarithmic axis of ``-Re s`` (they span three decades);
- ``settling.png``: the verification sweep's settling times before and after, as the share of
  starts settled by each time (runs that never converge stay below 1).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from handpos.plots import _new_figure, write_drawn

# A handpos.tuning.TuneResult: this module sits below handpos.tuning (which draws with it),
# so it takes the result by what it has, not by its class.
TuneResult = Any

__all__ = ["draw", "poles_figure", "settling_figure"]

_BEFORE = "#7f7f7f"
_AFTER = "#1f77b4"


def poles_figure(result: TuneResult) -> Figure:
    figure = _new_figure(10.0, 4.5)
    axes = figure.subplots(1, 2, sharey=True)
    for ax, axis in zip(axes, ("along", "cross")):
        design = result.designs[axis]
        sets = [("after", design.poles, _AFTER, "o")]
        before = result.poles_before(axis)
        if before is not None:
            sets.insert(0, ("before", before, _BEFORE, "x"))
        for label, roots, colour, marker in sets:
            re = np.array([-r.real for r in roots])
            im = np.array([r.imag for r in roots])
            ax.scatter(re, im, c=colour, marker=marker, s=60, label=f"{label}", zorder=3)
        ax.axvline(design.bounds_1_s[design.binding], color="#d62728", ls="--", lw=1,
                   label=f"fast pole bound ({design.binding})")
        ax.set_xscale("log")
        ax.set_xlabel("-Re s [1/s] (log)")
        ax.set_title(f"{axis}-track axis\nw = {design.omega_rad_s:.3g} rad/s, "
                     f"zeta = {design.zeta:g}, a = {design.a_1_s:.3g} 1/s", fontsize="medium")
        ax.grid(True, which="both", alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    axes[0].set_ylabel("Im s [rad/s]")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    figure.suptitle(f"{result.original.name}: closed-loop poles of s^3 + kv s^2 + kp s + kI")
    return figure


def settling_figure(result: TuneResult) -> Figure:
    figure = _new_figure(8.0, 4.5)
    ax = figure.add_subplot()
    for label, times, colour in (("before", result.settling_before, _BEFORE),
                                 ("after", result.settling_after, _AFTER)):
        if not len(times):
            continue
        settled = np.sort(times[np.isfinite(times)])
        share = np.arange(1, len(settled) + 1) / len(times)
        ax.step(np.concatenate([[0.0], settled]), np.concatenate([[0.0], share]), where="post",
                color=colour, label=f"{label}: {len(settled)} of {len(times)} converged")
    ax.set_xlabel("settling time [s]")
    ax.set_ylabel("share of starts settled")
    ax.set_ylim(0.0, 1.02)
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    ax.set_title(f"{result.original.name}: verification sweep, settling time before and after")
    return figure


def draw(result: TuneResult, out: Path) -> list[Path]:
    figures = {"poles.png": poles_figure}
    if len(result.settling_after):
        figures["settling.png"] = settling_figure
    return write_drawn(figures, result, out)
