"""Pivot controllers: the protocol and the look-ahead rules, with fake observations
(no MuJoCo), plus the look-ahead calibration on synthetic trials."""

import math
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from slipkit.control.estimation import taxel_coordinates_mm
from slipkit.control.pivot import (
    AdaptiveLookahead,
    FixedLookahead,
    LookaheadFit,
    OpenLoopTiming,
    PivotProtocol,
    ReactiveClose,
    fit_lookahead,
    predicted_crossing_step,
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


def _drive(controller, angles, pressure=50.0, model=None):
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
        commands.append(controller.step(obs))
    return commands


def test_protocol_opens_after_the_hold_and_nudges_a_stalled_slip():
    c = ReactiveClose(PivotProtocol(hold_s=0.2, start_check_s=0.3))
    cmds = _drive(c, [10.0] * 90)
    assert cmds[20] == 210 and all(x is None for x in cmds[:20])
    # no turn after 0.3 s: one count more open, twice
    assert [x for x in cmds[21:] if x is not None] == [209, 208]
    # the loop delay it measured: the pressure fell at frame 25, 50 ms after the opening
    assert c.response_delay_s == pytest.approx(0.05)


def test_reactive_closes_when_touch_reaches_the_target():
    c = ReactiveClose(PivotProtocol(hold_s=0.1))
    angles = np.concatenate([np.full(10, 10.0), np.linspace(10, 150, 60)])
    cmds = _drive(c, angles)
    k = cmds.index(255)
    assert abs(angles[k] - 90.0) < 4.0
    assert abs(c.angle_at_close - 90.0) < 4.0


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
    assert abs(angles[k] - (90.0 - 2.0 * min(fit.steps(200.0, c.response_delay_s), 40))) < 2.1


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
        "import sys, slipkit.control.pivot, slipkit.worlds.pivot_interface;"
        "sys.exit(bool({'mujoco', 'torch'} & set(sys.modules)))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
