"""The hold evaluation's run folder, resumable: ``slipkit evaluate --task hold --resume RUN_DIR``.

The results log ``trials.jsonl`` is a :class:`~slipkit.core.runs.TrialLog`: every finished
trial is one flushed line keyed by its stage and its place in the stage's trial list
(``recordings/17``, ``squeeze/2``, ``closed/105``). A trial whose trace is needed later
(the training recordings, for the detectors' calibration; the traced closed-loop trials,
for the sensor plot) first has its trace written atomically to ``traces/<stage>-<i>.npz``,
then its line. The detectors' calibration (thresholds, learned models, ROC curves, the
best detector) is written to ``calibration.json`` as soon as it is done (exact JSON: its
non-finite values read back as they were), after which the recordings' traces are removed
(the LeRobot dataset ``recordings/``, written before it, keeps them).

A killed run (SIGKILL, Ctrl-C, power cut) resumes from these files and runs only what is
missing: a finished calibration skips the recordings, the dataset and the calibration; a
finished trial (whose line matches its spec, and whose trace reads back where one is
needed) is not run again; a torn last line is dropped. Every stage's rows are used as they
read back from the log and in the order of the trial list, in a fresh run and in a resumed
one alike, so an interrupted and resumed run gives the results of an uninterrupted one.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.core.progress import progress
from slipkit.core.runs import (
    TrialLog,
    dumps_exact,
    json_ready,
    loads_exact,
    write_bytes,
    write_text,
)
from slipkit.hand.control.slip_detection import LogisticModel
from slipkit.hand.experiments.hold_trial import run_trial

__all__ = ["HoldRunLog", "CALIBRATION_FILE"]

CALIBRATION_FILE = "calibration.json"
_TRACES = "traces"
#: the stage whose traces only the calibration needs
_RECORDINGS = "recordings"


def _identity(spec) -> dict[str, Any]:
    """What a trial's row must show to be the row of ``spec``."""
    ident = {
        "kind": spec.kind,
        "object_name": spec.object_name,
        "roll": spec.roll,
        "seed": spec.seed,
        "split": spec.split,
        **spec._fields(),
    }
    return json.loads(json.dumps(json_ready(ident)))


def _refuse_unkeyed(path: Path) -> None:
    """A log of an older slipkit (rows without a key) cannot resume: refused, not dropped."""
    if not path.is_file():
        return
    with path.open(encoding="utf-8", errors="replace") as fh:
        first = fh.readline()
    try:
        row = json.loads(first)
    except ValueError:
        return  # empty, or a line torn by a kill
    if isinstance(row, dict) and not isinstance(row.get("key"), str):
        raise ConfigError(
            f"{path}: a results log of an older slipkit (rows without a key): that run cannot "
            "resume; start the evaluation again in a new folder"
        )


class HoldRunLog:
    """The run folder's results log, traces and calibration (see the module docstring)."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        _refuse_unkeyed(self.run_dir / "trials.jsonl")
        self.log = TrialLog(self.run_dir / "trials.jsonl")  # a resumed run keeps its rows
        self._traces = self.run_dir / _TRACES

    def close(self) -> None:
        self.log.close()

    def __enter__(self) -> HoldRunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ trials
    def _trace_path(self, key: str) -> Path:
        return self._traces / (key.replace("/", "-") + ".npz")

    def _read_trace(self, key: str) -> dict[str, np.ndarray] | None:
        try:
            with np.load(self._trace_path(key)) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            return None  # not written (killed before) or unreadable: the trial runs again

    def _finished(self, key: str, spec, traces: bool) -> dict | None:
        row = self.log.get(key)
        if row is None or {k: row.get(k) for k in _identity(spec)} != _identity(spec):
            return None
        row = dict(row)
        if traces and spec.record:
            trace = self._read_trace(key)
            if trace is None:
                return None
            row["trace"] = trace
        return row

    def _keep(self, key: str, record: dict) -> dict:
        """Write a finished trial (trace first, then its line); its row as it reads back."""
        trace = record.pop("trace", None)
        if trace is not None:
            self._traces.mkdir(exist_ok=True)
            buf = io.BytesIO()
            np.savez_compressed(buf, **trace)
            write_bytes(self._trace_path(key), buf.getvalue())
        self.log.append({"key": key, **record})
        row = dict(self.log.get(key))
        if trace is not None:
            row["trace"] = trace
        return row

    def run_stage(
        self, ex, specs: list, stage: str, label: str, into: list[dict], traces: bool = True
    ) -> list[dict]:
        """The trials of ``specs`` not finished yet, on executor ``ex``; ``into``: every
        row of the stage (rows arrive as trials finish, so Ctrl-C keeps them; at the end in
        the order of ``specs``). ``traces=False``: finished rows need no trace file."""
        keys = [f"{stage}/{i}" for i in range(len(specs))]
        done: dict[str, dict] = {}
        for k, s in zip(keys, specs, strict=True):
            row = self._finished(k, s, traces)
            if row is not None:
                done[k] = row
        self.log.discard([k for k in keys if k not in done])  # unfinished or stale rows
        todo = [i for i, k in enumerate(keys) if k not in done]
        if done:
            print(f"[slipkit] hold: {label}: {len(done)}/{len(specs)} trials already done")
        into.extend(done.values())
        with progress(len(specs), f"  {label}", len(done), "trials") as bar:
            for j, result in ex.imap_unordered(run_trial, [specs[i] for i in todo]):
                key = keys[todo[j]]
                done[key] = self._keep(key, result.record())
                into.append(done[key])
                bar.update()
        into[:] = [done[k] for k in keys]
        return into

    # ------------------------------------------------------------------ calibration
    def load_calibration(self) -> dict[str, Any] | None:
        """The saved calibration (``thresholds``, ``models``, ``roc``, ``best``), or None
        when it has not finished."""
        path = self.run_dir / CALIBRATION_FILE
        if not path.is_file():
            return None
        try:
            doc = loads_exact(path.read_text(encoding="utf-8"))
            out = {
                "thresholds": dict(doc["thresholds"]),
                "models": {
                    n: LogisticModel.from_dict(d, f"{path.name}: model {n!r}")
                    for n, d in doc["models"].items()
                },
                "roc": {
                    n: {
                        "fpr": np.asarray(v["fpr"], dtype=float),
                        "tpr": np.asarray(v["tpr"], dtype=float),
                        "auc": v["auc"],
                    }
                    for n, v in doc["roc"].items()
                },
                "best": str(doc["best"]),
            }
        except (ValueError, KeyError, TypeError, AttributeError, OverflowError) as err:
            raise ConfigError(
                f"{path}: not a calibration this run wrote ({type(err).__name__}: "
                f"{str(err)[:200]}); start the evaluation again in a new folder"
            ) from None
        self._drop_recording_traces()
        return out

    def save_calibration(self, cal) -> dict[str, Any]:
        """Write ``cal`` (a stage-2 calibration) to ``calibration.json``; it as it reads
        back (what a resumed run uses)."""
        doc = {
            "thresholds": dict(cal.thresholds),
            "models": {n: m.to_dict() for n, m in cal.models.items()},
            "roc": cal.roc,
            "best": cal.best,
        }
        write_text(self.run_dir / CALIBRATION_FILE, dumps_exact(doc) + "\n")
        return self.load_calibration()

    def _drop_recording_traces(self) -> None:
        for p in self._traces.glob(f"{_RECORDINGS}-*.npz"):
            p.unlink(missing_ok=True)
