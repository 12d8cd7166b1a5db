"""handpos: hand-position feedback linearization for under-actuated marine vehicles.

Implements Paliotta, Lefeber, Pettersen, "Trajectory tracking of under-actuated marine
vehicles", IEEE CDC 2016: the hand position h = p + l (cos psi, sin psi) is feedback-linearized
(eq. 9) into a double integrator, which a PID outer loop (eq. 12, or eq. 34 for path following)
steers along a straight line while its integral states estimate the ocean current.

The numerics live in the compiled module ``handpos._handpos``; this package adds scenario files
(:class:`Scenario`), results and figures (:class:`Result`), Monte-Carlo sweeps (:func:`sweep`)
and the ``handpos`` command.
"""

from handpos._handpos import (
    RUN_KEYS,
    ConfigError,
    Controller,
    IlosController,
    DivergenceError,
    HandposError,
    Line,
    Mission,
    ModelError,
    Simulator,
    SimulatorBusyError,
    Vessel,
    World,
    __version__,
    check_conditions,
    judge_convergence,
    pivot_state_from_point,
    point_state_from_pivot,
)

from handpos.result import Result
from typing import TYPE_CHECKING, Any

from handpos.scenario import Scenario, ScenarioError
from handpos.comparison import Comparison, compare

if TYPE_CHECKING:
    from handpos.sweeps import SweepError, SweepResult, sweep
    from handpos.tuning import TuneError, TuneResult, tune

_SWEEPS = ("SweepError", "SweepResult", "sweep")
_TUNING = ("TuneError", "TuneResult", "tune")


def __getattr__(name: str) -> Any:
    """``sweep``, ``SweepResult`` and ``SweepError`` come from :mod:`handpos.sweeps` when first
    asked for: its pydantic models cost ~20 ms to build, which ``handpos run`` need not pay;
    ``tune``, ``TuneResult`` and ``TuneError`` from :mod:`handpos.tuning`, which imports it."""
    if name in _SWEEPS:
        from handpos import sweeps

        value = getattr(sweeps, name)
        globals()[name] = value
        return value
    if name in _TUNING:  # handpos tune's module, which imports the sweeps'
        from handpos import tuning

        value = getattr(tuning, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'handpos' has no attribute {name!r}")

__all__ = [
    "RUN_KEYS",
    "ConfigError",
    "Controller",
    "IlosController",
    "DivergenceError",
    "HandposError",
    "Line",
    "Mission",
    "ModelError",
    "Result",
    "Scenario",
    "ScenarioError",
    "Simulator",
    "SimulatorBusyError",
    "SweepError",
    "SweepResult",
    "TuneError",
    "TuneResult",
    "Vessel",
    "World",
    "__version__",
    "check_conditions",
    "compare",
    "Comparison",
    "judge_convergence",
    "pivot_state_from_point",
    "point_state_from_pivot",
    "sweep",
    "tune",
]
