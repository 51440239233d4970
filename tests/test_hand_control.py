"""Touch, slip detection and grip control of paper 001 (numpy only, plus one closed loop)."""

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.control import Done, first_event
from slipkit.hand.control.events import SlipDetected, Tightened, Touched
from slipkit.hand.control.grip import MinimalForceStabiliser, PaperGrip, StabiliserConfig, make_grip
from slipkit.hand.control.hold import HoldController
from slipkit.hand.control.slip_detection import (
    FFTDetector,
    LearnedDetector,
    LogisticModel,
    MotionGateConfig,
    PatternDetector,
    ThresholdConfig,
    ThresholdDetector,
    make_detector,
)
from slipkit.hand.control.touch import TouchCloser
from slipkit.hand.experiments.hold_metrics import roc_curve
from slipkit.hand.interface import HandObservation
from slipkit.hand.learn.slip_detector import train_logistic, train_mlp
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS
from slipkit.hand.world import HandWorld


def _frames(proximal_0, proximal_2):
    p = np.zeros((3, 9))
    p[0, :5], p[2, :5] = proximal_0, proximal_2
    return p


def test_touch_stops_each_finger_at_first_contact():
    world = HandWorld()
    obs = world.reset(seed=0, object=DEFAULT_HAND_OBJECTS[0])
    closer = TouchCloser()
    events = []
    for _ in range(400):
        action = closer.step(obs)
        obs = world.step(action.command)
        events += action.events
        if action.has(Done):
            break
    touched = [e.finger for e in events if isinstance(e, Touched)]
    assert sorted(touched) == [0, 2] and first_event(events, Done) is not None
    assert closer.diagnostics().touched == (0, 2) and not closer.diagnostics().failed
    for _ in range(25):
        obs = world.step()
    grip = world.ground_truth().grip_force_n
    # touching, not squeezing: about 1 N per finger (the paper's point of touch detection)
    assert 0.2 < grip[0] < 2.0 and 0.2 < grip[2] < 2.0
    assert action.command.motor_position_rad[1] == 0.0  # the third finger stays open


def test_threshold_detector_is_the_papers_rule():
    det = ThresholdDetector(ThresholdConfig(threshold_counts=3))
    rng = np.random.default_rng(0)
    base = np.array([0, 4, 20, 6, 0], float)
    alarms = [det.update(_frames(base + rng.integers(-1, 2, 5), base)) for _ in range(200)]
    assert not any(alarms)  # +-1 count of noise never exceeds T = 3
    shifted = np.array([0, 1, 12, 14, 1], float)  # the contact moved half a sensor pitch
    assert det.update(_frames(shifted, base))
    assert not det.update(_frames(shifted, base))  # compared with the previous value only


def test_pattern_detector_ignores_a_uniform_tightening_but_not_a_shift():
    det = PatternDetector()
    base = np.array([0, 4, 20, 6, 0], float)
    tight = [det.update(_frames(base * (1 + 0.05 * k), base * (1 + 0.05 * k))) for k in range(30)]
    assert not any(tight)  # the grip itself scales the pattern: no slip
    det.reset()
    for _ in range(5):
        det.update(_frames(base, base))
    moved = [det.update(_frames(np.roll(base, 1), base)) for _ in range(2)]
    assert moved[-1]  # a moved contact, confirmed on the second sample (8 ms)


def test_fft_detector_sees_a_vibration_band():
    det = FFTDetector()
    t = np.arange(64) * 0.004
    quiet = det.scores(np.stack([_frames(np.full(5, 20.0), np.full(5, 20.0)) for _ in t]))
    shaking = 20 + np.round(3 * np.sin(2 * np.pi * 40 * t))
    loud = det.scores(np.stack([_frames(np.full(5, v), np.full(5, v)) for v in shaking]))
    assert quiet.max() == 0.0 and loud[-1] > 100 * (quiet.max() + 1e-3)


def test_learned_detector_trains_round_trips_and_refuses_a_wrong_file(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2000, 43))
    y = (x[:, 0] + 0.5 * x[:, 3] + 0.3 * rng.standard_normal(2000)) > 0.8
    model = train_logistic(x, y, history=4)
    _, _, auc = roc_curve(model.probability(x), y)
    assert auc > 0.95
    back = LogisticModel.from_json(model.to_json(tmp_path / "m.json"))
    assert np.allclose(back.probability(x[:50]), model.probability(x[:50]))
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"kind": "slipkit.logistic_slip_detector", "mean": [0], "std": [1], "weights": [1],'
        ' "bias": 0, "threshold": 0.5, "history": 4}'
    )
    with pytest.raises(ConfigError, match="history"):
        LogisticModel.from_json(bad)
    with pytest.raises(ConfigError, match="trained model"):
        make_detector("learned")


def test_paper_grip_tightens_while_slipping_and_never_loosens():
    grip = PaperGrip()
    grip.reset(np.array([0.3, 0.0, 0.3]))
    for slip in [True] * 5 + [False] * 5:
        targets = grip.update(slip, 0.004)
    assert targets[0] == pytest.approx(0.3 + 5 * 0.02) and targets[1] == 0.0


def test_stabiliser_relaxes_until_slip_returns_then_keeps_that_grip_plus_a_margin():
    """Caught slip: +6 rad/s; quiet: relax at 0.5 rad/s down to the touch grip; slip again
    while relaxing: the floor becomes that grip + 0.05 rad, and the grip settles there."""
    stab = MinimalForceStabiliser(StabiliserConfig(relax_gain_per_s=0.0, min_tighten_s=0.0))
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(25):  # 100 ms of slip at 6 rad/s: +0.6 rad
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(0.9) and stab.tightening
    for _ in range(400):  # 0.12 s settle, then 1.48 s of relaxing: back at the touch grip
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.3) and stab.targets[1] == 0.0
    assert not stab.tightening
    for _ in range(25):  # a new slip from the floor: tighten again
        stab.update(True, 0.004)
    for _ in range(30 + 50):  # settle, then relax 50 periods: -0.1 rad
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.8)
    stab.update(True, 0.004)  # slip returns at 0.8 rad; a one-sample call moves no floor
    assert stab.floor[0] == pytest.approx(0.3)
    for _ in range(4):  # called for 20 ms: the floor rises to 0.8 + 0.05 rad
        stab.update(True, 0.004)
    assert stab.floor[0] == pytest.approx(0.85) and stab.floor[2] == pytest.approx(0.85)
    for _ in range(500):
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.85) and stab.targets[2] == pytest.approx(0.85)
    # while the arm moves it waits; the default relaxes 2 rad in under 1.8 s (0.5 rad/s: 4 s)
    fast = MinimalForceStabiliser(  # the default relaxing (no squeeze cap: 2 rad past touch)
        StabiliserConfig(min_tighten_s=0.0, max_squeeze_rad=0.0)
    )
    fast.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(84):  # +2 rad
        fast.update(True, 0.004)
    for _ in range(200):
        fast.update(False, 0.004, arm_moving=True)
    assert fast.targets[0] == pytest.approx(0.3 + 84 * 0.024)
    # waiting to relax is a grip change (Tightened) but no step: the detector's efference
    # copy says "no step", as the recordings it learned from do
    assert fast.tightening and not fast.stepping
    fast.update(True, 0.004, arm_moving=True)
    assert fast.stepping
    for _ in range(30 + 450):
        fast.update(False, 0.004)
    assert fast.targets[0] == pytest.approx(0.3)
    # a finger at its motor's load limit is not tightened further (no wind-up)
    before = fast.targets.copy()
    fast.update(True, 0.004, motor_load_n=np.array([150.0, 0.0, 20.0]))
    assert fast.targets[0] == before[0] and fast.targets[2] == pytest.approx(before[2] + 0.024)


def test_stabiliser_feed_forward_raises_the_grip_while_the_arm_moves_and_gives_it_back():
    """Margin 0.2 rad at 2.5 rad/s while the arm moves (80 ms to put on), given back at
    0.5 rad/s once it is still (0.4 s); a slip with the arm still keeps what is on."""
    cfg = StabiliserConfig(
        motion_margin_rad=0.2, motion_ramp_rad_s=2.5, relax_rate_rad_s=0.5, min_tighten_s=0.0
    )
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    out = [stab.update(False, 0.004, arm_moving=True)[0] for _ in range(30)]
    assert out[9] == pytest.approx(0.3 + 10 * 0.01) and out[-1] == pytest.approx(0.5)
    assert stab.targets[0] == pytest.approx(0.3)  # the rule's own target is unchanged
    assert stab.stepping is False and stab.tightening is False  # on, no longer changing
    held = [stab.update(False, 0.004)[0] for _ in range(50)]
    assert held[-1] == pytest.approx(0.5 - 50 * 0.002) and stab.stepping
    assert stab.update(True, 0.004)[0] == pytest.approx(0.4 + 0.024)  # slip: folded in
    later = [stab.update(False, 0.004)[0] for _ in range(600)]
    assert later[-1] == pytest.approx(0.3)  # relaxed back to the floor, no margin left
    burst = MinimalForceStabiliser(StabiliserConfig(min_tighten_s=0.012))
    burst.reset(np.array([0.3, 0.0, 0.3]))
    steps = [burst.update(s, 0.004)[0] for s in (True, False, False, False, True, False)]
    assert np.allclose(np.diff([0.3, *steps]), [0.024, 0.024, 0.024, 0, 0.024, 0.024])
    moving_only = MinimalForceStabiliser(
        StabiliserConfig(min_tighten_s=0.012, min_tighten_in_motion=True)
    )
    moving_only.reset(np.array([0.3, 0.0, 0.3]))
    still = [moving_only.update(s, 0.004)[0] for s in (True, False, False)]
    moving = [moving_only.update(s, 0.004, arm_moving=True)[0] for s in (True, False, False)]
    assert np.allclose(np.diff([0.3, *still, *moving]), [0.024, 0, 0, 0.024, 0.024, 0.024])
    heavy = MinimalForceStabiliser(StabiliserConfig(motion_margin_share=0.5, min_tighten_s=0.0))
    heavy.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(25):  # a caught slip: +0.6 rad above touch
        heavy.update(True, 0.004)
    moved = [heavy.update(False, 0.004, arm_moving=True)[0] for _ in range(100)]
    assert moved[-1] == pytest.approx(0.9 + 0.5 * 0.6)


def test_mlp_detector_learns_what_a_linear_model_cannot_and_round_trips(tmp_path):
    rng = np.random.default_rng(1)
    x = rng.standard_normal((3000, 43))
    y = (x[:, 0] * x[:, 1]) > 0  # XOR-like: no linear boundary
    _, _, auc_lin = roc_curve(train_logistic(x, y).logit(x), y)
    mlp = train_mlp(x, y, hidden=16, epochs=300)
    _, _, auc_mlp = roc_curve(mlp.logit(x), y)
    assert auc_lin < 0.6 < 0.9 < auc_mlp
    back = LogisticModel.from_json(mlp.to_json(tmp_path / "mlp.json"))
    assert np.allclose(back.logit(x[:50]), mlp.logit(x[:50]))
    assert make_detector("mlp", model=back).update(np.zeros((3, 9))) in (True, False)


def _constant_motor_model(logit: float) -> LogisticModel:
    """A motor-set model whose log-odds of slip is ``logit`` whatever it sees."""
    from slipkit.hand.control.slip_detection import learned_feature_names

    names = learned_feature_names(4, "motor")
    n = len(names)
    return LogisticModel(
        np.zeros(n), np.ones(n), np.zeros(n), logit, 0.0, 4, names, None, None, "motor"
    )


def _gated_calls(gate: MotionGateConfig, moving: bool, acc_m_s2: float, n: int = 40) -> list[bool]:
    """The calls of a detector whose evidence is a constant 1.5 log-odds over threshold 0,
    the arm still or moving on a parabola of acceleration ``acc_m_s2`` along y."""
    det = LearnedDetector(_constant_motor_model(1.5), gate)
    calls = []
    for k in range(n):
        t = k * 0.004
        arm = np.array([0.0, 0.5 * acc_m_s2 * t * t, 0.0]) if moving else np.zeros(3)
        det.observe_context(np.zeros(3), moving, arm)
        calls.append(det.update(np.full((3, 9), 10.0), np.zeros(3)))
    return calls


def test_motion_gate_raises_the_threshold_by_what_the_arm_motion_can_explain():
    """Evidence 1.5 over threshold 0: called after the 3 confirming samples with the arm
    still; with the arm moving a margin of 1 still lets it through, a margin of 2 does not;
    a gain of 0.5 per m/s^2 holds it back at 4 m/s^2 (gate 2) but not at 2 m/s^2 (gate 1);
    4 extra confirming samples delay the call by 4 samples. A still arm is never gated."""
    still = _gated_calls(MotionGateConfig(margin=2.0), moving=False, acc_m_s2=0.0)
    assert still.index(True) == 2 and all(still[2:])
    assert any(_gated_calls(MotionGateConfig(margin=1.0), True, 0.0))
    assert not any(_gated_calls(MotionGateConfig(margin=2.0), True, 0.0))
    assert not any(_gated_calls(MotionGateConfig(acc_gain=0.5), True, 4.0)[3:])
    assert all(_gated_calls(MotionGateConfig(acc_gain=0.5), True, 2.0)[4:])
    late = _gated_calls(MotionGateConfig(extra_confirm_samples=4), True, 0.0)
    assert late.index(True) == 6
    with pytest.raises(ConfigError, match="margin"):
        MotionGateConfig(margin=-1.0)
    built = make_detector("mlp-motor", MotionGateConfig(margin=2.0), _constant_motor_model(1.5))
    assert built.gate.margin == 2.0 and built.threshold == 0.0


def _obs(pressure, t=0.0, arm_moving=False):
    z = np.zeros(3)
    return HandObservation(t, pressure, z, z, 0.0, z, 0.0, arm_moving, True)


def test_hold_controller_reports_slip_and_tightening_as_events():
    """A 6-count jump on one sensor (T = 3) is a slip: the action carries SlipDetected and
    Tightened, and the paper's grip adds one 0.02 rad step to both grasping fingers."""
    det = make_detector("threshold")
    ctrl = HoldController(det, make_grip("paper"))
    ctrl.reset(np.array([0.3, 0.0, 0.3]))
    base = np.array([10.0, 20, 30, 20, 10])
    quiet = ctrl.step(_obs(_frames(base, base)))
    assert quiet.events == () and quiet.command.motor_position_rad == (0.3, 0.0, 0.3)
    jump = base.copy()
    jump[2] += 6
    action = ctrl.step(_obs(_frames(jump, base), 0.004))
    slip = first_event(action.events, SlipDetected)
    assert slip is not None and slip.score == pytest.approx(6.0) and slip.time_s == 0.004
    assert action.has(Tightened)
    assert action.command.motor_position_rad == pytest.approx((0.32, 0.0, 0.32))
    assert ctrl.diagnostics().slip and ctrl.diagnostics().score == pytest.approx(6.0)


def test_a_slip_while_relaxing_retreats_to_the_grip_that_held():
    """relax_retreat: a one-sample call while relaxing climbs back, at 6 rad/s, to the grip
    the relaxing started from (0.9 rad), also after the call ends; without it the grip
    gains only that call's period (0.024 rad)."""
    end = {}
    for retreat in (False, True):
        stab = MinimalForceStabiliser(
            StabiliserConfig(
                relax_gain_per_s=0.0, min_tighten_s=0.0, relax_retreat="call" if retreat else "off"
            )
        )
        stab.reset(np.array([0.3, 0.0, 0.3]))
        for _ in range(25):  # a caught slip: +0.6 rad, to 0.9 rad
            stab.update(True, 0.004)
        for _ in range(30 + 100):  # settle 0.12 s, then relax 0.4 s at 0.5 rad/s: -0.2 rad
            stab.update(False, 0.004)
        assert stab.relaxing and stab.targets[0] == pytest.approx(0.7)
        stab.update(True, 0.004)  # the slip the relaxing started
        out = [stab.update(False, 0.004)[0] for _ in range(10)]
        end[retreat] = out
    assert end[False][-1] == pytest.approx(0.7 + 0.024)
    climb = np.diff([0.7 + 0.024, *end[True]])
    assert end[True][-1] == pytest.approx(0.9)  # back where it held, no further
    assert np.all(climb <= 0.024 + 1e-12) and np.all(climb >= 0.0)
    # "confirmed": a one-sample call does not retreat; a call lasting floor_confirm_s does
    stab = MinimalForceStabiliser(
        StabiliserConfig(relax_gain_per_s=0.0, min_tighten_s=0.0, relax_retreat="confirmed")
    )
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for slip in [True] * 25 + [False] * 130 + [True] + [False] * 10:
        stab.update(slip, 0.004)
    assert stab.targets[0] == pytest.approx(0.7 + 0.024)
    for _ in range(20 + 130):  # settled (with the 10 quiet ones), relaxed on to 0.464 rad
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.464)
    for slip in [True] * 5 + [False] * 20:  # called 20 ms: the floor rises, then the retreat
        stab.update(slip, 0.004)
    assert stab.floor[0] == pytest.approx(0.464 + 0.05)
    assert stab.targets[0] == pytest.approx(0.724)  # back to where this relaxing started


def test_a_retreat_window_goes_back_only_that_far():
    """retreat_window_s 0.1: a call after 0.4 s of relaxing at 0.5 rad/s (0.9 -> 0.7 rad)
    climbs back to the grip 0.1 s before the call (0.75 rad), not to 0.9; a call in a
    relaxing younger than the window goes back to where it started."""
    cfg = StabiliserConfig(
        relax_gain_per_s=0.0, min_tighten_s=0.0, relax_retreat="call", retreat_window_s=0.1
    )
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for slip in [True] * 25 + [False] * 130:  # caught at 0.9 rad, settled, relaxed to 0.7
        stab.update(slip, 0.004)
    assert stab.relaxing and stab.targets[0] == pytest.approx(0.7)
    stab.update(True, 0.004)
    for _ in range(10):
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.75)  # 25 periods of 0.002 rad back
    assert stab.targets[2] == pytest.approx(0.75)
    while not stab.relaxing:  # settled again
        stab.update(False, 0.004)
    for _ in range(20):  # 20 periods into the new relaxing (0.08 s, younger than 0.1 s)
        stab.update(False, 0.004)
    assert stab.relaxing and stab.targets[0] == pytest.approx(0.71)
    stab.update(True, 0.004)
    for _ in range(10):
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.75)  # where this (young) relaxing started


def test_max_squeeze_caps_the_tightening_past_the_touch_grip():
    """max_squeeze_rad 0.5 from a 0.3 rad touch grip: 1 s of slip calls (6 rad/s) stops at
    0.8 rad on each grasping finger, not at the motor's 6 rad; the relaxing then goes on
    from there and the retreat after a call comes back to the cap, no further; without the
    cap the same calls run to the motor limit."""
    cfg = StabiliserConfig(max_squeeze_rad=0.5, squeeze_lift_s=0.0, relax_gain_per_s=0.0)
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(250):
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(0.8) and stab.targets[2] == pytest.approx(0.8)
    assert stab.targets[1] == 0.0  # not a grasping finger
    while not stab.relaxing:
        stab.update(False, 0.004)
    for _ in range(50):  # 0.2 s at 0.5 rad/s: 0.1 rad down
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.7)
    stab.update(True, 0.004)
    for _ in range(100):
        stab.update(False, 0.004)
    assert stab.targets[0] <= 0.8 + 1e-12
    free = MinimalForceStabiliser(StabiliserConfig(max_squeeze_rad=0.0))
    free.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(250):
        free.update(True, 0.004)
    assert free.targets[0] == pytest.approx(6.0)


def test_a_slip_called_on_at_the_squeeze_cap_lifts_it():
    """max_squeeze_rad 0.5, squeeze_lift_s 0.02 from a 0.3 rad touch grip: a call that goes
    on at the 0.8 rad cap for 5 periods lifts the cap to 1.3 rad and the grip follows (and
    lifts it again if it goes on there); a call that breaks every other period at the cap
    never lifts it; once relaxed below 0.8 rad the cap is back at 0.8; squeeze_lift_rad
    0.25 lifts it by 0.25 rad instead."""
    cfg = StabiliserConfig(max_squeeze_rad=0.5, squeeze_lift_s=0.02, min_tighten_s=0.0)
    flicker = MinimalForceStabiliser(cfg)
    flicker.reset(np.array([0.3, 0.0, 0.3]))
    for k in range(400):
        flicker.update(k % 2 == 0, 0.004)
    assert flicker.targets[0] == pytest.approx(0.8)
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(24):  # 21 periods of 0.024 rad reach the cap, 4 periods called at it
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(0.8)  # not lifted yet
    for _ in range(25):  # lifted at the 5th period at the cap; 21 periods up to 1.3 rad
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(1.3) and stab.targets[2] == pytest.approx(1.3)
    while stab.targets[0] >= 0.8 - 1e-9:  # settle and relax below the first cap
        stab.update(False, 0.004)
    low = stab.targets[0]
    n = int(np.ceil((0.8 - low) / 0.024)) + 3  # up to the cap, then 4 periods at it
    for _ in range(n):
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(0.8)  # the first cap is back
    finer = MinimalForceStabiliser(
        StabiliserConfig(
            max_squeeze_rad=0.5, squeeze_lift_s=0.02, squeeze_lift_rad=0.25, min_tighten_s=0.0
        )
    )
    finer.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(25 + 11 + 4):  # lifted once by 0.25 rad: 11 periods up to 1.05, 4 at it
        finer.update(True, 0.004)
    assert finer.targets[0] == pytest.approx(1.05)


def test_cap_at_rest_takes_a_lifted_cap_back_once_the_arm_stops():
    """cap_at_rest, max_squeeze_rad 0.5, squeeze_lift_s 0.02 from a 0.3 rad touch grip: a
    call that goes on while the arm moves lifts the cap and the grip climbs to 1.3 rad. Once
    the arm is still, calls that flicker every other period neither tighten it nor send it
    anywhere (the default: they keep it at 1.3 rad or above); quiet for settle_s (30
    periods), it comes down at come_down_rad_s (0.008 rad a period) to the first cap, 0.8
    rad, and relaxes on from there. A call at rest that goes on for 5 periods lifts the cap
    again and the rule tightens once more."""
    base = dict(max_squeeze_rad=0.5, squeeze_lift_s=0.02, min_tighten_s=0.0)
    rest_cfg = StabiliserConfig(**base, cap_at_rest=True, come_down_rad_s=2.0)
    rest, kept, again = (
        MinimalForceStabiliser(c) for c in (rest_cfg, StabiliserConfig(**base), rest_cfg)
    )
    for stab in (rest, kept, again):
        stab.reset(np.array([0.3, 0.0, 0.3]))
        for _ in range(49):  # up to the cap, lifted, up to 1.3 rad, with the arm moving
            stab.update(True, 0.004, arm_moving=True)
        assert stab.targets[0] == pytest.approx(1.3)
    for k in range(100):  # the arm still, flickering calls
        rest.update(k % 2 == 0, 0.004)
        kept.update(k % 2 == 0, 0.004)
    assert rest.targets[0] == pytest.approx(1.3) and kept.targets[0] >= 1.3
    assert np.all(rest.floor[[0, 2]] <= 0.8 + 1e-12)
    for _ in range(58):  # quiet (the last flicker was quiet): settled after 29, 30 steps down
        rest.update(False, 0.004)
    assert rest.targets[0] == pytest.approx(1.3 - 30 * 0.008)
    for _ in range(33):  # 63 steps: at the first cap, no further
        rest.update(False, 0.004)
    assert rest.targets[0] == pytest.approx(0.8) and rest.targets[2] == pytest.approx(0.8)
    for _ in range(2):  # relaxing from the cap on
        rest.update(False, 0.004)
    assert rest.relaxing and rest.targets[0] < 0.8
    for _ in range(4):  # called at rest for 4 periods: paused, not lifted
        again.update(True, 0.004)
    assert again.targets[0] == pytest.approx(1.3)
    for _ in range(12):  # lifted at the 5th (back to 1.3 rad), and again 5 periods later
        again.update(True, 0.004)
    assert again.targets[0] > 1.3 + 0.02


def _at_rest_cap(**kw):
    """A stabiliser at a 0.3 rad touch grip, cap 0.5 rad past it (at 0.8 rad), least
    tightening 0, the given options."""
    cfg = dict(max_squeeze_rad=0.5, squeeze_lift_s=0.02, min_tighten_s=0.0)
    stab = MinimalForceStabiliser(StabiliserConfig(**{**cfg, **kw}))
    stab.reset(np.array([0.3, 0.0, 0.3]))
    return stab


def test_rest_lift_s_makes_a_lift_at_rest_wait_for_a_longer_call():
    """A call goes on from the touch grip: 21 periods (6 rad/s) up to the 0.8 rad cap. With
    the arm still, squeeze_lift_s (5 periods) lifts it by period 30; rest_lift_s 0.06 (15
    periods) keeps it at 0.8 rad until about period 36; with the arm moving rest_lift_s
    does not apply."""
    default, late, moving = (
        _at_rest_cap(),
        _at_rest_cap(rest_lift_s=0.06),
        _at_rest_cap(rest_lift_s=0.06),
    )
    for _ in range(30):
        default.update(True, 0.004)
        late.update(True, 0.004)
        moving.update(True, 0.004, arm_moving=True)
    assert default.targets[0] > 0.8 + 0.02 and moving.targets[0] > 0.8 + 0.02
    assert late.targets[0] == pytest.approx(0.8)
    for _ in range(10):
        late.update(True, 0.004)
    assert late.targets[0] > 0.8 + 0.02


def test_come_down_pause_false_brings_a_lifted_grip_down_through_calls():
    """Lifted in motion to 1.3 rad (as in the cap_at_rest test); at rest, calls that flicker
    every other period keep the default's grip at 1.3 rad (they pause the coming down),
    while with come_down_pause off it comes down at 0.008 rad a period to the 0.8 rad cap
    (63 periods) and stays there (the calls cannot tighten past the cap)."""
    paused, through = _at_rest_cap(), _at_rest_cap(come_down_pause=False)
    for stab in (paused, through):
        for _ in range(49):
            stab.update(True, 0.004, arm_moving=True)
        assert stab.targets[0] == pytest.approx(1.3)
    for k in range(40):
        paused.update(k % 2 == 0, 0.004)
        through.update(k % 2 == 0, 0.004)
    assert paused.targets[0] == pytest.approx(1.3)
    assert through.targets[0] == pytest.approx(1.3 - 40 * 0.008)
    for k in range(60):
        through.update(k % 2 == 0, 0.004)
    assert through.targets[0] == pytest.approx(0.8) and through.targets[2] == pytest.approx(0.8)


def test_rest_squeeze_rad_is_the_cap_once_the_arm_is_still():
    """rest_squeeze_rad 0.2, no lift: a call in motion tightens to the 0.8 rad cap; once the
    arm is still the grip comes down to 0.5 rad (touch + 0.2) under calls that go on and
    goes no higher; when the arm moves again the calls tighten it back to 0.8 rad."""
    stab = _at_rest_cap(rest_squeeze_rad=0.2, come_down_pause=False, squeeze_lift_s=0.0)
    for _ in range(30):
        stab.update(True, 0.004, arm_moving=True)
    assert stab.targets[0] == pytest.approx(0.8)
    for _ in range(50):
        stab.update(True, 0.004)
    assert stab.targets[0] == pytest.approx(0.5) and stab.targets[2] == pytest.approx(0.5)
    for _ in range(20):
        stab.update(True, 0.004, arm_moving=True)
    assert stab.targets[0] == pytest.approx(0.8)


def test_cap_probe_lowers_a_cap_that_short_calls_neither_stop_nor_lift():
    """cap_probe_s 0.02 (5 short calls), cap_probe_burst_s 0.01, steps of 0.1 rad down to
    0.2 rad past touch. At the 0.8 rad cap with the arm still, one-period calls every other
    period lower the cap step by step and the grip comes down to 0.5 rad; a call that goes
    on for squeeze_lift_s (5 periods) there raises the cap back a step (0.6 rad) and ends
    the lowering: the short calls after it tighten to 0.6 rad and no lower. Three-period
    calls (a load that needs the grip) never lower it."""
    kw = dict(cap_probe_s=0.02, cap_probe_burst_s=0.01, cap_probe_rad=0.1)
    kw.update(cap_probe_min_rad=0.2, come_down_pause=False)
    short, long_ = _at_rest_cap(**kw), _at_rest_cap(**kw)
    for stab in (short, long_):
        for _ in range(21):
            stab.update(True, 0.004)
        assert stab.targets[0] == pytest.approx(0.8)
    for k in range(100):
        short.update(k % 2 == 0, 0.004)
        long_.update(k % 4 != 3, 0.004)
    assert short.targets[0] == pytest.approx(0.5) and short.targets[2] == pytest.approx(0.5)
    assert long_.targets[0] == pytest.approx(0.8)
    for _ in range(8):  # sustained: raised back to 0.6 at the 5th period, tightening to it
        short.update(True, 0.004)
    assert 0.5 < short.targets[0] <= 0.6 + 1e-12
    for k in range(100):
        short.update(k % 2 == 0, 0.004)
    assert short.targets[0] == pytest.approx(0.6)


def test_relaxing_lowers_the_detectors_bar_for_a_call_with_the_arm_still():
    """relax_threshold_scale 0.5: while the rule relaxes (arm still) a 4-count jump (T = 6)
    is called; the same jump while holding, or while relaxing waits for the arm, is not."""

    def jump_called(stab, moving):
        ctrl = HoldController(make_detector("threshold", threshold=6.0), stab)
        ctrl._targets = stab.targets.copy()
        base = np.array([10.0, 20, 30, 20, 10])
        ctrl.detector.reset()
        ctrl.step(_obs(_frames(base, base), 0.0, moving))
        jump = base.copy()
        jump[2] += 4
        return ctrl.step(_obs(_frames(jump, base), 0.004, moving)).has(SlipDetected)

    cfg = StabiliserConfig(relax_gain_per_s=0.0, min_tighten_s=0.0, relax_threshold_scale=0.5)
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    assert not jump_called(stab, False)  # holding at the floor: the detector's own bar
    for _ in range(25):
        stab.update(True, 0.004)
    for _ in range(35):  # settled and relaxing
        stab.update(False, 0.004)
    assert stab.relaxing and stab.call_threshold(6.0) == pytest.approx(3.0)
    assert not jump_called(stab, True)  # the arm moves: relaxing waits, the full bar
    assert jump_called(stab, False)


def test_long_features_tell_a_slip_that_moves_on_from_a_wobble_that_comes_back(tmp_path):
    """motor-long: over 100 ms (25 samples) a contact whose centroid walks 2 pitches along
    the row travels ~2 pitches; one that swings out by 1 pitch and back travels ~0; the
    finger's motor travel is read in centi-radians. A motor-long model round-trips and its
    detector runs."""
    from slipkit.hand.control.slip_detection import LearnedFeatures, learned_feature_names

    def travel(offsets, motor_step=0.0):
        feats = LearnedFeatures(4, feature_set="motor-long")
        for k, off in enumerate(offsets):
            p = np.zeros((3, 9))
            for f in (0, 2):
                p[f, :5] = 40.0 * np.exp(-0.5 * ((np.arange(5) - 1.0 - off) / 0.7) ** 2)
            out = feats.update(p, False, np.full(3, 5.0), np.full(3, k * motor_step))
        names = learned_feature_names(4, "motor-long")
        return dict(zip(names, out, strict=True))

    walk = travel(np.linspace(0.0, 2.0, 26))
    wobble = travel(np.sin(np.linspace(0.0, 2 * np.pi, 26)), motor_step=0.001)
    assert 1.7 < walk["centroid_travel.f0"] < 2.1 and 1.7 < walk["centroid_travel.f1"] < 2.1
    assert abs(wobble["centroid_travel.f0"]) < 0.05
    assert wobble["motor_travel.f1"] == pytest.approx(2.5)  # 25 x 0.001 rad
    names = learned_feature_names(4, "motor-long")
    n = len(names)
    assert n == len(learned_feature_names(4, "motor")) + 6
    model = LogisticModel(
        np.zeros(n), np.ones(n), np.zeros(n), 0.5, 0.0, 4, names, None, None, "motor-long"
    )
    back = LogisticModel.from_json(model.to_json(tmp_path / "long.json"))
    assert back.feature_set == "motor-long"
    det = make_detector("mlp-motor", model=back)
    calls = [det.update(np.full((3, 9), 10.0), np.zeros(3)) for _ in range(4)]
    assert calls == [False, False, True, True]  # 0.5 log-odds over 0, confirmed over 3


def test_stepped_relaxing_listens_after_each_step_and_retreats_one_step():
    """relax_mode "steps": after a caught slip (0.3 -> 0.9 rad) and the settle time, the grip
    steps down by a quarter of its excess above the floor (0.6 -> 0.15 rad, to 0.75 rad) at
    2 rad/s, then holds still 60 ms; the relaxing's lower bar applies only 20 ms into a
    pause. A call in the second pause goes back to the grip that held through the first
    (0.75 rad), not to where the relaxing started (0.9 rad)."""
    cfg = StabiliserConfig(relax_mode="steps", min_tighten_s=0.0)
    stab = MinimalForceStabiliser(cfg)
    stab.reset(np.array([0.3, 0.0, 0.3]))
    for _ in range(25):
        stab.update(True, 0.004)
    for _ in range(30):  # settle 0.12 s
        stab.update(False, 0.004)
    assert stab.relaxing
    outs, listening = [], []
    for _ in range(19 + 14):  # the first step (0.15 rad at 0.008 rad per period), its pause
        outs.append(stab.update(False, 0.004)[0])
        listening.append(stab.listening)
    steps = -np.diff([0.9, *outs])
    assert np.all(steps <= 0.008 + 1e-12)
    assert outs[18] == pytest.approx(0.75) and outs[-1] == pytest.approx(0.75)
    assert not any(listening[:19])  # stepping: the detector's own bar
    assert not any(listening[19:23]) and all(listening[23:])  # 20 ms into the pause
    assert stab.call_threshold(3.0) == pytest.approx(3.0 * cfg.relax_threshold_scale)
    stab.update(False, 0.004)  # 60 ms: the second step starts (0.45 rad excess: 0.1125)
    assert stab.targets[0] < 0.75 and stab.call_threshold(3.0) == 3.0
    while stab._step_goal is not None:  # noqa: SLF001 - to the step's end
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.75 - 0.1125)
    for _ in range(6):
        stab.update(False, 0.004)
    stab.update(True, 0.004)  # a slip the step started, called in its pause
    for _ in range(20):
        stab.update(False, 0.004)
    assert stab.targets[0] == pytest.approx(0.75)  # back one step, to the grip that held
