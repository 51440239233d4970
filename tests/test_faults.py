"""Fault injection, the safety supervisors and graceful degradation (issue 14)."""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.control import Action
from slipkit.core.faults import FaultLayer, FaultSpec, fault_label
from slipkit.core.supervisor import SUPERVISOR_PREFIX, Supervisor, SupervisorConfig
from slipkit.hand.control.grip import PaperGrip
from slipkit.hand.control.health import PressureHealth
from slipkit.hand.control.hold import HoldController
from slipkit.hand.control.slip_detection import ThresholdDetector
from slipkit.hand.control.supervisor import HandGuard, HandGuardConfig
from slipkit.hand.interface import HandCommand
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.health import TaxelHealth
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode, trial_world
from slipkit.pivot.objects import DEFAULT_BAR
from slipkit.pivot.world import PivotWorld, PivotWorldConfig


@dataclass(frozen=True)
class Obs:
    time_s: float
    taxels_kpa: np.ndarray


def _frames(layer, n=100, dt=0.01, shape=(2, 7, 4), seed=0):
    rng = np.random.default_rng(seed)
    return [layer.observe(Obs(round(k * dt, 6), 10.0 + rng.random(shape))) for k in range(n)]


# ----------------------------------------------------------------------------- fault layer
def test_sensor_faults_hit_the_chosen_share_of_the_chosen_group_from_their_start():
    faults = (FaultSpec("dead", group=1, fraction=0.25, start_s=0.3),)
    out = _frames(FaultLayer(faults, "taxels_kpa", (2, 7, 4), 400.0, seed=5))
    before, after = out[29].taxels_kpa, out[30].taxels_kpa
    assert np.all(before > 0.0)
    assert np.all(after[0] > 0.0) and int(np.sum(after[1] == 0.0)) == 7  # 25% of 28
    layer = FaultLayer(
        (FaultSpec("nan", start_s=0.2, duration_s=0.05),), "taxels_kpa", (2, 7, 4), 400.0, 1
    )
    nan_frames = [k for k, o in enumerate(_frames(layer)) if np.isnan(o.taxels_kpa).any()]
    assert nan_frames == [20, 21, 22, 23, 24]
    sat = _frames(
        FaultLayer((FaultSpec("saturated", fraction=0.1),), "taxels_kpa", (2, 7, 4), 400.0, 2)
    )
    assert all(int(np.sum(o.taxels_kpa == 400.0)) == 6 for o in sat)  # 3 taxels per pad
    stuck = _frames(
        FaultLayer((FaultSpec("stuck", group=0, start_s=0.5),), "taxels_kpa", (2, 7, 4), 400.0, 3)
    )
    assert np.array_equal(stuck[50].taxels_kpa[0], stuck[99].taxels_kpa[0])
    assert not np.array_equal(stuck[50].taxels_kpa[1], stuck[99].taxels_kpa[1])


def test_stalls_and_dropped_frames_repeat_the_last_frame_with_its_time_stamp():
    stall = _frames(
        FaultLayer(
            (FaultSpec("stall", start_s=0.4, duration_s=0.1),), "taxels_kpa", (2, 7, 4), 400.0, 0
        )
    )
    times = [o.time_s for o in stall]
    assert times[39:51] == [0.39] * 11 + [0.5]
    drops = _frames(
        FaultLayer((FaultSpec("drop_frames", probability=0.3),), "taxels_kpa", (2, 7, 4), 400.0, 4),
        n=2000,
    )
    repeated = np.mean([a.time_s == b.time_s for a, b in zip(drops, drops[1:], strict=False)])
    assert 0.25 < repeated < 0.35


def test_command_faults_lose_or_delay_commands_in_their_window():
    layer = FaultLayer(
        (
            FaultSpec("command_loss", probability=0.5, start_s=1.0, duration_s=1.0),
            FaultSpec("latency", latency_s=0.04, start_s=3.0),
        ),
        "taxels_kpa",
        (2, 7, 4),
        400.0,
        seed=9,
    )
    assert layer.command(0.5, "c") == ("c", 0.0)
    lost = np.mean([layer.command(1.0 + k * 1e-4, "c")[0] is None for k in range(4000)])
    assert 0.45 < lost < 0.55
    assert layer.command(3.5, "c") == ("c", pytest.approx(0.04))
    assert (
        fault_label(FaultSpec("dead", group=0, fraction=0.1, start_s=0.4))
        == "dead group 0 10% from 0.4 s"
    )


def test_fault_configs_are_refused_with_the_field_and_range():
    with pytest.raises(ConfigError, match=r"kind = 'melt'.*one of 'dead'"):
        FaultSpec("melt")
    with pytest.raises(ConfigError, match=r"fraction = 1.5 is out of range: allowed \(0, 1\]"):
        FaultSpec("dead", fraction=1.5)
    with pytest.raises(ConfigError, match=r"injected_faults\[0\].group = 2 .*-1 \(both pads\), 0"):
        PivotWorldConfig(injected_faults=(FaultSpec("dead", group=2),))
    with pytest.raises(ConfigError, match=r"tactile.rows x tactile.cols = 8 x 4.*allowed rows = 7"):
        from slipkit.core.config import from_dict

        from_dict(PivotWorldConfig, {"tactile": {"rows": 8}})


# ----------------------------------------------------------------------------- health
def _stripe(noise_rng=None):
    img = np.zeros((2, 7, 4))
    img[:, :, 1:3] = 80.0
    if noise_rng is not None:
        img = img + np.round(np.abs(0.3 * noise_rng.standard_normal(img.shape)), 1)
    return img


def test_taxel_health_repairs_a_dead_pad_and_stuck_or_nan_taxels_from_the_other_pad():
    rng = np.random.default_rng(0)
    h = TaxelHealth()
    for _ in range(6):  # pad 0 dead from the start: 5 frames of silence against a loaded pad 1
        img = _stripe(rng)
        img[0] = 0.0
        out = h.repaired(img)
    assert h.dead_pads == (0,)
    assert np.allclose(out[0], out[1])  # the dead pad rebuilt from the live one
    h.reset()
    stuck_value = None
    for k in range(25):  # taxel (1, 3, 1) stuck from frame 0 while noise moves the others
        img = _stripe(rng)
        stuck_value = img[1, 3, 1] if stuck_value is None else stuck_value
        img[1, 3, 1] = stuck_value
        img[0, 0, 0] = math.nan if k == 24 else img[0, 0, 0]
        valid = h.update(img)
    assert not valid[1, 3, 1] and not valid[0, 0, 0] and valid.sum() == 56 - 2
    steady = TaxelHealth()
    for _ in range(30):  # a noise-free steady footprint is not "stuck"
        assert steady.update(_stripe()).all()
    img = _stripe(rng)
    img[0, 2, 1] = img[1, 2, 1] = 400.0  # a hard squeeze saturates both pads: kept
    img[1, 5, 0] = 400.0  # full scale where the other pad reads nothing: a fault
    valid = TaxelHealth().update(img)
    assert valid[0, 2, 1] and valid[1, 2, 1] and not valid[1, 5, 0]


def test_pressure_health_holds_the_last_valid_reading():
    h = PressureHealth(full_scale_counts=1000)
    h.pressure(np.full((3, 9), 5.0))
    p = np.full((3, 9), 7.0)
    p[0, 0], p[2, 3], p[1, 1] = math.nan, 1000.0, -4.0
    out = h.pressure(p)
    assert out[0, 0] == out[2, 3] == out[1, 1] == 5.0 and out[0, 1] == 7.0


# ----------------------------------------------------------------------------- supervisor
class Raises:
    name = "raises"

    def __init__(self, at_s):
        self.at_s = at_s
        self.inner = ReactiveClose()

    def reset(self, *args, **kwargs):
        self.inner.reset(*args, **kwargs)

    def step(self, obs):
        if obs.time_s >= self.at_s:
            return {}["boom"]  # a KeyError inside the controller
        return self.inner.step(obs)

    def diagnostics(self):
        return self.inner.diagnostics()


def _spec():
    return TrialSpec(3, DEFAULT_BAR, "test", 90.0, 2.0, 0.01, 1, 10.0)


def test_a_controller_exception_closes_the_gripper_and_is_recorded():
    spec = _spec()
    world = trial_world(PivotWorldConfig(), spec)
    r = run_episode(world, Raises(at_s=0.45), spec, EndRules(rest_s=0.5))
    assert r.fault.startswith(SUPERVISOR_PREFIX) and "raised KeyError" in r.fault
    assert not r.dropped and r.final_deg < 40.0  # closed firmly mid-slip: the bar stops
    with pytest.raises(KeyError):  # without the supervisor the exception propagates
        run_episode(world, Raises(at_s=0.45), spec, EndRules(supervisor=None))


def test_a_nan_taxel_burst_during_the_slip_changes_nothing_and_a_nan_frame_closes():
    spec = _spec()
    base = run_episode(trial_world(PivotWorldConfig(), spec), ReactiveClose(), spec, EndRules())
    one = FaultSpec("nan", group=0, fraction=1 / 28, start_s=0.45, duration_s=0.05)
    cfg = PivotWorldConfig(injected_faults=(one,))
    r = run_episode(trial_world(cfg, spec), ReactiveClose(), spec, EndRules())
    assert r.fault == "" and not r.dropped and abs(r.final_deg - base.final_deg) < 2.0
    frame = FaultSpec("nan", start_s=0.45, duration_s=0.05)
    r = run_episode(
        trial_world(PivotWorldConfig(injected_faults=(frame,)), spec),
        ReactiveClose(),
        spec,
        EndRules(),
    )
    assert "no valid taxel" in r.fault and not r.dropped and r.final_deg < base.final_deg - 20.0


def test_the_pivot_world_delivers_a_dead_pad_and_loses_commands_before_the_queue():
    world = PivotWorld(PivotWorldConfig(injected_faults=(FaultSpec("dead", group=1),)))
    obs = world.reset(seed=0, ee_angle_deg=10.0)
    assert obs.taxels_kpa[1].max() == 0.0 and obs.taxels_kpa[0].sum() > 500.0
    lossy = PivotWorld(PivotWorldConfig(injected_faults=(FaultSpec("command_loss"),)))
    obs0 = lossy.reset(seed=0, ee_angle_deg=10.0)
    from slipkit.pivot.interface import PivotCommand

    for _ in range(30):  # every opening command is lost: the grip stays firm
        obs = lossy.step(PivotCommand(grip_position=lossy.closing_for_force(1.0)))
    assert obs.taxels_kpa.sum() > 0.9 * obs0.taxels_kpa.sum()


class Slow:
    name = "slow"

    def reset(self):
        pass

    def step(self, obs):
        import time

        time.sleep(0.02)
        return Action(HandCommand(motor_position_rad=(1.0, 0.0, 1.0)))

    def diagnostics(self):
        return None


def _hand_obs(t, pressure=None, load=None):
    from slipkit.hand.interface import HandObservation

    return HandObservation(
        time_s=t,
        pressure=np.full((3, 9), 20.0) if pressure is None else pressure,
        motor_load_n=np.full(3, 3.0) if load is None else load,
        motor_position_rad=np.full(3, 1.0),
        preshape_rad=0.0,
        arm_position_m=np.zeros(3),
        arm_roll_deg=0.0,
        arm_moving=False,
        playing=True,
    )


def test_the_hand_supervisor_holds_tighter_on_bad_sensing_then_hands_back():
    ctrl = HoldController(ThresholdDetector(), PaperGrip())
    sup = Supervisor(ctrl, HandGuard(HandGuardConfig(tighten_rad=0.2)), SupervisorConfig())
    sup.reset(np.array([1.0, 0.0, 1.0]))
    a = sup.step(_hand_obs(0.0))
    assert a.command.motor_position_rad == (1.0, 0.0, 1.0) and not a.events
    bad = [sup.step(_hand_obs(0.004 * k, pressure=np.full((3, 9), np.nan))) for k in (1, 2, 3)]
    assert [len(b.events) for b in bad] == [1, 0, 0]  # one Fault per episode of bad sensing
    assert bad[0].events[0].reason == SUPERVISOR_PREFIX + "no valid sensor on the grasping fingers"
    assert all(b.command.motor_position_rad == pytest.approx((1.2, 0.0, 1.2)) for b in bad)
    good = sup.step(_hand_obs(0.016))
    assert not good.events and not sup.latched  # the controller is back
    slow = Supervisor(Slow(), HandGuard(), SupervisorConfig(deadline_s=0.005))
    slow.reset()
    late = slow.step(_hand_obs(0.0))
    assert "missed its deadline" in late.events[0].reason and slow.latched


def test_the_hand_world_injects_a_dead_finger_and_nan_as_floats():
    from slipkit.hand.world import HandWorld, HandWorldConfig

    cfg = HandWorldConfig(injected_faults=(FaultSpec("nan", group=2, fraction=1 / 9),))
    obs = HandWorld(cfg).reset(seed=1)
    assert obs.pressure.dtype == float and int(np.isnan(obs.pressure).sum()) == 1
    assert np.isnan(obs.pressure[2]).any()
    with pytest.raises(ConfigError, match=r"injected_faults\[0\].group = 3"):
        HandWorldConfig(injected_faults=(FaultSpec("dead", group=3),))


def test_new_drops_count_only_the_trials_the_fault_free_run_kept():
    from slipkit.pivot.experiments.faults import case_summary

    def row(dropped, err=1.0, fault=""):
        return {"dropped": dropped, "error_deg": err, "fault": fault}

    none = [row(False), row(True), row(False), row(False, 12.0)]
    faulty = [row(True), row(True), row(False, 3.0, "supervisor: x"), row(False, 2.0, "c raised E")]
    s = case_summary(faulty, none)
    assert (s["drops"], s["new_drops"], s["exceptions"], s["fault_trials"]) == (2, 1, 1, 2)
    assert s["within_5_deg"] == 0.5 and case_summary(none)["new_drops"] == 0


def test_a_drop_without_a_fault_is_diagnosed_holdable_and_unseen_by_the_supervisor(tmp_path):
    """The hand's one fault-free drop (issue 14): the paper's threshold detector with the
    paper's grip lets the box slide out at roll 0 (fingers down); the same grasp holds at a
    fixed squeeze, and with the true slip driving the same grip rule; the supervisor sees
    no fault (every reading valid, the pressure still there while the box slides)."""
    import json

    from slipkit.core.executor import ExecutorConfig
    from slipkit.core.faults import FaultCase
    from slipkit.hand.experiments.faults import HandFaultsConfig, evaluate_hand_faults
    from slipkit.hand.objects import DEFAULT_HAND_OBJECTS

    box = tuple(o for o in DEFAULT_HAND_OBJECTS if o.name == "box")
    cfg = HandFaultsConfig(
        objects=box, rolls_deg=(0.0,), trials=1, detectors=("threshold",), grips=("paper",),
        cases=(FaultCase("none"),),
    )  # fmt: skip
    summary = evaluate_hand_faults(cfg, tmp_path, ExecutorConfig(kind="serial"))
    assert summary["none"]["threshold+paper"]["drops"] == 1
    (d,) = json.loads((tmp_path / "faults_summary.json").read_text())["fault_free_drops"]
    assert (d["object_name"], d["roll"], d["seed"], d["faults"]) == ("box", 0.0, 7, [])
    assert d["oracle_paper_held"] is True
    least = d["least_holding_squeeze_rad"]
    assert least is not None and least > d["supervisor_tighten_rad"]  # one tightening is short
    assert d["alarm_frames"] < 0.1 * d["sliding_frames"]  # the detector called it on few periods
    assert d["pressure_counts_sliding"] > 0.5 * d["pressure_counts_still"]  # contact kept
    assert "### Drops without a fault" in (tmp_path / "faults_table.md").read_text()


def test_the_hand_suite_takes_the_best_detector_of_a_hold_run_or_refuses_it(tmp_path):
    import json
    import shutil

    from slipkit.hand.experiments.faults import HandFaultsConfig, _specs, learned_loop

    trained = Path(__file__).parents[1] / "docs" / "hold_evaluation" / "general"
    shutil.copy(trained / "mlp-motor_detector.json", tmp_path)

    def summary(best, threshold):
        doc = {"best_detector": best, "thresholds": {best: threshold}}
        (tmp_path / "summary.json").write_text(json.dumps(doc))

    summary("mlp-motor", 2.5)
    name, threshold, model = learned_loop(tmp_path)
    assert (name, threshold, model.feature_set) == ("mlp-motor", 2.5, "motor")
    cfg = HandFaultsConfig(rolls_deg=(90.0,), trials=1, learned_from=str(tmp_path))
    methods = [s.method for s in _specs(cfg)]
    assert methods[:3] == ["threshold+paper", "pattern+minforce", "mlp-motor+minforce"]
    for best, value, match in (
        ("mlp-motor", float("nan"), r"thresholds\['mlp-motor'\] = nan is not finite"),
        ("mlp-motor", "low", "is not a number"),
        ("energy", 1.0, "best_detector = 'energy' is not one of"),
        ("mlp", 1.0, "mlp_detector.json"),
    ):
        summary(best, value)
        with pytest.raises(ConfigError, match=match):
            learned_loop(tmp_path)


class _Loosening:
    """A hold loop that only ever loosens (0.01 rad per period)."""

    name = "loosening"

    def reset(self, *args):
        self.x = 1.0

    def step(self, obs):
        self.x -= 0.01
        return Action(HandCommand(motor_position_rad=(self.x, 0.0, self.x)))

    def diagnostics(self):
        return None


def test_a_dead_grasping_finger_under_load_stops_the_loosening_until_it_senses_again():
    rng = np.random.default_rng(3)
    cfg = HandGuardConfig(tighten_rad=0.1, dead_frames=25)
    sup = Supervisor(_Loosening(), HandGuard(cfg), SupervisorConfig(stale_frames=50))
    sup.reset()

    def obs(k, dead, t=None, load=10.0):
        p = rng.uniform(10.0, 40.0, (3, 9))
        if dead:
            p[2] = 0.0
        return _hand_obs(0.004 * k if t is None else t, pressure=p, load=np.full(3, load))

    out = [sup.step(obs(k, dead=k >= 10)) for k in range(40)]
    events = [(k, e.reason) for k, a in enumerate(out) for e in a.events]
    # still from frame 11 on: dead after 25 such frames, one Fault, then no loosening
    assert events == [(35, SUPERVISOR_PREFIX + "finger 2 dead (no reading changed for 25 "
                       "frames under load): hold or tighten, no loosening")]  # fmt: skip
    grip = [a.command.motor_position_rad[0] for a in out]
    assert grip[34] == pytest.approx(1.0 - 0.35) and grip[35] == pytest.approx(grip[34] + 0.1)
    assert grip[35:] == pytest.approx([grip[35]] * 5)  # held while the controller loosens
    repeated = sup.step(obs(40, dead=True, t=0.004 * 39))  # a repeated time stamp
    assert repeated.command.motor_position_rad[0] == pytest.approx(grip[35])
    back = sup.step(obs(41, dead=False))
    assert back.command.motor_position_rad[0] == pytest.approx(1.0 - 0.42)  # the loop's own
    # unloaded (the motor does not press): zero readings are no sign of a dead finger
    free = Supervisor(_Loosening(), HandGuard(cfg), SupervisorConfig())
    free.reset()
    assert not [e for k in range(40) for e in free.step(obs(k, dead=True, load=0.5)).events]
