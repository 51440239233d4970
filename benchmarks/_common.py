"""Shared by the benchmark scripts: the machine line and writing results/<name>.json."""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import tempfile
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


def callgrind_instructions(script: str, args: list[str], counts: tuple[int, int]) -> dict:
    """Machine instructions (callgrind ``Ir``) of one unit of a benchmark's work, of which
    ``mj_step``'s: ``script args K`` runs K units after its set-up, under ``valgrind
    --tool=callgrind``; the difference of two runs (K = counts[0], counts[1]) divided by
    their difference in units cancels imports and set-up. Instruction counts do not change
    with the load on the machine, unlike times; each run takes minutes."""
    totals, steps = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in counts:
            out = Path(tmp) / f"callgrind.{k}"
            cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
                   script, *args, str(k)]  # fmt: skip
            log = subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
            totals.append(int(re.search(r"Collected : (\d+)", log).group(1)))
            annotated = subprocess.run(
                ["callgrind_annotate", "--inclusive=yes", str(out)],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            step = re.search(r"^\s*([\d,]+) .*:mj_step \[", annotated, re.MULTILINE)
            steps.append(int(step.group(1).replace(",", "")) if step else 0)
    units = counts[1] - counts[0]
    total = (totals[1] - totals[0]) / units
    return {"instructions": total, "mj_step_share": (steps[1] - steps[0]) / units / total}
