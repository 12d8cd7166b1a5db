"""The Python package's import graph, read from the source (ast): every import counts, at the
top of a module, inside a function or under ``TYPE_CHECKING``, since each is an arrow from one
layer to another. Run as a script it prints the package's import cycles:

    python tests/python/test_import_cycles.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "handpos"
SWEEP_MODULES = {"sweeps", "_sweep_spec", "_sweep_run", "_sweep_output", "sweep_plots"}
"""The sweep layer: data (_sweep_spec), running (_sweep_run), drawing and output (sweep_plots,
_sweep_output), the public sweep() (sweeps); the command line above them all."""


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Module (``__init__`` for the package itself) -> the package's modules it imports. The
    compiled ``_handpos`` is a module too (its stub, ``_handpos.pyi``), a leaf."""
    files = {p.stem: p for p in sorted(package.glob("*.pyi"))}
    files.update({p.stem: p for p in package.glob("*.py")})
    modules = set(files)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module in modules:
        tree = ast.parse(files[module].read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                if node.module == "handpos":  # from handpos import sweeps: the submodule
                    targets = [f"handpos.{a.name}" if a.name in modules else "handpos"
                               for a in node.names]
                else:
                    targets = [node.module]
            for name in targets:
                parts = name.split(".")
                if parts[0] != "handpos":
                    continue
                target = parts[1] if len(parts) > 1 else "__init__"
                if target in modules and target != module:
                    graph[module].add(target)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_cycle_finder_finds_a_planted_cycle(tmp_path: Path) -> None:
    # an independent check of the finder: a package with a known circle and a known chain
    (tmp_path / "a.py").write_text("from handpos import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from handpos.c import x\n")
    (tmp_path / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                   "    import handpos.a\n")
    (tmp_path / "d.py").write_text("import handpos.a\nimport numpy\nfrom handpos import _n\n")
    (tmp_path / "_n.pyi").write_text("import numpy\n")
    graph = import_graph(tmp_path)
    assert graph == {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "_n"}, "_n": set()}
    assert import_cycles(graph) == [["a", "b", "c"]]


def test_no_sweep_module_is_in_an_import_cycle() -> None:
    graph = import_graph()
    assert SWEEP_MODULES <= set(graph)
    cycles = import_cycles(graph)
    tangled = [c for c in cycles if SWEEP_MODULES & set(c)]
    assert tangled == [], f"import cycles through the sweep layer: {tangled}"
    # and the layers point down: data <- running <- output <- sweep() <- cli
    assert graph["_sweep_spec"] & SWEEP_MODULES == set()
    assert graph["_sweep_run"] & SWEEP_MODULES == {"_sweep_spec"}
    assert graph["sweep_plots"] & SWEEP_MODULES == {"_sweep_spec"}
    assert "sweeps" not in graph["_sweep_output"] | graph["sweep_plots"] | graph["_sweep_run"]


if __name__ == "__main__":
    found = import_cycles(import_graph())
    for cycle in found:
        print(" <-> ".join(cycle))
    print(f"{len(found)} import cycle(s) in {PACKAGE}")
    sys.exit(0)
