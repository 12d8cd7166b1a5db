"""The Python example in README.md runs as printed, so the README cannot drift from the API."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert blocks, "README.md has no python example"
    monkeypatch.chdir(tmp_path)  # the example writes out/
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own README
    result = namespace["result"]
    assert (tmp_path / "out" / "summary.json").is_file()
    assert abs(result.summary["final_heading_deg"] - (-8.664)) < 0.01  # type: ignore[attr-defined]
