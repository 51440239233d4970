"""JSON for the hand's run files: ``null``, never a bare ``NaN``.

Python's ``json`` writes a non-finite float as ``NaN`` / ``Infinity``, which is not JSON
(``jq``, browsers and most readers refuse it). The hand's summaries and trial logs go
through :func:`json_ready` first (a value that was not measured, e.g. the latency of a
missed slip event, becomes ``null``); :func:`read_rows` reads a trial log back with those
nulls as NaN again, where the report's statistics expect numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from slipkit.core.runs import json_ready, read_log

__all__ = ["json_ready", "finite_sink", "read_rows"]

#: trial-log keys whose null means "not measured" (NaN in the statistics)
_NUMERIC_KEYS = ("touch_time_s", "touch_grip_n", "contact_to_sensor_mm")


def finite_sink(sink: Callable[[dict], None]) -> Callable[[dict], None]:
    """A results log that writes each record through :func:`json_ready`."""
    return lambda record: sink(json_ready(record))


def _nan_back(row: dict) -> dict:
    for key in _NUMERIC_KEYS:
        if key in row and row[key] is None:
            row[key] = math.nan
    if isinstance(row.get("latencies_ms"), list):
        row["latencies_ms"] = [math.nan if x is None else x for x in row["latencies_ms"]]
    return row


def read_rows(path: str | Path) -> list[dict]:
    """The records of a trial log (JSON lines; :func:`~slipkit.core.runs.read_log`: a torn
    line skipped, a keyed row's last line kept, non-finite values restored where the line
    lists them), nulls of measured values as NaN."""
    return [_nan_back(row) for row in read_log(path)]
