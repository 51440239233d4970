"""Report helpers shared by every evaluation: markdown tables and number formatting.

Reports are section renderers over a summary dataclass; each section returns markdown
text built with :func:`markdown_table`, and no prose hard-codes a measured number.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["markdown_table", "pct", "num", "join_sections"]


def _cell(value: Any) -> str:
    text = str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub markdown table; every row must have as many cells as the header."""
    head = [_cell(h) for h in header]
    lines = [_line(head), "|" + "---|" * len(head)]
    for i, row in enumerate(rows):
        cells = [_cell(c) for c in row]
        if len(cells) != len(head):
            raise ValueError(f"row {i} has {len(cells)} cells, the header {len(head)}")
        lines.append(_line(cells))
    return "\n".join(lines)


def _line(cells: list[str]) -> str:
    """``| a | b |``; an empty cell is ``| |``."""
    return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"


def pct(x: float | None, digits: int = 0) -> str:
    """A share as a percentage ('-' for None or NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, f".{digits}%")


def num(x: float | None, fmt: str = ".1f") -> str:
    """A number with a format ('-' for None or NaN)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, fmt)


def join_sections(sections: Iterable[str]) -> str:
    """Sections (markdown blocks) joined by blank lines, empty ones left out."""
    return "\n\n".join(s.strip("\n") for s in sections if s and s.strip()) + "\n"
