"""A scripted pivot: hold, open slightly, let the object turn, re-close at a chosen angle.

The re-close moment is decided from touch alone (the stripe-template angle estimate of
the two 4x7 images, plus the end-effector angle), never from the simulator's truth: it is
the reactive controller of :mod:`slipkit.pivot.control.baselines`, run by the pivot task's
episode runner (touch-only opening, the trial ends ``after_s`` after the re-close, or at a
drop or the step cap).
This is the first main job of slipkit and the simplest form of the paper's controller,
with no look-ahead: the object overshoots by what turns during the latency.

The slight opening is the task's touch opening
(:func:`~slipkit.pivot.experiments.episode.touch_opening`: the fingers' position at the
hold plus the force over the servo stiffness), as for every controller: a controller
must not know the object's size. Before the refactor this protocol opened to the
closing value computed from the object's true thickness
(:meth:`~slipkit.pivot.world.PivotWorld.closing_for_force`), which can differ from it,
so its results differ from those of earlier versions. The re-close goes to the hold's
closing value, set by the experimenter for the object, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.protocol import PivotProtocol
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode
from slipkit.pivot.world import PivotWorld

__all__ = ["ScriptedSlipConfig", "SlipTrace", "run_scripted_slip"]


@dataclass(frozen=True)
class ScriptedSlipConfig:
    """The scripted slip protocol."""

    initial_angle_deg: float = param(
        10.0, unit="deg", ge=0.0, le=90.0, doc="Start angle (the paper: 10)."
    )
    hold_s: float = param(0.3, unit="s", ge=0.0, le=10.0, doc="Firm hold before opening.")
    open_force_n: float = param(
        1.5,
        unit="N",
        gt=0.0,
        le=20.0,
        doc="Grip force of the slight opening (sets the slip speed).",
    )
    target_deg: float = param(
        120.0, unit="deg", ge=15.0, le=180.0, doc="Re-close when touch says this angle."
    )
    max_slip_s: float = param(
        3.0, unit="s", gt=0.0, le=20.0, doc="Give up and re-close after this."
    )
    after_s: float = param(
        1.0, unit="s", ge=0.1, le=10.0, doc="Recording after the re-close command."
    )
    seed: int = param(0, ge=0, doc="Episode seed.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class SlipTrace:
    """Per-frame record of one scripted slip (arrays of equal length)."""

    time_s: np.ndarray
    angle_deg: np.ndarray
    accel_angle_deg: np.ndarray
    tactile_angle_deg: np.ndarray
    ee_angle_deg: np.ndarray
    grip_closing: np.ndarray
    grip_force_n: np.ndarray
    dynamic: np.ndarray
    slip_mm: np.ndarray
    taxels_kpa: np.ndarray
    open_time_s: float
    close_time_s: float
    dropped: bool

    def summary(self) -> dict:
        t = self.time_s
        close_idx = int(np.searchsorted(t, self.close_time_s))
        final = float(self.angle_deg[-1])
        at_close = float(self.angle_deg[min(close_idx, len(t) - 1)])
        # rest: the first time after the re-close from which |d angle| stays below 1 deg
        rest_time = float("nan")
        tail = self.angle_deg[close_idx:]
        for k in range(len(tail)):
            if np.all(np.abs(tail[k:] - final) < 1.0):
                rest_time = float(t[close_idx + k] - self.close_time_s)
                break
        return {
            "open_time_s": self.open_time_s,
            "close_command_time_s": self.close_time_s,
            "angle_at_close_command_deg": at_close,
            "final_angle_deg": final,
            "turn_after_close_command_deg": final - at_close,
            "time_to_rest_after_close_s": rest_time,
            "max_linear_slip_mm": float(np.max(np.linalg.norm(self.slip_mm, axis=1))),
            "tactile_angle_error_final_deg": float(self.tactile_angle_deg[-1] - final),
            "dropped": self.dropped,
        }


def run_scripted_slip(world: PivotWorld, cfg: ScriptedSlipConfig) -> SlipTrace:
    """Run the protocol on a :class:`~slipkit.pivot.world.PivotWorld`-like world.

    The decisions are :class:`~slipkit.pivot.control.baselines.ReactiveClose`'s (the shared
    pivot protocol with the no-look-ahead rule, re-closing to the hold's grip); the trial is
    the pivot task of :mod:`slipkit.pivot.experiments.episode`; this function only records
    the frames.
    """
    # the hold's closing value on this object (as the experimenter sets it)
    hold = world.closing_for_force(world.config.hold_force_n)
    controller = ReactiveClose(
        PivotProtocol(hold_s=cfg.hold_s, max_slip_s=cfg.max_slip_s, close_position=hold)
    )
    spec = TrialSpec(
        seed=cfg.seed,
        object=world.config.object,
        object_set="scripted",
        target_deg=cfg.target_deg,
        open_force_n=cfg.open_force_n,
        command_latency_s=world.config.gripper.command_latency_s,
        sensing_delay_steps=world.config.sensing_delay_steps,
        initial_deg=cfg.initial_angle_deg,
        known_start_deg=cfg.initial_angle_deg,
    )
    keys = [
        k
        for k in SlipTrace.__dataclass_fields__
        if k not in ("open_time_s", "close_time_s", "dropped")
    ]
    rows: dict[str, list] = {k: [] for k in keys}

    def frame(obs, truth, diag) -> None:
        for key, value in (
            ("time_s", obs.time_s),
            ("angle_deg", truth.angle_deg),
            ("accel_angle_deg", truth.accel_angle_deg),
            ("tactile_angle_deg", diag.estimate_deg),
            ("ee_angle_deg", obs.ee_angle_deg),
            ("grip_closing", obs.grip_closing),
            ("grip_force_n", truth.normal_force_n.mean()),
            ("dynamic", obs.dynamic.copy()),
            ("slip_mm", truth.slip_mm.copy()),
            ("taxels_kpa", obs.taxels_kpa.copy()),
        ):
            rows[key].append(value)

    run_episode(world, controller, spec, EndRules(rest_s=cfg.after_s), on_frame=frame)
    d = controller.diagnostics()
    arrays = {k: np.asarray(v) for k, v in rows.items()}
    return SlipTrace(
        **arrays,
        open_time_s=d.t_open,
        close_time_s=d.t_close,
        dropped=world.ground_truth().dropped,
    )
