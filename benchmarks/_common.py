"""Shared by the benchmark scripts: the machine line and writing results/<name>.json."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path


def machine(*libraries: str) -> str:
    """e.g. 'x86_64, 2 cores, CPython 3.11.7, mujoco 4.0.1'."""
    line = f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}"
    return ", ".join([line, *libraries])


def write_result(name: str, result: dict, width: int = 28) -> Path:
    """Write ``benchmarks/results/<name>.json`` and print the flat entries."""
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    for k, v in result.items():
        if isinstance(v, dict):
            continue
        print(f"{k:{width}s} {v:.1f}" if isinstance(v, float) else f"{k:{width}s} {v}")
    return path
