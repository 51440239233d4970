"""Run folders: every run writes its full config and results next to each other.

Writes are atomic (temporary file + rename), so a crash or Ctrl-C never leaves a
half-written result, and earlier results stay readable.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, from_dict, load_mapping

__all__ = [
    "read_run_config",
    "make_run_dir",
    "write_json",
    "write_text",
    "run_logged",
    "json_default",
    "jsonl_sink",
]


def make_run_dir(root: str | Path, name: str) -> Path:
    """A new folder ``root/<UTC time>-<name>`` (suffixed if it exists)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{stamp}-{name}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    path.mkdir(parents=True)
    return path


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for numpy values and paths."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_text(path: str | Path, text: str) -> Path:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def write_json(path: str | Path, data: Any) -> Path:
    return write_text(path, json.dumps(data, indent=2, default=json_default) + "\n")


def run_logged(executor, fn, tasks: list, sink, label: str, out: list | None = None) -> list:
    """Run ``fn`` over ``tasks`` on an executor; each result goes to ``sink`` (a results
    log) and ``out`` as it arrives, so Ctrl-C keeps what finished; a progress bar on a
    terminal, a plain line every 10% otherwise."""
    from slipkit.core.progress import progress

    out = [] if out is None else out
    with progress(len(tasks), f"  {label}", unit="trials") as bar:
        for _i, result in executor.imap_unordered(fn, tasks):
            out.append(result)
            sink(result)
            bar.update()
    return out


def jsonl_sink(fh, drop: tuple[str, ...] = ()):
    """A results log: each result one JSON line, flushed at once (Ctrl-C keeps it);
    the keys in ``drop`` (bulky traces) are left out."""
    import json

    def sink(result: dict) -> None:
        slim = {k: v for k, v in result.items() if k not in drop}
        fh.write(json.dumps(slim, default=json_default) + "\n")
        fh.flush()

    return sink


def read_run_config(run: str | Path, cls: type) -> Any:
    """The config of class ``cls`` in a run folder's ``config.json`` (``{"command", "task",
    "config"}``, as the CLI writes it); refused with a clear error otherwise."""
    path = Path(run) / "config.json"
    doc = load_mapping(path)
    if not isinstance(doc.get("config"), dict):
        raise ConfigError(
            f"{str(path)!r} is not a run's config.json of this slipkit (no 'config' mapping; "
            "written by an older version?)"
        )
    return from_dict(cls, doc["config"], "config")
