"""The pivot task of paper 000, defined once, and the one episode runner.

The task: the gripper holds the object firmly at the start angle
(:func:`reset_trial`); the controller opens by a force it computes from touch alone, the
fingers' position at the hold plus the force over the servo stiffness
(:func:`touch_opening`); the trial ends :attr:`EndRules.rest_s` after the last re-close
once the controller has said :class:`~slipkit.core.control.Done`, when the object drops,
or at the step cap :attr:`EndRules.max_steps` (flagged ``truncated``). A
:class:`~slipkit.core.control.Fault` event ends the trial with the safe action: the
runner stops stepping the controller, closes the gripper (the action's
:class:`~slipkit.pivot.control.protocol.Reclosed` position, or fully closed without one)
and ends :attr:`EndRules.rest_s` later; the reason is kept in :attr:`TrialResult.fault`.

:func:`run_episode` drives a controller through the protocol's
:class:`~slipkit.core.control.Action` (command and events) and reads its
:meth:`diagnostics`, never its attributes; it serves the evaluations (pivot, transport,
calibration), the demonstrations (a scripted demonstrator, ended by the recording rule
:attr:`EndRules.end_angle_deg`), the scripted slip and, through :func:`reset_trial` and
:class:`EndRules`, the Gymnasium environment. Trial specs and results are dataclasses.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slipkit.core.control import Action, Done, Fault, first_event
from slipkit.pivot.control.protocol import Opened, PivotController, Reclosed, ToolTurned
from slipkit.pivot.control.supervisor import PivotGuardConfig, supervised
from slipkit.pivot.interface import (
    CLOSING_MAX,
    PivotCommand,
    PivotGroundTruth,
    PivotObservation,
)
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.sensors.accelerometer import accel_angle_deg
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

__all__ = [
    "START_DEG",
    "EndRules",
    "TrialSpec",
    "TrialResult",
    "trial_world",
    "reset_trial",
    "touch_opening",
    "run_episode",
]

#: The paper's start: the end-effector 10 degrees from vertical, the object held firmly.
START_DEG = 10.0


@dataclass(frozen=True)
class EndRules:
    """When a pivot trial ends (besides a drop, which always ends it)."""

    rest_s: float = 0.8  # after the last re-close (or a fault), once the controller is done
    max_steps: int = 2000  # 20 s at 100 Hz: the cap ends the trial, flagged truncated
    #: a recording rule (the demonstrations'): the trial ends at the first frame whose true
    #: angle exceeds this. Truth ends a recording here, never a controller's decision.
    end_angle_deg: float | None = None
    #: a recording rule too: it also ends when the true angle is past this and the object
    #: has come to rest (slower than ``rest_speed_deg_s``): under Coulomb friction a bar
    #: stops short of hanging straight down, where gravity's torque falls to the limit.
    rest_end_deg: float | None = None
    rest_speed_deg_s: float = 1.0
    #: the safety supervisor between the controller and the gripper (None: none); its
    #: Fault ends the trial like a controller's, with the gripper closed
    supervisor: PivotGuardConfig | None = PivotGuardConfig()

    def past_end_angle(self, truth: PivotGroundTruth) -> bool:
        if self.end_angle_deg is not None and truth.angle_deg > self.end_angle_deg:
            return True
        return (
            self.rest_end_deg is not None
            and truth.angle_deg > self.rest_end_deg
            and abs(truth.angular_velocity_deg_s) < self.rest_speed_deg_s
        )


@dataclass(frozen=True)
class TrialSpec:
    """One trial: the world's draw (seed, object, latencies), the target and the opening.

    ``known_start_deg`` is the start angle the controller is told; ``initial_deg`` the
    end-effector's true start. ``arm_accel_m_s2`` and ``move_distance_m`` (transport
    only): the arm carries the object this far towards -x, starting with the opening.
    ``open_position``: the slight opening's closing value set by a recording protocol
    (the demonstrations: teleoperation-like labelled data collection, not a controller
    under evaluation); else ``open_force_n``: a scripted opening of that grip force
    (:func:`touch_opening`); both None, as in every evaluation: the controller finds the
    opening by touch (:class:`~slipkit.pivot.control.protocol.PivotProtocol`).
    """

    seed: int
    object: ObjectSpec
    object_set: str
    target_deg: float
    open_force_n: float | None
    command_latency_s: float
    sensing_delay_steps: int
    initial_deg: float
    known_start_deg: float = START_DEG
    arm_accel_m_s2: float | None = None
    move_distance_m: float | None = None
    open_position: int | None = None


@dataclass(frozen=True)
class TrialResult:
    """What one trial gave: truth for the metrics, the controller's diagnostics for the record."""

    final_deg: float
    error_deg: float
    dropped: bool
    closed_at_s: float
    estimate_at_close_deg: float
    rest_accel_deg: float
    v_at_close: list[float] | None
    extra_counts: int
    response_delay_s: float
    corrections: int
    rest_estimates_deg: list[float]
    correction_log: list[dict[str, Any]]
    final_estimate_deg: float
    open_to_end_s: float
    truncated: bool
    t_close: float
    time_to_rest_s: float
    #: the reason of the controller's Fault event ("" when none): the trial ended closed
    fault: str = ""
    #: the drop guard's first reason to re-close ("" = it never fired)
    drop_risk: str = ""
    #: the true angle when slip control ended: where the wrist recovery started, or the
    #: final angle without one (what the controller gave without the wrist)
    slip_final_deg: float = math.nan
    #: wrist recoveries, and the end-effector turn they asked for in total (deg)
    wrist_turns: int = 0
    wrist_turn_deg: float = 0.0
    #: (time s, true angle deg, touch estimate deg, dropped) per frame, if asked for
    trace: tuple[tuple[float, float, float, float], ...] = field(default=(), repr=False)

    def record(self) -> dict[str, Any]:
        """The JSON row of ``trials.jsonl`` (without the trace)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out.pop("trace")
        return out


def trial_world(world_cfg: PivotWorldConfig, spec: TrialSpec) -> PivotWorld:
    """The world of one trial: the configured world with the spec's latencies (and arm)."""
    gripper = dataclasses.replace(world_cfg.gripper, command_latency_s=spec.command_latency_s)
    arm = world_cfg.arm
    if spec.arm_accel_m_s2 is not None:
        arm = dataclasses.replace(arm, max_linear_accel_m_s2=spec.arm_accel_m_s2)
    cfg = dataclasses.replace(
        world_cfg, gripper=gripper, arm=arm, sensing_delay_steps=spec.sensing_delay_steps
    )
    return PivotWorld(cfg)


def reset_trial(
    world: PivotWorld, seed: int, start_deg: float = START_DEG, obj: ObjectSpec | None = None
) -> PivotObservation:
    """The task's start: a firm hold at ``start_deg`` (the configured object by default)."""
    if obj is None:
        return world.reset(seed=seed, ee_angle_deg=start_deg)
    return world.reset(seed=seed, ee_angle_deg=start_deg, object=obj)


def touch_opening(obs: PivotObservation, world_cfg: PivotWorldConfig, force_n: float) -> int:
    """The slight opening's closing value, from touch alone: the fingers' position at the
    hold is the contact position; add the force over the servo stiffness."""
    g = world_cfg.gripper
    return int(round(obs.grip_closing + force_n / (g.servo_stiffness_n_m * g.mm_per_count * 1e-3)))


def _time_to_rest(trace, t_close: float) -> float:
    t = np.array([r[0] for r in trace])
    ang = np.array([r[1] for r in trace])
    after = t >= t_close
    if not after.any():
        return math.nan
    ta, aa = t[after], ang[after]
    final = aa[-1]
    moving = np.nonzero(np.abs(aa - final) >= 1.0)[0]
    return float(ta[moving[-1] + 1] - t_close) if len(moving) and moving[-1] + 1 < len(ta) else 0.0


def _move_target(world: PivotWorld, spec: TrialSpec) -> tuple[float, float, float] | None:
    if spec.move_distance_m is None:
        return None
    home = world.config.arm.home_position_m
    return (home[0] - spec.move_distance_m, home[1], home[2])


FrameHook = Callable[[PivotObservation, PivotGroundTruth, Any], None]


@dataclass
class _Progress:
    """What the runner has read from the controller's events so far."""

    rows: list[tuple[float, float, float, float]] = field(default_factory=list)
    v_at_close: list[float] | None = None
    closed: bool = False
    end_time: float | None = None
    done: bool = False
    fault: str = ""
    #: the closing value held after a fault, sent again every frame
    safe_close: int | None = None
    #: the true angle when the wrist recovery started (None: it never did)
    slip_final_deg: float | None = None

    def read(self, action: Action, t: float, rest_s: float) -> int | None:
        """Take in one action's events; the command to send (the safe close on a fault)."""
        reclosed = first_event(action.events, Reclosed)
        if reclosed is not None:
            # a corrective controller may re-close more than once: the trial ends rest_s
            # after the last one, once the controller is done
            if not self.closed:
                self.closed = True
                self.v_at_close = None if reclosed.prediction is None else list(reclosed.prediction)
            self.end_time = t + rest_s
        self.done = self.done or action.has(Done)
        if self.fault:
            return self.safe_close
        fault = first_event(action.events, Fault)
        if fault is None:
            return action.command
        self.fault = fault.reason or type(fault).__name__
        self.done, self.end_time = True, t + rest_s
        if action.command is not None:
            self.safe_close = int(action.command)
        else:
            self.safe_close = reclosed.position if reclosed is not None else CLOSING_MAX
        return self.safe_close

    def finished(self, t: float) -> bool:
        return self.end_time is not None and t >= self.end_time and self.done


def run_episode(
    world: PivotWorld,
    controller: PivotController,
    spec: TrialSpec,
    rules: EndRules,
    keep_trace: bool = False,
    on_frame: FrameHook | None = None,
) -> TrialResult:
    """One trial. The controller sees observations only; truth is recorded for the metrics.

    ``on_frame(obs, truth, diagnostics)`` is called for every frame the controller saw
    (after a fault: every frame of the safe close, with the last diagnostics). The
    controller runs behind the safety supervisor of ``rules.supervisor``.
    """
    if rules.supervisor is not None:
        controller = supervised(controller, rules.supervisor)
    obs = reset_trial(world, spec.seed, spec.initial_deg, spec.object)
    opening = spec.open_position
    if opening is None and spec.open_force_n is not None:
        opening = touch_opening(obs, world.config, spec.open_force_n)
    controller.reset(spec.target_deg, initial_deg=spec.known_start_deg, open_position=opening)
    move_to = _move_target(world, spec)
    run = _Progress()
    truncated = False
    for _ in range(rules.max_steps):
        truth = world.ground_truth()
        # after a fault the controller is out: the runner holds the safe close
        action = Action() if run.fault else controller.step(obs)
        diag = controller.diagnostics()
        run.rows.append((obs.time_s, truth.angle_deg, diag.estimate_deg, float(truth.dropped)))
        if on_frame is not None:
            on_frame(obs, truth, diag)
        command = run.read(action, obs.time_s, rules.rest_s)
        kwargs: dict[str, Any] = {}
        if command is not None:
            kwargs.update(grip_position=int(command), grip_speed=CLOSING_MAX)
        turned = [e for e in action.events if isinstance(e, ToolTurned)]
        if turned:  # the wrist recovery: the end-effector's set point
            kwargs["ee_angle_deg"] = turned[-1].ee_angle_deg
            if run.slip_final_deg is None:
                run.slip_final_deg = truth.angle_deg
        if move_to is not None and action.has(Opened):
            kwargs["ee_position_m"] = move_to  # the transport starts with the opening
        obs = world.step(PivotCommand(**kwargs) if kwargs else None)
        if truth.dropped or rules.past_end_angle(truth) or run.finished(obs.time_s):
            break
    else:
        truncated = True  # the step cap ended the trial, not the protocol
    return _result(world, controller, spec, obs, run, truncated, keep_trace)


def _result(world, controller, spec, obs, run: _Progress, truncated, keep_trace) -> TrialResult:
    truth = world.ground_truth()
    d = controller.diagnostics()
    closed = math.isfinite(d.t_close)
    return TrialResult(
        final_deg=truth.angle_deg,
        error_deg=truth.angle_deg - spec.target_deg,
        dropped=bool(truth.dropped),
        closed_at_s=d.t_close - d.t_open if closed else math.nan,
        estimate_at_close_deg=d.angle_at_close_deg,
        rest_accel_deg=accel_angle_deg(obs.accelerometer_m_s2),
        v_at_close=run.v_at_close,
        extra_counts=d.extra_counts,
        response_delay_s=d.response_delay_s,
        corrections=d.corrections,
        rest_estimates_deg=list(d.rest_estimates_deg),
        correction_log=[dataclasses.asdict(c) for c in d.correction_log],
        final_estimate_deg=d.estimate_deg,
        open_to_end_s=obs.time_s - d.t_open,
        truncated=truncated,
        t_close=d.t_close,
        time_to_rest_s=_time_to_rest(run.rows, d.t_close),
        fault=run.fault,
        drop_risk=d.drop_risk,
        slip_final_deg=truth.angle_deg if run.slip_final_deg is None else run.slip_final_deg,
        wrist_turns=d.wrist_turns,
        wrist_turn_deg=d.wrist_turn_deg,
        trace=tuple(run.rows) if keep_trace else (),
    )
