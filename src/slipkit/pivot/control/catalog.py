"""The pivot controllers by name: the one table the evaluation, plots, reports and CLI use.

:data:`CONTROLLERS` maps each controller's ``name`` to its class, in the order of the
evaluation's tables. :class:`ControllerSpec` is a serialisable description of one
controller (its name and its calibrated parameters) that :meth:`ControllerSpec.build`
turns into a fresh controller, given the predictive model for the model controllers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from slipkit.core.config import ConfigError, to_dict
from slipkit.pivot.control.baselines import OpenLoopTiming, ReactiveClose
from slipkit.pivot.control.corrective import CorrectiveConfig, CorrectiveLookahead
from slipkit.pivot.control.lookahead import AdaptiveLookahead, FixedLookahead, LookaheadFit
from slipkit.pivot.control.protocol import PivotController

__all__ = ["CONTROLLERS", "CONTROLLER_NAMES", "ControllerSpec"]

CONTROLLERS: dict[str, type[PivotController]] = {
    c.name: c
    for c in (OpenLoopTiming, ReactiveClose, FixedLookahead, AdaptiveLookahead, CorrectiveLookahead)
}
CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)


@dataclass(frozen=True)
class ControllerSpec:
    """One controller by name with what it was calibrated with.

    open_loop_timing: ``targets``/``times``; model_fixed_lookahead: ``steps``;
    model_adaptive_lookahead: ``fit``; model_corrective: ``fit`` and ``corrective``.
    """

    kind: str
    targets: tuple[float, ...] = ()
    times: tuple[float, ...] = ()
    steps: float | None = None
    fit: LookaheadFit | None = None
    corrective: CorrectiveConfig | None = None

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLERS:
            raise ConfigError(
                f"controller {self.kind!r} is not known; allowed: {', '.join(CONTROLLERS)}"
            )

    @property
    def needs_model(self) -> bool:
        return self.kind.startswith("model_")

    def build(self, model: Any = None) -> PivotController:
        """A fresh controller (``model``: the predictive model of the model controllers)."""
        return _BUILDERS[self.kind](self, model)

    def record(self) -> dict[str, Any]:
        """The JSON description written to ``controllers.json``."""
        out: dict[str, Any] = {"kind": self.kind}
        if self.kind == OpenLoopTiming.name:
            out.update(targets=list(self.targets), times=list(self.times))
        if self.steps is not None:
            out["steps"] = self.steps
        if self.fit is not None:
            out["fit"] = asdict(self.fit)
        if self.corrective is not None:
            out["config"] = to_dict(self.corrective)
        return out


_BUILDERS: dict[str, Callable[[ControllerSpec, Any], PivotController]] = {
    OpenLoopTiming.name: lambda s, m: OpenLoopTiming(s.targets, s.times),
    ReactiveClose.name: lambda s, m: ReactiveClose(),
    FixedLookahead.name: lambda s, m: FixedLookahead(m, s.steps),
    AdaptiveLookahead.name: lambda s, m: AdaptiveLookahead(m, s.fit),
    CorrectiveLookahead.name: lambda s, m: CorrectiveLookahead(
        m, s.fit, s.corrective or CorrectiveConfig()
    ),
}
assert set(_BUILDERS) == set(CONTROLLERS)
