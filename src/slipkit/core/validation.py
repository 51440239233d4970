"""Physics validation: one measured law against its analytic prediction, and its report.

Each robot package measures its world against the laws its physics is meant to follow
(Coulomb slip onset, the soft-finger limit surface, creep, timestep convergence, ...) and
returns one :class:`LawCheck` per law: the conditions swept, the predicted and measured
value of each, the tolerance and the verdict. :func:`write_physics_report` renders the
checks of every robot into ``report.md`` and ``summary.json`` (the plots are the robots'
own, written next to them and named in :attr:`LawCheck.plot`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slipkit.core.report import join_sections, markdown_table, num
from slipkit.core.runs import write_json, write_text

__all__ = ["LawCheck", "Measurement", "relative_error", "write_physics_report"]


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


@dataclass(frozen=True)
class Measurement:
    """One condition of a law: its inputs, the predicted and the measured value, and the
    deviation in the law's unit of tolerance (``error``, e.g. a relative error or degrees)."""

    conditions: Mapping[str, float | str]
    predicted: float
    measured: float
    error: float
    passed: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "conditions": {k: _finite_or_none(v) for k, v in self.conditions.items()},
            "predicted": _finite_or_none(float(self.predicted)),
            "measured": _finite_or_none(float(self.measured)),
            "error": _finite_or_none(float(self.error)),
            "passed": bool(self.passed),
        }


@dataclass(frozen=True)
class LawCheck:
    """A law measured over a sweep of conditions.

    ``criterion`` says in words what each measurement must satisfy (e.g. "within 15% or 2
    deg of the prediction"); ``passed`` is whether every measurement did (or, for a law
    judged as a whole, the law's own verdict, explained in ``notes``).
    """

    robot: str
    law: str
    title: str
    quantity: str
    unit: str
    criterion: str
    measurements: tuple[Measurement, ...]
    passed: bool
    plot: str = ""
    notes: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def worst_error(self) -> float:
        errors = [abs(m.error) for m in self.measurements if math.isfinite(m.error)]
        return max(errors) if errors else math.nan

    @property
    def n_failed(self) -> int:
        return sum(not m.passed for m in self.measurements)

    def to_json(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "law": self.law,
            "title": self.title,
            "quantity": self.quantity,
            "unit": self.unit,
            "criterion": self.criterion,
            "passed": bool(self.passed),
            "worst_error": _finite_or_none(self.worst_error),
            "n_measurements": len(self.measurements),
            "n_failed": self.n_failed,
            "plot": self.plot,
            "notes": self.notes,
            "extra": {k: _finite_or_none(v) for k, v in self.extra.items()},
            "measurements": [m.to_json() for m in self.measurements],
        }


def relative_error(measured: float, predicted: float) -> float:
    """(measured - predicted) / |predicted| (NaN for a zero prediction)."""
    if predicted == 0.0:
        return math.nan
    return (measured - predicted) / abs(predicted)


def _overview(checks: Sequence[LawCheck]) -> str:
    rows = [
        (
            c.robot,
            c.title,
            c.criterion,
            f"{len(c.measurements) - c.n_failed} / {len(c.measurements)}",
            num(c.worst_error, ".3g"),
            "pass" if c.passed else "**FAIL**",
        )
        for c in checks
    ]
    header = ("robot", "law", "criterion", "conditions passed", "worst deviation", "verdict")
    return "## Overview\n\n" + markdown_table(header, rows)


def _section(check: LawCheck, max_rows: int) -> str:
    keys: list[str] = []
    for m in check.measurements:
        keys.extend(k for k in m.conditions if k not in keys)
    rows = [
        (
            *(
                num(v, ".4g") if isinstance(v, float) else str(v)
                for v in (m.conditions.get(k, "") for k in keys)
            ),
            num(m.predicted, ".4g"),
            num(m.measured, ".4g"),
            num(m.error, ".3g"),
            "yes" if m.passed else "no",
        )
        for m in check.measurements[:max_rows]
    ]
    header = (*keys, f"predicted {check.quantity}", "measured", "deviation", "ok")
    more = len(check.measurements) - max_rows
    parts = [
        f"## {check.robot}: {check.title} ({'pass' if check.passed else 'FAIL'})",
        f"Criterion: {check.criterion}. Unit: {check.unit}.",
        check.notes,
        markdown_table(header, rows) if rows else "",
        f"({more} more conditions in summary.json)" if more > 0 else "",
        f"![{check.law}]({check.plot})" if check.plot else "",
    ]
    return join_sections(parts)


def write_physics_report(
    checks: Sequence[LawCheck],
    out_dir: Path,
    preamble: str = "",
    max_rows: int = 30,
) -> Path:
    """Write ``report.md`` and ``summary.json`` for the checks; returns the report path."""
    out_dir = Path(out_dir)
    summary = {
        "passed": all(c.passed for c in checks),
        "n_laws": len(checks),
        "n_failed": sum(not c.passed for c in checks),
        "checks": [c.to_json() for c in checks],
    }
    write_json(out_dir / "summary.json", summary)
    text = join_sections(
        [
            "# Physics validation",
            preamble,
            _overview(checks),
            *(_section(c, max_rows) for c in checks),
        ]
    )
    path = out_dir / "report.md"
    write_text(path, text)
    return path
