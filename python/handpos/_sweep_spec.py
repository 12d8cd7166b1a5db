"""The data of a sweep, at the bottom of the sweep layer: the sweep file's schema, the validated
:class:`SweepSpec` (its runs and their values), :class:`SweepResult` and the names the layers
above share. It imports no other sweep module; :mod:`handpos._sweep_run` runs a spec,
:mod:`handpos.sweep_plots` and :mod:`handpos._sweep_output` draw and write a result, and
:mod:`handpos.sweeps` (the public ``sweep``) puts them together. See :mod:`handpos.sweeps` for
the sweep file."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, NoReturn, cast

import numpy as np
import numpy.typing as npt
from pydantic import AfterValidator, AllowInfNan, BaseModel, BeforeValidator, ConfigDict, Field, \
    Strict, ValidationError, model_validator

from handpos import _schema
from handpos.scenario import Scenario, ScenarioError, _configs, _shipped_files

__all__ = ["CONDITION_COLUMN", "CONDITION_KEYS", "METRICS", "CriterionModel", "SweepError",
           "SweepModel", "SweepResult", "SweepSpec", "Target", "condition_columns",
           "load_sweep"]

FloatArray = npt.NDArray[np.float64]
Table = dict[str, np.ndarray]

CONDITION_KEYS = ("trajectory.speed", "current.velocity", "controller.hand_distance")
"""Keys of (13) of Theorem 1 (u_d < Y2 / Y1 with the current): a sweep that varies one draws
where it holds next to where the runs converged."""
CONDITION_COLUMN = "eq13_holds"
"""The column, in a sweep that varies u_d, the current or the hand distance, that says whether
condition (13) of Theorem 1 holds for the run's parameters."""
METRICS: dict[str, str] = {
    "converged": "converged (the verdict)",
    "worst_position_error_m": "worst position error in the window [m]",
    "rms_position_error_m": "RMS position error in the window [m]",
    "worst_heading_error_deg": "worst heading error in the window [deg]",
    "worst_yaw_rate_deg_s": "worst |yaw rate| in the window [deg/s]",
    "settling_time_s": "settling time [s]",
    "max_abs_thrust_n": "peak |thrust| [N]",
    "saturated_time_s": "time at an input limit [s]",
}
"""What the region-of-attraction map can show (``[figures] metric``, ``--metric``): the verdict,
or one of the batch engine's columns, by its column name."""


class SweepError(ScenarioError):
    """A sweep file or dict is unusable, or a value it gives makes a scenario unusable; the
    message names the key (``vary."initial.heading_degs": no such scenario key``)."""


def condition_columns(spec: SweepSpec) -> list[str]:
    """The varied columns that are keys of (13)."""
    return [n for n in spec.varied if n.startswith(CONDITION_KEYS)]


# ------------------------------------------------------------------------------ schema
Number = _schema.Number
Positive = _schema.Positive
Fraction = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=1),
                     BeforeValidator(_schema._real)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _entry(value: Any) -> float | tuple[float, ...]:
    """A value of a varied key: a finite number, or a vector of finite numbers."""
    def number(v: Any) -> float | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        try:
            out = float(v)
        except OverflowError:
            return None
        return out if math.isfinite(out) else None

    scalar = number(value)
    if scalar is not None:
        return scalar
    if isinstance(value, (list, tuple)) and value:
        entries = [number(v) for v in value]
        if all(v is not None for v in entries):
            return tuple(cast(list[float], entries))
    raise ValueError(f"expected a finite number, or a vector of finite numbers, got {value!r}")


Entry = Annotated[Any, AfterValidator(_entry)]


def _length(entries: Sequence[Any]) -> int | None:
    """None if every entry is a number, the length if every one is a vector of that length;
    raises ValueError for a mix."""
    lengths = {None if isinstance(e, float) else len(e) for e in entries}
    if len(lengths) != 1:
        raise ValueError("expected every entry a number, or every one a vector of the same "
                         f"length, got {[list(e) if isinstance(e, tuple) else e for e in entries]}")
    return lengths.pop()


class DiskModel(_Model):
    centre: _schema.Vec2 = Field(description="[x, y]: the disk's centre.")
    radius: Positive = Field(description="> 0: the disk's radius.")


class AxisModel(_Model):
    """How one key varies: exactly one of grid, values (a product), uniform, disk (random).
    grid, values and uniform take numbers, or vectors (for a vector key, every entry set)."""

    grid: Annotated[tuple[Entry, Entry, _schema.Count], Field(strict=True),
                    BeforeValidator(_schema._array)] | None = Field(
        default=None, description="[start, stop, count]: count evenly spaced values, both ends "
        "included (to 12 significant digits); for a vector, start and stop vectors and the "
        "points between them.")
    values: Annotated[tuple[Entry, ...], Field(strict=True, min_length=1),
                      BeforeValidator(_schema._array)] | None = Field(
        default=None, description="The values (numbers, or vectors), as given.")
    uniform: Annotated[tuple[Entry, Entry], Field(strict=True),
                       BeforeValidator(_schema._array)] | None = Field(
        default=None, description="[lo, hi], lo < hi: samples uniform draws (vectors: each "
        "entry uniform in its [lo, hi]).")
    disk: DiskModel | None = Field(default=None, description="For a 2-vector: samples draws "
                                   "uniform over the disk's area.")

    @model_validator(mode="after")
    def _one(self) -> AxisModel:
        given = [k for k in ("grid", "values", "uniform", "disk") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of grid, values, uniform, disk"
                             + (f" (got {', '.join(given)})" if given else ""))
        if self.grid is not None:
            _length(self.grid[:2])
        if self.values is not None:
            _length(self.values)
        if self.uniform is not None:
            _length(self.uniform)
            lo, hi = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in self.uniform)
            if not np.all(lo < hi):
                raise ValueError(f"uniform: expected [lo, hi] with lo < hi, got "
                                 f"[{_show(self.uniform[0])}, {_show(self.uniform[1])}]")
        return self

    @property
    def random(self) -> bool:
        return self.uniform is not None or self.disk is not None

    @property
    def length(self) -> int | None:
        """The entries of a vector axis (2 for a disk), None for a number."""
        if self.disk is not None:
            return 2
        if self.grid is not None:
            return _length(self.grid[:2])
        return _length(self.values or self.uniform or ())

    def points(self) -> list[Any]:
        """A product axis's values (floats, or tuples of floats for a vector)."""
        if self.grid is not None:
            start, stop, count = self.grid
            # 12 significant digits: 1.0, not linspace's 0.9999999999999999 (the values a user
            # would type, and read back in runs.csv)
            line = np.linspace(np.asarray(start, dtype=np.float64),
                               np.asarray(stop, dtype=np.float64), count)
            if line.ndim == 1:
                return [float(f"{v:.12g}") for v in line]
            return [tuple(float(f"{v:.12g}") for v in row) for row in line]
        return list(self.values or ())

    def extremes(self) -> list[Any]:
        """Values to check against the scenario before anything runs: every point of a product
        axis, the ends of a random one (a disk's four extreme points)."""
        if self.uniform is not None:
            return list(self.uniform)
        if self.disk is not None:
            (cx, cy), r = self.disk.centre, self.disk.radius
            return [(cx - r, cy), (cx + r, cy), (cx, cy - r), (cx, cy + r)]
        return self.points()


def _show(value: Any) -> str:
    return repr(list(value)) if isinstance(value, tuple) else repr(value)


class CriterionModel(_Model):
    """``[criterion]``: the convergence criterion the runs are judged by (the batch engine's,
    a single run's summary.json's by default)."""

    window_fraction: Fraction = Field(default=0.1, description="The last part of the run that "
                                      "is judged, as a fraction of its length, in (0, 1].")
    position_tolerance_m: Positive = Field(default=0.1, description="Largest position error "
                                           "in the window (m): |h - p_d| in tracking, |cross| "
                                           "in path following.")
    heading_tolerance_deg: Positive = Field(default=1.0, description="Largest |psi - psi_ss| "
                                            "in the window (deg).")
    yaw_rate_tolerance_deg_s: Positive = Field(default=0.5, description="Largest |r| in the "
                                               "window (deg/s).")

    def tolerances(self) -> dict[str, float]:
        """``run_batch``'s keywords (radians)."""
        return {"window_fraction": self.window_fraction,
                "position_tolerance_m": self.position_tolerance_m,
                "heading_tolerance_rad": math.radians(self.heading_tolerance_deg),
                "yaw_rate_tolerance_rad_s": math.radians(self.yaw_rate_tolerance_deg_s)}


class FiguresModel(_Model):
    """``[figures]``: what the maps show."""

    metric: Literal[tuple(METRICS)] = Field(  # type: ignore[valid-type]
        default="converged", description="What the region-of-attraction map shows: "
        "converged (the verdict), or a column: " + ", ".join(list(METRICS)[1:]) + ".")


class SweepModel(_Model):
    """A sweep file."""

    base: _schema.Text = Field(description="A shipped scenario's name, or a scenario file (relative "
                               "to the sweep file).")
    description: _schema.Text = Field(default="", description="One line on what the sweep is.")
    seed: _schema.Seed = Field(default=0, description="Seed of the random draws and of the runs' "
                               "noise.")
    samples: _schema.Count = Field(default=1, description="Runs per point of the product, each "
                                   "drawing the random keys afresh.")
    duration_s: Positive | None = Field(default=None, description="Overrides [simulation] "
                                        "duration.")
    criterion: CriterionModel = Field(default_factory=CriterionModel,
                                      description="The convergence criterion.")
    figures: FiguresModel = Field(default_factory=FiguresModel, description="What the maps "
                                  "show.")
    vary: dict[str, AxisModel] = Field(default_factory=dict, description="Dotted scenario key "
                                       "(with [i] for a vector's entry) -> how it varies.")
    set: dict[str, Any] = Field(default_factory=dict, description="Dotted scenario key "
                                "(table.key) -> the value every run has, set on the base before "
                                "the varied keys (e.g. \"controller.mode\" = \"path_following\"): "
                                "one base scenario for the sweeps that differ in a fixed key.")


def _where(loc: Sequence[object]) -> str:
    out = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif i == 1 and loc[0] == "vary":
            out += f'."{part}"'
        else:
            out += ("." if out else "") + str(part)
    return out


def _sweep_error(err: ValidationError, source: str) -> SweepError:
    first = err.errors()[0]
    loc = list(first["loc"])
    where = _where(loc)
    message = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        message = "unknown key"
        if len(loc) == 1:
            message += _schema.suggest(str(loc[0]), list(SweepModel.model_fields))
        elif len(loc) == 2 and loc[0] in ("criterion", "figures"):
            model = CriterionModel if loc[0] == "criterion" else FiguresModel
            message += _schema.suggest(str(loc[1]), list(model.model_fields))
    elif first["type"] == "missing":
        message = "missing required key"
    key: str | None
    if len(loc) > 1 and loc[0] in ("vary", "criterion", "figures"):
        key = str(loc[1]) if loc[0] == "vary" else f"{loc[0]}.{loc[1]}"
    else:
        key = str(loc[0]) if loc else None
    return SweepError(f"{source}: {where}: {message}" if where else f"{source}: {message}",
                      source=source, key=key)


# ------------------------------------------------------------------------------ keys
_KEY = re.compile(r"(?P<table>[A-Za-z_][A-Za-z0-9_]*)\.(?P<key>[A-Za-z_][A-Za-z0-9_]*)"
                  r"(?P<index>(?:\[\d+\])*)")
_FIXED_KEYS = {
    "simulation.duration": "the sweep's duration_s sets it for every run",
    "simulation.record_every": "a sweep records nothing",
}
_ALL_KEYS = [f"{t}.{k}" for t, keys in _schema.TABLE_KEYS.items() for k in keys]


@dataclass(frozen=True)
class Target:
    """Where a varied value goes: ``table.key[i][j]``."""

    table: str
    key: str
    index: tuple[int, ...]

    @property
    def name(self) -> str:
        return f"{self.table}.{self.key}" + "".join(f"[{i}]" for i in self.index)

    def with_index(self, i: int) -> Target:
        return Target(self.table, self.key, (*self.index, i))


def _get(base: Mapping[str, Any], target: Target) -> Any:
    value = base.get(target.table, {}).get(target.key)
    for i in target.index:
        value = value[i]
    return value


def _parse_key(name: str, base: Mapping[str, Any], axis: AxisModel, source: str) -> Target:
    def fail(problem: str) -> NoReturn:
        raise SweepError(f'{source}: vary."{name}": {problem}', source=source, key=name)

    match = _KEY.fullmatch(name)
    if match is None:
        fail('not a dotted scenario key (e.g. "initial.heading_deg" or '
             '"initial.hand_position[1]")')
    table, key = match["table"], match["key"]
    if table not in _schema.TABLE_KEYS or key not in _schema.TABLE_KEYS[table]:
        fail("no such scenario key" + _schema.suggest(f"{table}.{key}", _ALL_KEYS))
    if f"{table}.{key}" in _FIXED_KEYS:
        fail(f"cannot be varied ({_FIXED_KEYS[f'{table}.{key}']})")
    index = tuple(int(i) for i in re.findall(r"\[(\d+)\]", match["index"]))
    value: Any = base.get(table, {}).get(key)
    for depth, i in enumerate(index):
        here = f"{table}.{key}" + "".join(f"[{j}]" for j in index[:depth])
        if value is None:
            fail(f"the base scenario has no {here} to index")
        if not isinstance(value, list):
            fail(f"{here} is not a vector (drop the index)")
        if i >= len(value):
            fail(f"index {i} out of range: {here} has {len(value)} entries")
        value = value[i]
    length = axis.length
    if axis.disk is not None:
        if not (isinstance(value, list) and len(value) == 2):
            fail("disk needs a key with 2 entries (e.g. initial.hand_position)")
    elif length is not None:
        if value is None:
            fail(f"the base scenario has no {name} to set {length} entries of")
        if not isinstance(value, list):
            fail(f"is a number, not a vector: give numbers, not vectors of {length}")
        if len(value) != length or any(isinstance(v, list) for v in value):
            fail(f"has {len(value)} entries, the values {length}"
                 if not any(isinstance(v, list) for v in value) else
                 f"is a matrix: vary one row, e.g. \"{name}[0]\"")
    elif isinstance(value, list):
        fail(f"is a vector of {len(value)} entries: give vectors of {len(value)} "
             f"(values = [[...], [...]]), or vary one entry, e.g. \"{name}[0]\"")
    return Target(table, key, index)


def _set(data: dict[str, Any], target: Target, value: Any) -> None:
    """Set ``value`` at ``target`` in ``data`` (a scenario dict), copying what it changes."""
    table = dict(data.get(target.table) or {})
    data[target.table] = table
    if not target.index:
        table[target.key] = value
        return
    node = list(table[target.key])
    table[target.key] = node
    for i in target.index[:-1]:
        node[i] = list(node[i])
        node = node[i]
    node[target.index[-1]] = value


def _kind_model(table: str, data: Mapping[str, Any]) -> type[BaseModel]:
    kinds = _schema.TABLES[table]
    if "" in kinds:
        return kinds[""]
    kind = data.get("kind", "constant" if table == "current" else None)
    model = kinds.get(kind) if isinstance(kind, str) else None
    if model is None:
        raise KeyError(kind)
    return model


SEEDS = ("noise.seed", "current.seed")
"""The seed columns a sweep sets per run where the base has noise or a drifting current."""


class Builder:
    """Scenarios of a base dict with some keys set: the base is validated once, then only the
    tables a run changes (a full validation, for its message, only when one is refused)."""

    def __init__(self, base: Mapping[str, Any], source: str) -> None:
        self.base = dict(base)
        self.source = source
        self.model = Scenario.from_dict(self.base, source)  # raises a ScenarioError
        self._model = _schema.ScenarioModel.model_validate(self.base)

    def scenario(self, assign: Mapping[str, tuple[Target, Any]], label: str) -> Scenario:
        data = dict(self.base)
        for target, value in assign.values():
            _set(data, target, value)
        tables = {t.table for t, _ in assign.values()}
        try:
            update = {t: _kind_model(t, data[t]).model_validate(data[t]) for t in tables}
            model = self._model.model_copy(update=update)
            return Scenario(**_configs(model), source=self.source)
        except (ValidationError, KeyError):
            try:
                Scenario.from_dict(data, source=self.source)
            except ScenarioError as err:
                names = ", ".join(f"{t.name} = {v!r}" for n, (t, v) in assign.items()
                                  if n not in SEEDS)
                raise SweepError(f"{label} ({names}): {err}", source=self.source,
                                 table=err.table, key=err.key) from None
            raise  # pragma: no cover - the table models and the full model agree


# ------------------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its base scenario (as a dict) and, for every run, the values set."""

    model: SweepModel
    source: str
    base: dict[str, Any]
    targets: dict[str, Target]
    """Column name -> where its value goes (a vector key gives a column per entry, ``[0]``,
    ``[1]`` ...)."""
    varied: tuple[str, ...]
    """The columns of the varied values, in the file's order."""
    seeded: tuple[str, ...]
    """The per-run seed columns (``noise.seed``, ``current.seed``), where the base needs them."""
    shape: tuple[int, ...]
    duration_s: float
    dt_s: float
    base_scenario: Scenario = field(compare=False)
    axes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Varied key (as the file names it) -> its columns: itself for a number, ``key[i]`` for
    each entry of a vector."""

    @property
    def runs(self) -> int:
        return math.prod(self.shape) * self.model.samples

    @property
    def steps(self) -> int:
        """Steps of one run."""
        return max(1, round(self.duration_s / self.dt_s))

    @property
    def criterion(self) -> CriterionModel:
        return self.model.criterion

    def axis_of(self, column: str) -> str:
        """The varied key a column belongs to."""
        return next(name for name, columns in self.axes.items() if column in columns)

    def with_options(self, criterion: Mapping[str, float] | None = None,
                     metric: str | None = None) -> SweepSpec:
        """The spec with some of the criterion's keys and the maps' metric replaced (the
        command line's options over the file's), validated as the file's."""
        if not criterion and metric is None:
            return self
        data = self.model.model_dump()
        data["criterion"] = {**data["criterion"], **(criterion or {})}
        if metric is not None:
            data["figures"] = {**data["figures"], "metric": metric}
        try:
            model = SweepModel.model_validate(data)
        except ValidationError as err:
            raise _sweep_error(err, self.source) from None
        return dataclasses.replace(self, model=model)

    @property
    def digest(self) -> str:
        """Hash of everything a run's row depends on: the sweep (its runs, their values, the
        convergence criterion; not what the figures show), the base scenario and the handpos
        version (what resuming refuses to mix)."""
        from handpos._handpos import __version__

        sweep = self.model.model_dump(mode="json", exclude={"figures", "description"})
        text = json.dumps({"sweep": sweep, "base": self.base, "version": __version__},
                          sort_keys=True)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def values(self, runs: Sequence[int] | None = None) -> Table:
        """The varied values and per-run seeds of ``runs`` (default: all), by column."""
        chosen = np.arange(self.runs) if runs is None else np.asarray(runs, dtype=np.int64)
        out: Table = {}
        model, samples = self.model, self.model.samples
        product = [(n, a) for n, a in model.vary.items() if not a.random]
        if product:
            points = np.unravel_index(chosen // samples, self.shape)
            for (name, axis), index in zip(product, points):
                table = np.asarray(axis.points(), dtype=np.float64)
                if table.ndim == 1:
                    out[name] = table[index]
                else:
                    for i, column in enumerate(self.axes[name]):
                        out[column] = table[index, i]
        random = [(n, a) for n, a in model.vary.items() if a.random]
        if random:
            draws = {n: np.empty(len(chosen)) for n in self.varied if n not in out}
            for row, run in enumerate(chosen):
                rng = np.random.Generator(np.random.PCG64(
                    np.random.SeedSequence([model.seed, int(run), 0])))
                for name, axis in random:
                    if axis.uniform is not None:
                        lo, hi = axis.uniform
                        if isinstance(lo, float):
                            draws[name][row] = rng.uniform(lo, hi)
                        else:
                            for column, value in zip(self.axes[name], np.atleast_1d(rng.uniform(lo, hi))):
                                draws[column][row] = value
                    else:
                        disk = cast(DiskModel, axis.disk)
                        u, v = rng.random(2)
                        radius, angle = disk.radius * math.sqrt(u), 2.0 * math.pi * v
                        draws[f"{name}[0]"][row] = disk.centre[0] + radius * math.cos(angle)
                        draws[f"{name}[1]"][row] = disk.centre[1] + radius * math.sin(angle)
            out.update(draws)
        out = {n: out[n] for n in self.varied}
        if self.seeded:
            seeds = np.array([np.random.SeedSequence([model.seed, int(run), 1]).generate_state(
                2, np.uint64) for run in chosen], dtype=np.uint64).reshape(len(chosen), 2)
            for column in self.seeded:
                out[column] = seeds[:, 0 if column == "noise.seed" else 1]
        return out

    def assignments(self, values: Mapping[str, np.ndarray], row: int
                    ) -> dict[str, tuple[Target, Any]]:
        out: dict[str, tuple[Target, Any]] = {}
        for name in (*self.varied, *self.seeded):
            value = values[name][row]
            out[name] = (self.targets[name], int(value) if name in self.seeded else float(value))
        return out

    def scenario(self, run: int) -> Scenario:
        """The scenario of one run (its duration the sweep's), to run it alone and look at it."""
        if not 0 <= run < self.runs:
            raise IndexError(f"run {run} out of range: the sweep has {self.runs} runs")
        builder = Builder(self.base, self.source)
        values = self.values([run])
        return builder.scenario(self.assignments(values, 0), f"run {run}")


def _read_sweep(path: Path) -> dict[str, Any]:
    source = os.fspath(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise SweepError(f"{source}: cannot read: {err.strerror or err}", source=source) from err
    except UnicodeDecodeError as err:
        raise SweepError(f"{source}: not UTF-8 text: {err}", source=source) from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{source}: invalid TOML: {err}", source=source) from err


def _base_scenario(name: str, folder: Path | None, source: str) -> Scenario:
    candidate = (folder / name) if folder is not None else Path(name)
    if candidate.exists() or name.endswith(".toml") or os.sep in name:
        return Scenario.from_toml(candidate)
    if name in _shipped_files():
        return Scenario.shipped(name)
    raise SweepError(f"{source}: base: {name!r} is neither a scenario file (relative to the "
                     f"sweep file) nor a shipped scenario (shipped: "
                     f"{', '.join(_shipped_files())})", source=source, key="base")


def _with_fixed_keys(base: Scenario, fixed: Mapping[str, Any], source: str) -> Scenario:
    """``base`` with the sweep's ``set`` keys (``table.key = value``) set, validated as a
    scenario; a bad key or value is a SweepError naming it."""
    data = base.to_dict()
    for name, value in fixed.items():
        table, dot, key = name.partition(".")
        if not dot or not table or not key or "." in key or "[" in name:
            raise SweepError(f'{source}: set."{name}": a key is table.key (a whole key, no [i])',
                             source=source, key=name)
        if name in _FIXED_KEYS:
            raise SweepError(f'{source}: set."{name}": {_FIXED_KEYS[name]}', source=source,
                             key=name)
        entry = data.setdefault(table, {})
        if not isinstance(entry, dict):
            raise SweepError(f'{source}: set."{name}": [{table}] is not a table', source=source,
                             key=name)
        entry[key] = value
    try:
        return Scenario.from_dict(data, base.source)
    except ScenarioError as err:
        raise SweepError(f"{source}: set: {err}", source=source,
                         key=next(iter(fixed), None)) from None


def load_sweep(path_or_dict: str | os.PathLike[str] | Mapping[str, Any],
               source: str | None = None) -> SweepSpec:
    """Read and validate a sweep file (or a dict shaped like one; a relative ``base`` path is
    then relative to the working folder). Raises :class:`SweepError` naming the key."""
    if isinstance(path_or_dict, Mapping):
        data: Mapping[str, Any] = path_or_dict
        folder = None
        source = source or "<dict>"
    else:
        path = Path(path_or_dict)
        source = source or os.fspath(path_or_dict)
        data = _read_sweep(path)
        folder = path.parent
    try:
        model = SweepModel.model_validate(data)
    except ValidationError as err:
        raise _sweep_error(err, source) from None
    base_scenario = _base_scenario(model.base, folder, source)
    if model.set:
        base_scenario = _with_fixed_keys(base_scenario, model.set, source)
    if model.duration_s is not None:  # every run's scenario says the duration it runs for
        data = base_scenario.to_dict()
        data["simulation"]["duration"] = model.duration_s
        try:
            base_scenario = Scenario.from_dict(data, base_scenario.source)
        except ScenarioError as err:
            raise SweepError(f"{source}: duration_s = {model.duration_s!r}: {err}", source=source,
                             key="duration_s") from None
    base = base_scenario.to_dict()
    targets: dict[str, Target] = {}
    axes: dict[str, tuple[str, ...]] = {}
    touched: dict[tuple[str, str], list[tuple[int, ...]]] = {}
    shape: list[int] = []
    builder = Builder(base, base_scenario.source)
    for name, axis in model.vary.items():
        if name in SEEDS:
            # A seed is an integer up to 2**64 - 1, which a sweep's float columns cannot hold,
            # and the runs already get their own: the sweep's seed is what to change.
            raise SweepError(f'{source}: vary."{name}": the seeds of the runs\' noise and current '
                             "come from the sweep's seed and the run's index: vary the sweep's "
                             "`seed` instead", source=source, key=name)
        target = _parse_key(name, base, axis, source)
        for other in touched.get((target.table, target.key), []):
            shorter = min(len(other), len(target.index))
            if other[:shorter] == target.index[:shorter]:
                raise SweepError(f'{source}: vary."{name}": overlaps another varied key',
                                 source=source, key=name)
        touched.setdefault((target.table, target.key), []).append(target.index)
        length = axis.length
        if length is None:
            targets[name] = target
            axes[name] = (name,)
        else:  # a vector: one plain float column per entry
            axes[name] = tuple(f"{name}[{i}]" for i in range(length))
            for i, column in enumerate(axes[name]):
                targets[column] = target.with_index(i)
        if not axis.random:
            shape.append(len(axis.points()))
        for value in axis.extremes():  # a bad value is refused by its key before anything runs
            if length is None:
                assign = {name: (target, value)}
            else:
                assign = {c: (targets[c], value[i]) for i, c in enumerate(axes[name])}
            try:
                builder.scenario(assign, "")
            except SweepError as err:
                message = str(err).split(": ", 1)[1] if ": " in str(err) else str(err)
                raise SweepError(f'{source}: vary."{name}" = {_show(value)}: {message}',
                                 source=source, key=name) from None
    varied = tuple(c for columns in axes.values() for c in columns)
    seeded: list[str] = []
    noise_varied = any(t.table == "noise" for t in targets.values())
    if (base_scenario.noise.active or noise_varied) and "noise.seed" not in targets:
        seeded.append("noise.seed")
        targets["noise.seed"] = Target("noise", "seed", ())
    if base.get("current", {}).get("kind") == "gauss_markov" and "current.seed" not in targets:
        seeded.append("current.seed")
        targets["current.seed"] = Target("current", "seed", ())
    return SweepSpec(model=model, source=source, base=base, targets=targets, varied=varied,
                     seeded=tuple(seeded), shape=tuple(shape),
                     duration_s=base_scenario.simulation.duration_s,
                     dt_s=base_scenario.simulation.dt_s, base_scenario=base_scenario, axes=axes)


# ------------------------------------------------------------------------------ the result
@dataclass
class SweepResult:
    """What a sweep gives: ``table`` (column -> numpy array, one row per run in run order),
    ``summary`` (what summary.json holds) and where it was written."""

    table: Table
    summary: dict[str, Any]
    spec: SweepSpec
    out: Path | None = None
    written: list[Path] = field(default_factory=list)
    elapsed_s: float = 0.0
    """Wall time of the call (s); with the rate, printed by ``handpos sweep`` and kept out of
    summary.json, which is the same for the same sweep."""
    resumed: int = 0
    """Runs finished by an earlier, interrupted call, read back from the resume store."""

    def __len__(self) -> int:
        return len(self.table.get("run", ()))

    @property
    def complete(self) -> bool:
        return len(self) == self.spec.runs

    def scenario(self, run: int) -> Scenario:
        """The scenario of one run, to run it alone (``.run()``) and look at its trajectory."""
        return self.spec.scenario(run)

    def to_pandas(self) -> Any:
        import pandas as pd  # type: ignore[import-untyped]

        return pd.DataFrame(self.table)
