"""Helpers shared by the MuJoCo worlds (MJCF text generated from configs)."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["fmt"]


def fmt(values: Iterable[float]) -> str:
    """Numbers as an MJCF attribute value."""
    return " ".join(f"{v:.6g}" for v in values)
