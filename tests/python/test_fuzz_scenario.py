"""A bounded run of the scenario-parser fuzzer (fuzz/fuzz_scenario.py) without atheris: its
check over inputs made by its TOML-aware mutator from valid scenarios. Longer runs: see the
docstring of fuzz/fuzz_scenario.py."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from types import ModuleType

import pytest

FUZZ_SCRIPT = Path(__file__).resolve().parents[2] / "fuzz" / "fuzz_scenario.py"
INPUTS = int(os.environ.get("HANDPOS_FUZZ_INPUTS", "3000"))


@pytest.fixture(scope="module")
def fuzz() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fuzz_scenario", FUZZ_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_inputs_load_or_raise_scenario_error(fuzz: ModuleType) -> None:
    inputs = fuzz.generated_inputs(INPUTS)
    assert len(set(inputs)) > 0.5 * INPUTS  # the mutator is not stuck
    loaded = sum(fuzz.check_one(data) for data in inputs)
    # Both outcomes must be well represented, or the mutator tests only one side.
    assert 0.1 * INPUTS < loaded < 0.9 * INPUTS, f"{loaded} of {INPUTS} loaded"


def test_the_check_rejects_what_it_should(fuzz: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    """The fuzz body is not a test that cannot fail: a ScenarioError without its source, and
    an exception of another type, are findings."""
    from handpos import scenario

    assert fuzz.check_one(fuzz.seeds()[0].encode()) is True
    assert fuzz.check_one(b"name = ") is False

    def unnamed(text: str, source: str = "") -> object:
        raise scenario.ScenarioError("no source")

    monkeypatch.setattr(scenario.Scenario, "from_toml_str", staticmethod(unnamed))
    with pytest.raises(AssertionError, match="without its source"):
        fuzz.check_one(b"x = 1")

    def key_error(text: str, source: str = "") -> object:
        raise KeyError("deep inside")

    monkeypatch.setattr(scenario.Scenario, "from_toml_str", staticmethod(key_error))
    with pytest.raises(KeyError):
        fuzz.check_one(b"x = 1")
