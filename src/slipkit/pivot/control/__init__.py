"""The paper-000 controllers: touch-only, numpy only (no MuJoCo, no torch).

Each controller takes a :class:`~slipkit.pivot.interface.PivotObservation` per 100 Hz
frame and returns an :class:`~slipkit.core.control.Action` (a gripper closing value and
the events of :mod:`.protocol`: opened, loosened, re-closed, correction started, done,
fault), plus a ``diagnostics()`` dataclass:

* :mod:`.estimation`: the touch angle estimate (stripe templates on the two pads);
* :mod:`.protocol`: hold, open slightly, re-close; the events and diagnostics every
  controller speaks (:class:`~.protocol.PivotController`);
* :mod:`.baselines`: open-loop timing and the reactive re-close;
* :mod:`.lookahead`: the model's fixed and adaptive look-ahead and the look-ahead fit
  (the model is any object with ``predict(x60) -> v20``);
* :mod:`.corrective`: the two-stage controller with touch-guided corrections;
* :mod:`.catalog`: the controllers by name (the one table of their names).
"""
