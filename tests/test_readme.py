"""The README's Python examples run as written (those that need no trained model)."""

import re
from pathlib import Path

import pytest

_README = Path(__file__).resolve().parents[1] / "README.md"
_BLOCKS = re.findall(r"```python\n(.*?)```", _README.read_text(), flags=re.S)


@pytest.mark.parametrize("code", [b for b in _BLOCKS if "model.onnx" not in b])
def test_readme_example_runs(code):
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    truth = namespace.get("truth")
    assert truth is not None and not truth.dropped


def test_there_are_examples():
    assert len([b for b in _BLOCKS if "model.onnx" not in b]) >= 2
