"""The package's modules import in layers: data types and running below, drawing and output
above them, the CLI on top, with no import circle anywhere in the package. The graph is read from the source with ``ast``: every import, at module level, under
``if TYPE_CHECKING`` or inside a function (a lazy import that closes a circle hides it, it
does not remove it)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "handpos"

# The modules whose circles issue 17 untangled: the run's, the comparison's, the sweep's.
UNTANGLED = ("handpos.plots", "handpos.result", "handpos.scenario", "handpos.comparison",
             "handpos._compare_plots", "handpos.sweeps", "handpos._sweep_spec",
             "handpos._sweep_run", "handpos._sweep_output", "handpos.sweep_plots")


def _modules(package: Path) -> dict[str, Path]:
    modules = {}
    for path in sorted(package.glob("*.py")):
        name = "handpos" if path.stem == "__init__" else f"handpos.{path.stem}"
        modules[name] = path
    for stub in sorted(package.glob("*.pyi")):  # the native module: its stub stands for it
        modules.setdefault(f"handpos.{stub.stem}", stub)
    return modules


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its source."""
    modules = _modules(package)
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from .x import y, from . import x
                    base = ".".join(["handpos", *([base] if base else [])])
                # `from handpos import plots` imports the module handpos.plots; `from
                # handpos import Result`, the package's __init__.
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.append(sub if sub in modules else base)
            for target in targets:
                if target in modules and target != name:
                    graph[name].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every elementary cycle of ``graph``, each once, starting at its smallest module."""
    found: list[list[str]] = []

    def walk(start: str, node: str, path: list[str]) -> None:
        for following in sorted(graph[node]):
            if following == start:
                found.append(list(path))
            elif following > start and following not in path:
                walk(start, following, [*path, following])

    for start in sorted(graph):
        walk(start, start, [start])
    return found


def test_the_graph_sees_every_kind_of_import(tmp_path: Path) -> None:
    """The reader itself: a module-level, a TYPE_CHECKING and a function-level import each
    make an edge, and a circle made only of lazy imports is a circle."""
    folder = tmp_path / "handpos"
    folder.mkdir()
    (folder / "__init__.py").write_text("")
    (folder / "a.py").write_text("from handpos.b import x\n")
    (folder / "b.py").write_text("from typing import TYPE_CHECKING\n"
                                 "if TYPE_CHECKING:\n    from handpos import c\n")
    (folder / "c.py").write_text("def f():\n    from handpos import a\n    from . import d\n")
    (folder / "d.py").write_text("import os\n")
    graph = import_graph(folder)
    assert graph["handpos.a"] == {"handpos.b"}
    assert graph["handpos.b"] == {"handpos.c"}
    assert graph["handpos.c"] == {"handpos.a", "handpos.d"}
    assert cycles(graph) == [["handpos.a", "handpos.b", "handpos.c"]]


def test_no_import_circle_in_the_package() -> None:
    graph = import_graph()
    assert set(UNTANGLED) <= set(graph), sorted(graph)
    every = cycles(graph)
    listing = "\n".join(" -> ".join([*c, c[0]]) for c in every)
    assert not every, f"import circles:\n{listing}"


def test_the_layers_point_down() -> None:
    """Data and running below, then the Result and the scenario, drawing and output above,
    the CLI on top: no module imports one of a higher layer."""
    layers = [
        {"handpos._atomic", "handpos._format", "handpos._schema", "handpos._running",
         "handpos.plots"},
        {"handpos.result"},
        {"handpos.scenario", "handpos._sweep_spec"},
        {"handpos._compare_plots", "handpos._sweep_run", "handpos.sweep_plots",
         "handpos._tune_plots"},
        {"handpos.comparison", "handpos._sweep_output"},
        {"handpos.sweeps"},
        {"handpos.tuning"},
        {"handpos.cli"},
    ]
    level = {module: i for i, layer in enumerate(layers) for module in layer}
    graph = import_graph()
    upward = [f"{m} -> {t}" for m in level for t in sorted(graph[m])
              if t in level and level[t] > level[m]]
    assert not upward, "imports that point up: " + ", ".join(upward)
