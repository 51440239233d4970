"""Pivot controllers: the protocol and the look-ahead rules, with fake observations
(no MuJoCo), plus the look-ahead calibration on synthetic trials."""

import dataclasses
import math
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.control import Action, Done, Fault
from slipkit.pivot.control.baselines import OpenLoopTiming, ReactiveClose
from slipkit.pivot.control.catalog import CONTROLLER_NAMES, CONTROLLERS, ControllerSpec
from slipkit.pivot.control.corrective import CorrectiveConfig, CorrectiveLookahead
from slipkit.pivot.control.estimation import (
    StripeTemplateMatcher,
    TactileAngleTracker,
    TrackingFilter,
    taxel_coordinates_mm,
)
from slipkit.pivot.control.lookahead import (
    AdaptiveLookahead,
    FixedLookahead,
    LookaheadFit,
    fit_lookahead,
    predicted_crossing_step,
)
from slipkit.pivot.control.protocol import (
    CorrectionStarted,
    Opened,
    PivotDiagnostics,
    PivotProtocol,
    Reclosed,
    SlipDetected,
    ToolTurned,
)


def stripe_image(theta_rel_deg, force_kpa=50.0, width_mm=12.0):
    """A 4x7 image pair of a bar footprint at theta_rel (tool frame)."""
    along, across = taxel_coordinates_mm(7, 4, 5.0)
    t = math.radians(theta_rel_deg)
    dist = along * math.cos(t) - across * math.sin(t)
    img = np.clip(1.0 - (np.abs(dist) - width_mm / 2) / 5.0, 0.0, 1.0) * force_kpa
    return np.stack([img, img])


@dataclass
class FakeObs:
    time_s: float
    taxels_kpa: np.ndarray
    dynamic: np.ndarray
    ee_angle_deg: float
    grip_closing: float


class RampModel:
    """Predicts the angle moving on at a constant speed from the current image's angle."""

    def __init__(self, speed_deg_per_step):
        self.speed = speed_deg_per_step
        self.angle = 10.0

    def predict(self, x):
        return self.angle + self.speed * np.arange(1, 21)


def _drive(controller, angles, pressure=50.0, model=None, actions=None):
    controller.reset(target_deg=90.0, initial_deg=10.0, open_position=210)
    commands = []
    for k, ang in enumerate(angles):
        if model is not None:
            model.angle = ang
        obs = FakeObs(
            0.01 * k,
            stripe_image(ang - 10.0, pressure if k < 25 else pressure * 0.2),
            np.zeros(2),
            10.0,
            207.0,
        )
        action = controller.step(obs)
        assert isinstance(action, Action)
        if actions is not None:
            actions.append(action)
        commands.append(action.command)
    return commands


def _drive_touch_opening(controller, angles, actions):
    """Like _drive, without a preset opening: the controller searches by touch."""
    controller.reset(target_deg=90.0, initial_deg=10.0)
    for k, ang in enumerate(angles):
        obs = FakeObs(0.01 * k, stripe_image(ang - 10.0, 50.0), np.zeros(2), 10.0, 207.0)
        actions.append(controller.step(obs))


def test_the_opening_is_found_by_touch_and_steps_back_when_the_turn_starts():
    c = ReactiveClose(PivotProtocol(hold_s=0.2))
    actions = []
    # no turn for 0.6 s after the hold, then the bar turns at 1 deg per frame
    angles = np.concatenate([np.full(80, 10.0), 10.0 + np.arange(1, 101)])
    _drive_touch_opening(c, angles, actions)
    cmds = [a.command for a in actions]
    assert all(x is None for x in cmds[:20])
    # the search starts at the hold (contact 207 + 37.5 counts) and the offset beyond the
    # contact decays by exp(-t / 0.25 s) while touch sees no turn
    assert cmds[20] == round(207 + 37.5)
    search = [(k, x) for k, x in enumerate(cmds[20:80], 20) if x is not None]
    offsets = np.array([x - 207 for _, x in search], float)
    assert np.all(np.diff(offsets) < 0)
    k, x = search[-1]
    assert x - 207 == pytest.approx(37.5 * math.exp(-(k - 20) * 0.01 / 0.25), abs=0.51)
    (detected,) = [e for a in actions for e in a.events if isinstance(e, SlipDetected)]
    # seen once the median of five frames turned 1.5 deg: the grip steps back, at most one
    # count looser than before the turn (the touch filter follows this synthetic step's
    # onset, whose first frames are ambiguous even to the raw match, within three frames)
    assert 0.81 <= detected.time_s <= 0.88 and detected.position >= search[-1][1] - 1
    after = [x for x in cmds[int(round(detected.time_s * 100)) + 1 :] if x is not None]
    # no more loosening while it turns: the grip grows with the gravity torque, sin(angle) /
    # sin(angle at detection), up to 3x (at 90 deg the ratio is past 3); then the re-close
    assert after[-1] == 255 and np.all(np.diff(after) >= 0) and after[0] >= detected.position
    assert after[-2] - 207 == pytest.approx(3.0 * (detected.position - 207), abs=3.1)


def test_reactive_closes_when_touch_reaches_the_target():
    c = ReactiveClose(PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 150, 60)])
    cmds = _drive(c, angles)
    k = cmds.index(255)
    assert abs(angles[k] - 90.0) < 4.0
    assert abs(c.diagnostics().angle_at_close_deg - 90.0) < 4.0


def test_fixed_lookahead_closes_early_by_the_lookahead():
    model = RampModel(2.0)  # 2 deg per step
    c = FixedLookahead(model, lookahead_steps=10, protocol=PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 150, 71)])  # 2 deg per step
    cmds = _drive(c, angles, model=model)
    k = cmds.index(255)
    assert abs(angles[k] - 70.0) < 2.1  # 10 steps x 2 deg before the target


def test_adaptive_lookahead_uses_speed_and_delay():
    fit = LookaheadFit(
        intercept_steps=4.0,
        slope_steps_per_deg_s=0.02,
        fixed_steps=6.0,
        n_trials=10,
        delay_steps_per_s=100.0,
        mean_delay_s=0.05,
    )
    assert fit.steps(100.0) == pytest.approx(6.0)
    assert fit.steps(100.0, delay_s=0.07) == pytest.approx(8.0)
    model = RampModel(2.0)
    c = AdaptiveLookahead(model, fit, PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 150, 71)])
    cmds = _drive(c, angles, model=model)
    k = cmds.index(255)
    # 200 deg/s predicted, delay measured 0.15 s after opening -> 4 + 4 + 10 = 18 steps
    delay = c.diagnostics().response_delay_s
    assert abs(angles[k] - (90.0 - 2.0 * min(fit.steps(200.0, delay), 40))) < 2.1


def test_open_loop_closes_at_the_learned_time():
    c = OpenLoopTiming([40.0, 90.0, 140.0], [0.5, 0.8, 1.0], PivotProtocol(hold_s=0.1))
    assert c.close_time_s(90.0) == pytest.approx(0.8)
    cmds = _drive(c, np.linspace(10, 200, 150))
    assert cmds.index(255) == 10 + 80


def test_crossing_step_interpolates():
    v = np.array([10.0, 20.0, 30.0, 40.0])
    assert predicted_crossing_step(v, 25.0) == pytest.approx(2.5)
    assert predicted_crossing_step(v, 5.0) == 1.0
    assert math.isinf(predicted_crossing_step(v, 50.0))


def test_fit_lookahead_recovers_a_known_latency_model():
    rng = np.random.default_rng(0)
    records = []
    for _ in range(60):
        speed = rng.uniform(80, 350)  # deg/s
        delay = rng.uniform(0.03, 0.07)
        k_true = 3.0 + 0.01 * speed + 100.0 * (delay - 0.05)
        v = 50.0 + speed * 0.01 * np.arange(1, 21)
        final = 50.0 + speed * 0.01 * k_true + rng.normal(0, 0.2)
        records.append((v, final, delay))
    fit = fit_lookahead(records)
    assert fit.slope_steps_per_deg_s == pytest.approx(0.01, abs=0.002)
    assert fit.delay_steps_per_s == pytest.approx(100.0, rel=0.1)
    assert fit.steps(200.0, 0.05) == pytest.approx(5.0, abs=0.3)


def test_controllers_import_neither_mujoco_nor_torch():
    code = (
        "import sys, slipkit.pivot.control.catalog, slipkit.pivot.interface;"
        "sys.exit(bool({'mujoco', 'torch'} & set(sys.modules)))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ----------------------------------------------------------------------------- corrective


class _Obs:
    """Only the observation's fields: the controller cannot reach anything else."""

    __slots__ = ("time_s", "taxels_kpa", "dynamic", "ee_angle_deg", "grip_closing")

    def __init__(self, time_s, taxels_kpa, grip_closing):
        self.time_s = time_s
        self.taxels_kpa = taxels_kpa
        self.dynamic = np.zeros(2)
        self.ee_angle_deg = 10.0
        self.grip_closing = grip_closing


def test_corrective_config_errors_name_the_field_and_range():
    with pytest.raises(ConfigError, match=r"margin_deg = -1.*\[0, 60\] deg"):
        CorrectiveConfig(margin_deg=-1.0)
    with pytest.raises(ConfigError, match="max_corrections"):
        CorrectiveConfig(max_corrections=11)
    with pytest.raises(ConfigError, match="max_settle_s"):
        CorrectiveConfig(min_settle_s=0.5, max_settle_s=0.4)


class TouchModel:
    """A touch-only predictor: angle of the image's stripe, extrapolated at the speed of
    the last 5 frames (what a DPM learns, without its errors)."""

    def __init__(self):
        self.matcher = StripeTemplateMatcher()
        self.hist = []

    def predict(self, x):
        rel, _ = self.matcher.match(x[:56].reshape(2, 7, 4))
        a = rel + x[58]
        if self.hist:
            a = self.hist[-1] + ((a - self.hist[-1] + 90.0) % 180.0) - 90.0
        self.hist.append(a)
        h = self.hist[-6:]
        speed = (h[-1] - h[0]) / max(len(h) - 1, 1)
        return (a + speed * np.arange(1, 21)).astype(np.float32)


class ToyPivot:
    """A bar pivoting in a compliant grip, a few lines of physics (no MuJoCo):
    grip force = servo stiffness x (commanded closing - contact) with the command acting
    after a latency and the servo reference moving at finger speed; Coulomb friction
    torque = mu_r x force against the gravity torque G sin(theta); the touch image is the
    bar's stripe at the true angle plus a fixed touch bias, seen one frame late."""

    def __init__(self, rng, bias_deg=0.0):
        self.theta, self.omega = 10.0, 0.0
        self.contact, self.ref = 200.0, 237.0  # counts; 37 counts = 25 N hold
        self.k = 2000.0 * 85.0 / 255.0 * 1e-3  # N per count
        self.speed = 150.0 / (85.0 / 255.0)  # counts per s (Robotiq full speed)
        self.target = self.ref
        self.latency = rng.uniform(0.005, 0.02)
        self.mu_r, self.g_torque, self.inertia = 0.2, 1.0, 0.06  # N m / N, N m, kg m^2
        self.bias = bias_deg
        self.ee, self.ee_target = 10.0, 10.0  # the end-effector angle a and its set point
        self.pending, self.t = [], 0.0
        self.seen = [self._image()]

    def _force(self):
        return max(self.k * (self.ref - self.contact), 0.0)

    def _image(self):
        return stripe_image(self.theta + self.bias - self.ee, min(5.0 * self._force(), 200.0) + 5.0)

    def obs(self):
        o = _Obs(round(self.t, 5), self.seen[0], self.contact)
        o.ee_angle_deg = self.ee
        return o

    def step(self, cmd, ee_deg=None):
        if cmd is not None:
            self.pending.append((self.t + self.latency, cmd))
        if ee_deg is not None:
            self.ee_target = ee_deg
        for _ in range(10):  # 1 ms sub-steps
            # the wrist (180 deg/s at most): a bar at rest in the grip turns with it
            turn = float(np.clip(self.ee_target - self.ee, -0.18, 0.18))
            self.ee += turn
            if self.omega <= 1e-9:
                self.theta += turn
            while self.pending and self.pending[0][0] <= self.t + 1e-12:
                self.target = self.pending.pop(0)[1]
            d = self.target - self.ref
            self.ref += float(np.clip(d, -self.speed * 1e-3, self.speed * 1e-3))
            grav = self.g_torque * math.sin(math.radians(self.theta))
            fric = self.mu_r * self._force()
            if self.omega > 1e-9:
                acc = (grav - fric) / self.inertia
                self.omega = max(self.omega + acc * 1e-3, 0.0)
            elif grav > fric:
                self.omega = (grav - fric) / self.inertia * 1e-3
            self.theta += math.degrees(self.omega * 1e-3)
            self.t += 1e-3
        self.seen = [*self.seen, self._image()][-2:]


def _toy_trial(controller, seed, target, bias_deg=0.0, steps=700):
    plant = ToyPivot(np.random.default_rng(seed), bias_deg)
    controller.reset(target, initial_deg=10.0, open_position=201)
    for _ in range(steps):
        a = controller.step(plant.obs())
        turned = [e.ee_angle_deg for e in a.events if isinstance(e, ToolTurned)]
        plant.step(a.command, turned[-1] if turned else None)
    return plant.theta, controller


#: the corrective controller's slip control alone (no wrist recovery)
SLIP_ONLY = {"wrist_recovery": False}


def _toy_fit():
    # a look-ahead that covers the toy's latencies: one frame of sensing, the command
    # latency, the fingers' travel and the braking
    return LookaheadFit(
        intercept_steps=4.0, slope_steps_per_deg_s=0.03, fixed_steps=6.0, n_trials=0
    )


def test_corrective_never_corrects_after_an_overshoot():
    # no look-ahead, no margin: stage 1 re-closes as the bar reaches the target and the
    # braking (latency + finger travel + deceleration) carries it past
    fit = dataclasses.replace(_toy_fit(), intercept_steps=0.0)
    cfg = CorrectiveConfig(margin_deg=0.0, margin_steps=0.0, **SLIP_ONLY)
    c = CorrectiveLookahead(TouchModel(), fit, cfg)
    final, c = _toy_trial(c, 0, 90.0)
    d = c.diagnostics()
    assert final > 90.0 + 2.0 and d.rest_estimates_deg[0] > 90.0
    assert d.corrections == 0 and d.phase == "done" and d.wrist_turns == 0


def test_the_wrist_recovery_turns_an_overshoot_back_and_holds_the_grip():
    # the same overshoot: slip control cannot turn the bar back (gravity turns one way);
    # the wrist does, by what touch says the bar is past, with the grip closed
    fit = dataclasses.replace(_toy_fit(), intercept_steps=0.0)
    cfg = CorrectiveConfig(margin_deg=0.0, margin_steps=0.0)
    plant = ToyPivot(np.random.default_rng(0), 0.0)
    c = CorrectiveLookahead(TouchModel(), fit, cfg)
    c.reset(90.0, initial_deg=10.0, open_position=201)
    events, grips, theta_at_turn = [], [], None
    for _ in range(900):
        a = c.step(plant.obs())
        events.extend(a.events)
        turned = [e.ee_angle_deg for e in a.events if isinstance(e, ToolTurned)]
        if turned:
            grips.append(a.command)
            theta_at_turn = plant.theta if theta_at_turn is None else theta_at_turn
        plant.step(a.command, turned[-1] if turned else None)
    d = c.diagnostics()
    assert theta_at_turn > 90.0 + 2.0  # where slip control ended
    assert d.wrist_turns >= 1 and d.wrist_turn_deg < -2.0 and plant.ee < 10.0 - 2.0
    assert abs(plant.theta - 90.0) <= cfg.wrist_tolerance_deg
    assert set(grips) == {PivotProtocol().close_position}  # closed all through the turn
    set_points = [e.ee_angle_deg for e in events if isinstance(e, ToolTurned)]
    steps = np.abs(np.diff(set_points))
    assert steps.max() <= cfg.wrist_speed_deg_s * 0.01 + 1e-9  # the set point's speed
    assert d.phase == "done" and type(events[-1]) is Done


def test_the_wrist_recovery_stays_within_its_budget():
    # stage 1 aims 30 deg short and no slip correction follows: the turn is capped at
    # max_wrist_deg, and once that is spent there is no second turn
    fit = dataclasses.replace(_toy_fit(), intercept_steps=0.0)
    cfg = CorrectiveConfig(max_wrist_deg=15.0, max_corrections=0, margin_deg=30.0)
    final, c = _toy_trial(CorrectiveLookahead(TouchModel(), fit, cfg), 0, 120.0, steps=900)
    d = c.diagnostics()
    assert final < 120.0 - 10.0
    assert d.wrist_turns == 1 and d.wrist_turn_deg == pytest.approx(15.0)
    assert d.phase == "done"


def test_corrective_lands_closer_than_a_single_stage():
    errs_one, errs_two, corrections = [], [], []
    for seed in range(3):
        for target in (60.0, 120.0):
            one, _ = _toy_trial(AdaptiveLookahead(TouchModel(), _toy_fit()), seed, target)
            two, c = _toy_trial(
                CorrectiveLookahead(TouchModel(), _toy_fit(), CorrectiveConfig(**SLIP_ONLY)),
                seed,
                target,
            )
            errs_one.append(abs(one - target))
            errs_two.append(abs(two - target))
            d = c.diagnostics()
            corrections.append(d.corrections)
            assert len(d.correction_log) == d.corrections
            # every correction was started short of the target, by more than the tolerance
            for rest in d.rest_estimates_deg[:-1]:
                assert target - rest > c.config.tolerance_deg
    assert max(corrections) >= 1
    assert np.mean(errs_two) < 0.6 * np.mean(errs_one)
    # every trial ends within twice the tolerance (a correction's overshoot is final)
    assert max(errs_two) < 2 * CorrectiveConfig().tolerance_deg


def test_the_acceleration_lead_cuts_the_corrections_overshoot():
    # a correction's object speeds up from rest as the grip lets go; the touch speed over
    # the median window lags that, so without the acceleration term the re-close comes
    # late more often (gravity turns one way: an overshoot is final)
    finals = {}
    for accel in (True, False):
        finals[accel] = np.array(
            [
                _toy_trial(
                    CorrectiveLookahead(
                        TouchModel(),
                        _toy_fit(),
                        CorrectiveConfig(
                            accel_lead=accel, max_correction_speed_deg_s=1000.0, **SLIP_ONLY
                        ),
                    ),
                    seed,
                    target,
                )[0]
                - target
                for seed in range(4)
                for target in (40.0, 60.0, 90.0, 120.0)
            ]
        )
    assert finals[True].max() < finals[False].max() - 0.5
    assert (finals[True] > 0).sum() < (finals[False] > 0).sum()
    assert np.abs(finals[True]).max() < 2 * CorrectiveConfig().tolerance_deg


def _correction_speeds(cfg, seed, target):
    """The bar's true speed (deg/s) in every control period a correction is under way."""
    plant = ToyPivot(np.random.default_rng(seed), 0.0)
    c = CorrectiveLookahead(TouchModel(), _toy_fit(), cfg)
    c.reset(target, initial_deg=10.0, open_position=201)
    speeds = []
    for _ in range(900):
        plant.step(c.step(plant.obs()).command)
        if c.phase == "correct":
            speeds.append(math.degrees(plant.omega))
    return speeds


def test_the_governor_tightens_a_correction_that_turns_too_fast():
    # stage 1 stops far short (a 60 deg margin): the correction turns the bar a long way and
    # speeds up as the gravity torque grows; the governor holds it near its speed limit
    slow = dict(SLIP_ONLY, margin_deg=60.0, max_correction_speed_deg_s=30.0)
    for seed in range(2):
        free = _correction_speeds(
            CorrectiveConfig(**dict(slow, max_correction_speed_deg_s=1000.0)), seed, 140.0
        )
        governed = _correction_speeds(CorrectiveConfig(**slow), seed, 140.0)
        assert max(free) > 60.0, max(free)
        assert max(governed) < 0.75 * max(free), (max(governed), max(free))


class LowModel(TouchModel):
    """A model that predicts the object 40 deg lower than touch sees it, and at rest."""

    def predict(self, x):
        a = super().predict(x)[0] - 40.0
        return np.full(20, a, dtype=np.float32)


def test_touch_backstop_stops_stage_one_when_the_model_predicts_low():
    # the model's trajectory never reaches the aim: without the backstop stage 1 lets the
    # bar swing until max_slip_s; with it, touch re-closes at the aim (at a low target,
    # where the toy's loose grip has not yet sped the bar up past what the margin covers)
    target = 40.0
    with_backstop, _ = _toy_trial(
        CorrectiveLookahead(LowModel(), _toy_fit(), CorrectiveConfig(**SLIP_ONLY)),
        0,
        target,
        steps=900,
    )
    without, _ = _toy_trial(
        CorrectiveLookahead(
            LowModel(), _toy_fit(), CorrectiveConfig(touch_backstop=False, **SLIP_ONLY)
        ),
        0,
        target,
        steps=900,
    )
    assert abs(with_backstop - target) < 2 * CorrectiveConfig().tolerance_deg
    assert without > target + 20.0


def test_corrective_follows_touch_not_truth():
    # the touch estimate reads 4 deg high: a controller that follows touch (as it must)
    # stops about 4 deg short of the true target; truth is nowhere in its inputs
    final, c = _toy_trial(
        CorrectiveLookahead(TouchModel(), _toy_fit(), CorrectiveConfig(**SLIP_ONLY)),
        1,
        100.0,
        bias_deg=4.0,
    )
    assert abs(c.diagnostics().rest_estimates_deg[-1] - 100.0) < 2.5
    assert final == pytest.approx(96.0, abs=2.5)


# ----------------------------------------------------------------------------- protocol


def test_actions_carry_the_opening_and_the_reclose():
    actions = []
    c = ReactiveClose(PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(50, 10.0), np.linspace(10, 150, 60)])
    _drive(c, angles, actions=actions)
    events = [e for a in actions for e in a.events]
    kinds = [type(e) for e in events]
    # a preset opening (a recording protocol's): opened at 0.1 s to 210, re-closed, done
    assert kinds == [Opened, Reclosed, Done]
    assert events[0].time_s == pytest.approx(0.1) and events[0].position == 210
    assert all(a.command is None for a in actions[11:50])  # no loosening of a preset
    reclosed = events[1]
    assert reclosed.position == 255 and reclosed.prediction is None
    assert abs(reclosed.estimate_deg - 90.0) < 4.0
    d = c.diagnostics()
    assert isinstance(d, PivotDiagnostics) and d.phase == "closed"
    assert d.t_close == pytest.approx(reclosed.time_s)


def test_model_reclose_carries_the_prediction_at_the_command():
    model = RampModel(2.0)
    actions = []
    c = FixedLookahead(model, lookahead_steps=10, protocol=PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 150, 71)])
    _drive(c, angles, model=model, actions=actions)
    (reclosed,) = [e for a in actions for e in a.events if isinstance(e, Reclosed)]
    # the 20 predicted angles, 2 deg apart, the 10th at (about) the 90 deg target
    assert len(reclosed.prediction) == 20
    assert reclosed.prediction[9] == pytest.approx(90.0, abs=2.1)


def test_corrective_is_done_only_after_its_corrections():
    c = CorrectiveLookahead(TouchModel(), _toy_fit(), CorrectiveConfig(**SLIP_ONLY))
    plant = ToyPivot(np.random.default_rng(0), 0.0)
    c.reset(120.0, initial_deg=10.0, open_position=201)
    events = []
    for _ in range(700):
        a = c.step(plant.obs())
        events.extend(a.events)
        plant.step(a.command)
    kinds = [type(e) for e in events]
    d = c.diagnostics()
    assert d.corrections >= 1 and kinds.count(CorrectionStarted) == d.corrections
    # stage 1's re-close and one per correction; Done once, after the last re-close
    assert kinds.count(Reclosed) == 1 + d.corrections
    assert kinds.count(Done) == 1 and kinds[-1] is Done


def test_one_table_of_controller_names_builds_every_controller():
    fit = _toy_fit()
    assert CONTROLLER_NAMES == (
        "open_loop_timing",
        "reactive",
        "model_fixed_lookahead",
        "model_adaptive_lookahead",
        "model_corrective",
    )
    specs = [
        ControllerSpec("open_loop_timing", targets=(40.0, 90.0), times=(0.5, 0.8)),
        ControllerSpec("reactive"),
        ControllerSpec("model_fixed_lookahead", steps=6.0),
        ControllerSpec("model_adaptive_lookahead", fit=fit),
        ControllerSpec("model_corrective", fit=fit, corrective=CorrectiveConfig()),
    ]
    for spec in specs:
        c = spec.build(RampModel(2.0))
        assert isinstance(c, CONTROLLERS[spec.kind]) and c.name == spec.kind
        assert spec.record()["kind"] == spec.kind
    with pytest.raises(ConfigError, match="not known"):
        ControllerSpec("bang_bang")


class NanAfter:
    """A fake model: predictions that never reach the target, NaN from call ``n`` on."""

    def __init__(self, n):
        self.n = n
        self.calls = 0

    def predict(self, x):
        self.calls += 1
        return np.full(20, np.nan if self.calls > self.n else 20.0, np.float32)


@pytest.mark.parametrize("kind", ["fixed", "corrective"])
def test_a_non_finite_prediction_is_a_fault_and_the_controller_recloses(kind):
    protocol = PivotProtocol(hold_s=0.1)
    if kind == "fixed":
        c = FixedLookahead(NanAfter(15), lookahead_steps=10, protocol=protocol)
    else:
        c = CorrectiveLookahead(NanAfter(15), _toy_fit(), CorrectiveConfig(), protocol)
    actions = []
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 60, 60)])
    _drive(c, angles, actions=actions)  # no exception
    faulted = [a for a in actions if a.has(Fault)]
    assert len(faulted) == 1
    (a,) = faulted
    # the safe action: re-close to the protocol's close position, then nothing more
    assert a.command == protocol.close_position
    assert [type(e) for e in a.events] == [Reclosed, Fault, Done]
    assert "not finite" in a.events[1].reason and a.events[0].prediction is None
    # opened at 0.1 s; 15 finite predictions (0.11 .. 0.25 s), the 16th is NaN
    assert a.events[1].time_s == pytest.approx(0.26)
    after = actions[actions.index(a) + 1 :]
    assert after and all(b.command is None and not b.events for b in after)
    assert c.diagnostics().phase == "fault"


def test_the_touch_filter_holds_through_a_frame_that_fits_every_angle():
    matcher = StripeTemplateMatcher()
    raw = TactileAngleTracker(30.0, estimator=matcher)
    filtered = TactileAngleTracker(30.0, estimator=matcher, tracking=TrackingFilter())
    for tracker in (raw, filtered):
        for _ in range(10):
            tracker.update(stripe_image(20.0), 10.0)  # at rest, 30 deg (a = 10)
    start = (raw.angle_deg, filtered.angle_deg)
    # the pad pressed all over (a wide footprint across the pad): the raw match jumps to
    # whichever template fits best, the filter stays with its prediction
    blob = np.full((2, 7, 4), 40.0)
    blob[:, 0, 0] = 60.0  # not perfectly uniform: some template always fits best
    raw.update(blob, 10.0)
    filtered.update(blob, 10.0)
    assert abs(filtered.angle_deg - start[1]) < 3.5  # a few degrees along the slope
    assert abs(raw.angle_deg - start[0]) > 30.0
    # and it follows a real turn: 3 deg per frame for 20 frames, 60 deg
    for k in range(1, 21):
        filtered.update(stripe_image(20.0 + 3.0 * k), 10.0)
    assert abs(filtered.angle_deg - (start[1] + 60.0)) < 4.0


def test_the_grip_offset_is_counted_from_where_the_fingers_are():
    # the servo's error (command - measured finger position) is the grip force: while the
    # fingers retreat as the pads relax, the command follows them down
    c = ReactiveClose(PivotProtocol(hold_s=0.1))
    c.reset(target_deg=90.0, initial_deg=10.0)
    cmds = []
    for k in range(60):
        finger = 207.0 - 0.05 * max(k - 10, 0)  # the pads relax: the fingers open 2.5 counts
        obs = FakeObs(0.01 * k, stripe_image(0.0, 50.0), np.zeros(2), 10.0, finger)
        cmd = c.step(obs).command
        if cmd is not None:
            cmds.append((k, cmd - finger))
    p = c.protocol
    for k, offset in cmds:
        expect = max(p.hold_counts * math.exp(-(k - 10) * 0.01 / p.loosen_time_constant_s), 1.0)
        assert offset == pytest.approx(expect, abs=0.55)  # the command is whole counts
