"""The two baselines of the pivot evaluation, without a model.

* :class:`OpenLoopTiming`: close a fixed time after the opening, learned from the
  demonstrations (the median time the labels took to reach the target);
* :class:`ReactiveClose`: close when the current touch estimate of the angle reaches the
  target (no look-ahead): the object overshoots by what turns during the latency.
"""

from __future__ import annotations

import numpy as np

from slipkit.pivot.control.protocol import PivotController, PivotProtocol

__all__ = ["OpenLoopTiming", "ReactiveClose"]


class OpenLoopTiming(PivotController):
    """Close a fixed time after the opening: ``close_time_s(target)`` from demonstrations."""

    name = "open_loop_timing"

    def __init__(self, targets_deg, close_times_s, protocol: PivotProtocol | None = None) -> None:
        super().__init__(protocol)
        order = np.argsort(targets_deg)
        self._targets = np.asarray(targets_deg, float)[order]
        self._times = np.asarray(close_times_s, float)[order]

    def close_time_s(self, target_deg: float) -> float:
        return float(np.interp(target_deg, self._targets, self._times))

    def should_close(self, obs, t_since_open: float) -> bool:
        return t_since_open >= self.close_time_s(self.target_deg)


class ReactiveClose(PivotController):
    """Close when the touch estimate reaches the target (no look-ahead)."""

    name = "reactive"

    def should_close(self, obs, t_since_open: float) -> bool:
        return self.estimate_deg >= self.target_deg
