"""Run folders: every run writes its full config and results next to each other.

State files are written atomically (a temporary file in the same folder, flushed and
fsynced, renamed over the old one, the folder fsynced), so a crash, SIGKILL or power cut
leaves either the previous file or the new one, never a half-written one. Trial results
go to append-only JSON-lines logs (:class:`TrialLog`), one flushed line per finished
trial: a run killed at any point resumes from the lines that are complete (a torn last
line is dropped) without repeating their trials.

Every file written here is valid JSON: Python's ``json`` writes a non-finite float as a bare
``NaN`` / ``Infinity``, which ``jq``, browsers and most readers refuse. :func:`write_json`
and :func:`jsonl_sink` write them as ``null`` (:func:`json_ready`); :class:`TrialLog`
writes them as ``null`` too and lists where they were under the reserved key
``"_nonfinite"``, so that a resumed run reads back exactly the values it wrote.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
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
    "write_bytes",
    "run_logged",
    "json_default",
    "json_ready",
    "dumps",
    "jsonl_sink",
    "TrialLog",
    "dumps_exact",
    "loads_exact",
    "read_log",
    "has_results",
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


def json_ready(obj: Any) -> Any:
    """``obj`` as plain JSON values, every non-finite float replaced by None (recursively
    through mappings, sequences, dataclasses, numpy values and paths)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, (np.ndarray, np.generic, Path)):
        obj = json_default(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    return obj


def dumps(data: Any, **kwargs) -> str:
    """``json.dumps`` of :func:`json_ready` data: valid JSON (``null`` for NaN and inf)."""
    return json.dumps(json_ready(data), allow_nan=False, default=json_default, **kwargs)


_NONFINITE = "_nonfinite"
_FLOAT_NAMES = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def _nonfinite_paths(obj: Any, path: tuple, out: list) -> None:
    """Where ``obj`` (plain JSON values after :func:`json_ready`'s conversions) holds
    non-finite floats: ``[path, "nan" | "inf" | "-inf"]`` entries."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, (np.ndarray, np.generic)):
        obj = json_default(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        out.append([list(path), "nan" if obj != obj else ("inf" if obj > 0 else "-inf")])
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _nonfinite_paths(v, (*path, k), out)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _nonfinite_paths(v, (*path, i), out)


def _row_line(row: dict) -> str:
    """One TrialLog line: valid JSON, the non-finite floats' places under ``_nonfinite``."""
    places: list = []
    _nonfinite_paths(row, (), places)
    body = json_ready(row)
    if places:
        body[_NONFINITE] = places
    return json.dumps(body, allow_nan=False, default=json_default)


def _restore_row(row: dict) -> dict:
    """A TrialLog row as it was appended: the non-finite floats back in their places."""
    places = row.pop(_NONFINITE, None)
    if not isinstance(places, list):
        return row
    for entry in places:
        try:
            path, name = entry
            *parents, last = path
            node: Any = row
            for key in parents:
                node = node[key]
            if node[last] is None:
                node[last] = _FLOAT_NAMES[name]
        except (ValueError, TypeError, KeyError, IndexError):
            continue  # a hand-edited log: leave that value as it is
    return row


def dumps_exact(data: dict) -> str:
    """One line of valid JSON that :func:`loads_exact` reads back equal to ``data``, its
    non-finite floats included (listed under the reserved key ``"_nonfinite"``)."""
    return _row_line(data)


def loads_exact(text: str) -> dict:
    """The mapping :func:`dumps_exact` wrote (non-finite floats back in their places)."""
    doc = json.loads(text)
    if not isinstance(doc, dict):
        raise ValueError("not a JSON object")
    return _restore_row(doc)


def read_log(path: str | Path) -> list[dict]:
    """The complete rows of a JSON-lines results log, in order, as they were appended
    (non-finite floats restored where the line lists them); a torn line is skipped, and
    of rows with the same ``"key"`` only the last is kept (in the place of the first)."""
    rows: dict[Any, dict] = {}
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    for i, line in enumerate(text.splitlines()):
        try:
            row = json.loads(line)
        except ValueError:
            continue  # a torn line
        if isinstance(row, dict):
            key = row.get("key")
            rows[key if isinstance(key, str) else i] = _restore_row(row)
    return list(rows.values())


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without directory handles
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``path`` atomically: temporary file, flush, fsync, rename, fsync the folder."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file atomically (see :func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON atomically; non-finite floats as ``null`` (valid JSON)."""
    return write_text(path, dumps(data, indent=2) + "\n")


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
    the keys in ``drop`` (bulky traces) are left out; non-finite floats as ``null``."""

    def sink(result: dict) -> None:
        slim = {k: v for k, v in result.items() if k not in drop}
        fh.write(dumps(slim) + "\n")
        fh.flush()

    return sink


class TrialLog:
    """An append-only JSON-lines log of finished trials, each row keyed by ``row["key"]``.

    ``resume=True`` keeps the complete rows of an existing log (a torn last line, from a
    kill mid-write, is dropped and the file rewritten atomically without it);
    ``resume=False`` starts an empty log. :meth:`append` writes and flushes one line;
    :meth:`discard` drops rows (the log rewritten atomically). Lines are valid JSON; a row
    reads back equal to the row appended, non-finite floats included (see the module
    docstring), and :meth:`get` gives every row as it reads back (plain JSON values), so a
    run and its resumption see the same rows.
    """

    def __init__(self, path: str | Path, resume: bool = True) -> None:
        self.path = Path(path)
        self._rows: dict[str, dict] = {}
        if resume and self.path.is_file():
            text = self.path.read_text(encoding="utf-8", errors="replace")
            for line in text.splitlines():
                try:
                    row = json.loads(line)
                except ValueError:
                    continue  # a torn line
                if isinstance(row, dict) and isinstance(row.get("key"), str):
                    self._rows[row["key"]] = _restore_row(row)
        self._rewrite()

    def _rewrite(self) -> None:
        body = "".join(_row_line(r) + "\n" for r in self._rows.values())
        write_text(self.path, body)
        self._fh = self.path.open("a", encoding="utf-8")

    def discard(self, keys) -> None:
        """Drop the rows of ``keys`` (those that will run again); the log is rewritten
        atomically without them."""
        gone = [k for k in keys if k in self._rows]
        if gone:
            for k in gone:
                del self._rows[k]
            self._fh.close()
            self._rewrite()

    def __contains__(self, key: str) -> bool:
        return key in self._rows

    def __len__(self) -> int:
        return len(self._rows)

    def rows(self) -> list[dict]:
        return list(self._rows.values())

    def get(self, key: str) -> dict | None:
        return self._rows.get(key)

    def append(self, row: dict) -> None:
        if not isinstance(row.get("key"), str):
            raise ValueError("a TrialLog row needs a string 'key'")
        line = _row_line(row)
        self._fh.write(line + "\n")
        self._fh.flush()
        self._rows[row["key"]] = _restore_row(json.loads(line))

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> TrialLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def has_results(run: str | Path) -> bool:
    """Whether a run folder holds anything besides its ``config.json`` (finished results)."""
    folder = Path(run)
    if not folder.is_dir():
        return False
    for p in folder.iterdir():
        if p.name == "config.json" or p.name.startswith("."):
            continue
        if p.is_dir() or p.stat().st_size > 0:
            return True
    return False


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
