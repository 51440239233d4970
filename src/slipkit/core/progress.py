"""Progress of long commands: a tqdm bar on a terminal, plain lines otherwise.

:func:`progress` returns a :class:`Progress` with ``update(n=1, note="")`` and ``close()``
(also a context manager). On a terminal (``stderr`` is a TTY) it draws a tqdm bar with rate
and time to go; in logs, CI and pipes it prints one plain line per tenth of the work (and the
last), so logs stay short and readable. ``SLIPKIT_PROGRESS=bar|lines|off`` overrides the
choice.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["Progress", "progress"]


class Progress:
    """Counts finished items of ``total``; draws a bar or prints plain lines."""

    def __init__(self, total: int, label: str, initial: int = 0, unit: str = "it") -> None:
        self.total, self.label, self.n, self.unit = int(total), label, int(initial), unit
        self._t0 = time.perf_counter()
        self._start = self.n
        mode = os.environ.get("SLIPKIT_PROGRESS", "")
        if mode not in ("bar", "lines", "off"):
            mode = "bar" if sys.stderr.isatty() else "lines"
        self.mode = mode
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.n, desc=label, unit=unit, leave=True)
        self._step = max(1, -(-(self.total - self.n) // 10))  # about ten lines

    def update(self, n: int = 1, note: str = "") -> None:
        self.n += n
        if self._bar is not None:
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(n)
            return
        done = self.n - self._start
        if self.mode == "lines" and (self.n >= self.total or done % self._step == 0):
            elapsed = time.perf_counter() - self._t0
            eta = elapsed / done * (self.total - self.n) if done else 0.0
            extra = f", {note}" if note else ""
            print(
                f"  {self.label}: {self.n}/{self.total} {self.unit}{extra} "
                f"({elapsed:.0f} s, ~{eta:.0f} s to go)",
                flush=True,
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(total: int, label: str, initial: int = 0, unit: str = "it") -> Progress:
    """A progress display for ``total`` items (``initial`` already done)."""
    return Progress(total, label, initial, unit)
