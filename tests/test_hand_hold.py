"""The hold evaluation: metrics, ROC, one closed loop, and a miniature run."""

import dataclasses
import json

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import config_document, get_task
from slipkit.core.runs import write_json
from slipkit.hand.experiments import tasks  # noqa: F401  (registers the hand's tasks)
from slipkit.hand.experiments.hold import HoldConfig, report_from_run, run_hold
from slipkit.hand.experiments.hold_metrics import roc_curve, training_negatives, trial_metrics
from slipkit.hand.experiments.hold_trial import ClosedLoopSpec, run_trial
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS

DT = 0.004


def _rec(n=500):
    z = np.zeros(n)
    return {
        k: z.copy()
        for k in ("det", "score", "label", "slip_mm", "speed", "grip", "moving", "pull", "tight")
    }


def test_metrics_latency_and_false_alarms():
    rec = _rec()
    rec["label"][200:230] = 1
    rec["speed"][200:230] = 50.0
    rec["slip_mm"][200:] = 3.0
    rec["det"][205:210] = 1  # 5 samples = 20 ms after the onset
    rec["det"][400] = 1  # far from any slip, arm at rest: a false alarm in a steady hold
    rec["tight"][300:310] = 1
    rec["det"][305] = 1  # far from any slip, in a grip change: no false alarm
    rec["speed"][450:470] = 3.0
    rec["det"][460] = 1  # far from any slip, in creep: no false alarm
    m = trial_metrics(rec, DT, dropped=False)
    assert m.n_events == 1 and m.latencies_ms == [pytest.approx(20.0)]
    assert m.false_alarms_steady == 1 and m.false_alarms_motion == 0
    # the diagnostic counts every call no labelled slip is near, whatever the grip does
    assert m.calls_without_slip == 3


def test_training_negatives_take_the_wobble_the_quiet_samples_leave_out():
    """A slip at samples 200-229 (50 mm/s, 3 mm) and a wobble at 3 mm/s (below the 5 mm/s
    slip label, above the 1.5 mm/s creep) at samples 500-599 while the arm moves:
    ``quiet`` leaves the wobble out, ``unlabelled`` takes it, and in both cases leaves out
    the slip and the 100 ms (25 samples) around it; ``unlabelled-in-motion`` only while the
    arm moves."""
    rec = _rec(800)
    rec["label"][200:230] = 1
    rec["speed"][200:230] = 50.0
    rec["slip_mm"][200:] = 3.0
    rec["speed"][500:600] = 3.0
    rec["moving"][540:] = 1.0
    quiet = training_negatives(rec, "quiet")
    every = training_negatives(rec, "unlabelled")
    moving = training_negatives(rec, "unlabelled-in-motion")
    assert not quiet[500:600].any() and every[500:600].all()
    assert moving[540:600].all() and not moving[500:540].any()
    for neg in (quiet, every, moving):
        assert not neg[175:255].any()
    assert every[265] and not quiet[265] and quiet[400]  # quiet: 200 ms after a slip
    with pytest.raises(ConfigError, match="train_negatives"):
        training_negatives(rec, "all")


def test_the_motor_detectors_feature_set_and_negatives_are_checked():
    from slipkit.hand.experiments.hold_metrics import train_detector

    with pytest.raises(ConfigError, match="mlp_motor_features"):
        train_detector([], "mlp-motor", motor_features="long")
    for field, bad in (("mlp_motor_features", "long"), ("train_negatives", "all")):
        with pytest.raises(ConfigError, match=field):
            HoldConfig(**{field: bad})


def test_roc_auc_perfect_and_chance():
    y = np.r_[np.ones(100), np.zeros(100)].astype(bool)
    assert roc_curve(np.r_[np.ones(100), np.zeros(100)], y)[2] == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    assert abs(roc_curve(rng.random(200), y)[2] - 0.5) < 0.1


def _cylinder_trial(threshold):
    obj = DEFAULT_HAND_OBJECTS[0]
    spec = ClosedLoopSpec(
        obj,
        obj.name,
        90.0,
        "gravity",
        100000,
        detector="threshold",
        grip="paper",
        method="threshold+paper",
        threshold=threshold,
    )
    return run_trial(spec).record()


def test_slip_prevention_holds_the_cylinder_that_a_touch_grip_loses():
    lost = _cylinder_trial(1e9)  # never detects: the touch grip alone
    held = _cylinder_trial(5.0)
    assert not lost["held"] and lost["max_slip_mm"] > 20.0
    assert held["held"] and held["max_slip_mm"] < 15.0
    assert held["latencies_ms"][0] <= 40.0
    assert held["peak_grip_n"] > 2 * lost["touch_grip_n"]


def test_a_closed_loops_grip_config_reaches_its_stabiliser():
    from slipkit.hand.control.grip import StabiliserConfig
    from slipkit.hand.experiments.hold_trial import _closed_loop

    obj = DEFAULT_HAND_OBJECTS[0]
    cfg = StabiliserConfig(min_tighten_s=0.02, motion_margin_rad=0.1)
    spec = ClosedLoopSpec(
        obj, obj.name, 90.0, "gravity", 1, detector="threshold", grip="minforce",
        method="threshold+minforce", grip_config=cfg,
    )  # fmt: skip
    assert _closed_loop(spec, np.zeros(3), DT).grip.config == cfg
    assert HoldConfig(stabiliser=cfg).stabiliser.min_tighten_s == 0.02


def test_miniature_hold_run_writes_trials_report_and_plots(tmp_path):
    cfg = HoldConfig(
        rolls_deg=(90.0,),
        disturbances=("gravity",),
        trials=1,
        levels_rad=(0.0, 0.3, 0.7),
        squeeze_levels_rad=(0.3, 1.5),
        objects=(DEFAULT_HAND_OBJECTS[1],),
        protocol="objects",  # trained and evaluated on the same sphere
        videos=False,  # tests/test_media.py renders a hand trial
    )
    run = tmp_path / "run"
    run.mkdir()
    write_json(run / "config.json", config_document(get_task("evaluate", "hold"), cfg))
    run_hold(cfg, run, ExecutorConfig(kind="serial"))
    lines = (run / "trials.jsonl").read_text().splitlines()
    # 3 levels + 1 tightening recording, 2 squeeze-out recordings, the 3 levels on the
    # closed-loop trial's own grasp (its least holding grip), 10 methods (the oracle with
    # either grip, low T)
    assert len(lines) == 4 + 2 + 3 + 10

    def no_nan(token):
        raise AssertionError(f"summary.json holds a bare {token}")

    summary = json.loads((run / "summary.json").read_text(), parse_constant=no_nan)
    for line in lines:
        json.loads(line, parse_constant=no_nan)
    assert set(summary["methods"]) >= {"threshold+paper", "fft+paper", "pattern+paper"}
    # the best learned detector (scikit-learn) with the minimal-force stabiliser holds where
    # the oracle reaction does (the oracle sees the truth through the safety supervisor)
    (best,) = [
        m for m in summary["methods"] if m.endswith("+minforce") and not m.startswith("oracle")
    ]
    oracle = summary["methods"]["oracle+paper"]["held_share_all"]
    assert summary["methods"][best]["held_share_all"] == oracle > 0
    # the stabiliser's bound: the same stabiliser on the true slip label holds them too
    assert summary["methods"]["oracle+minforce"]["held_share_all"] == oracle
    report = (run / "report.md").read_text()
    assert "nan" not in report  # a set without boxes: '-', not 'nan%'
    assert (
        "Side by side" in report
        and "Done-when" in report
        and "The stabiliser's bound (oracle+minforce" in report
        and "rigid sphere held further out" in report
    )
    for png in ("roc.png", "slip_per_object.png"):
        assert (run / png).stat().st_size > 5000
    # the recordings as a LeRobot v3 dataset: one episode per fixed-grip recording
    from slipkit.hand.experiments.hold_dataset import TASKS, read_recordings

    info, episodes = read_recordings(run / "recordings")
    assert info["fps"] == 250 and info["total_episodes"] == len(episodes) == 4
    for ep in episodes:
        assert (
            ep.task == TASKS["gravity"] and ep.meta["object_name"] == DEFAULT_HAND_OBJECTS[1].name
        )
        state, pressure = ep.arrays["observation.state"], ep.arrays["observation.pressure"]
        assert state.shape == (len(ep), 33) and np.array_equal(state[:, :27], pressure)
        assert set(np.unique(ep.arrays["label.slipping"])) <= {0.0, 1.0}
        assert pressure.max() > 0 and np.all(ep.arrays["action"] >= 0.0)
    # the loosest grip slips the most: the dataset carries the labels the detectors learn from
    slips = {
        ep.meta["level"]: ep.arrays["label.slip_mm"].max() for ep in episodes if not ep.meta["ramp"]
    }
    assert slips[0.0] > slips[0.7]
    # the report can be rendered again from the finished trials alone (e.g. after Ctrl-C)
    (run / "report.md").unlink()
    report_from_run(run)
    assert (run / "report.md").read_text() == report


def test_task_configs_round_trip_through_config_json(tmp_path):
    """config.json of a hold, rigidity or calibrate-rigidity run, read back with --config,
    gives the same config (objects inline), and --quick is the config's own preset."""
    from slipkit.core.registry import build_config

    for command, name in (
        ("evaluate", "hold"),
        ("evaluate", "rigidity"),
        ("calibrate-rigidity", "rigidity"),
    ):
        spec = get_task(command, name)
        cfg = build_config(spec, quick=True, overrides={"seed": 3, "trials": 2})
        path = tmp_path / f"{command}-{name}.json"
        write_json(path, config_document(spec, cfg))
        assert build_config(spec, path) == cfg
        assert cfg.seed == 3
    hold = build_config(get_task("evaluate", "hold"), quick=True)
    assert hold.rolls_deg == (90.0,) and hold.mlp_epochs == 150 and hold.objects == ()
    assert hold.protocol == "general" and (hold.train_scenarios, hold.eval_scenarios) == (6, 4)
    rig = build_config(get_task("evaluate", "rigidity"), quick=True)
    assert rig.protocol == "general" and (rig.calibration_draws, rig.test_draws) == (8, 6)


def test_the_squeeze_caps_lift_keeps_a_heavy_object_that_the_cap_alone_loses():
    """The stabiliser driven by the true slip label (no detector to train), on a heavy,
    slippery cylinder from outside the training distribution (masses 0.3-1.5 kg, friction
    0.3-0.8; seed 8000, condition 46): capped at 1.2 rad past touch with no lift it is lost
    (its peak grip stays near the cap's); with the default lift (a slip called on at the cap
    for 50 ms) it is held, at more than twice that peak grip."""
    from slipkit.hand.control.grip import StabiliserConfig
    from slipkit.hand.distribution import HandDistribution, sample_scenarios
    from slipkit.hand.experiments.hold import _scenario_fields

    heavy = HandDistribution(mass_kg=(0.3, 1.5), friction=(0.3, 0.8))
    sc = sample_scenarios(64, 8000, heavy)[46]
    assert sc.object.shape == "cylinder" and sc.object.mass_kg > 0.3

    def trial(cfg):
        spec = ClosedLoopSpec(
            **_scenario_fields(HoldConfig(), sc), seed=100_000, detector="oracle",
            grip="minforce", method="oracle+minforce", mass_spread=0.15,
            depth_jitter_mm=5.5, grip_config=cfg,
        )  # fmt: skip
        return run_trial(spec).metrics

    capped = trial(StabiliserConfig(squeeze_lift_s=0.0))
    lifted = trial(StabiliserConfig())
    assert not capped.held
    assert lifted.held and lifted.peak_grip_n > 2.0 * capped.peak_grip_n


def test_the_least_holding_grip_is_measured_on_each_trials_own_grasp():
    """Every closed-loop trial's reference recordings (one per fixed level)
    share its seed, so the object's mass (mass spread), grasp depth (jitter) and touch are
    that trial's own, and its final grip is compared with the least grip that held that
    very grasp, not the nominal object's."""
    from slipkit.hand.experiments.hold import _closed_specs, _recording_specs
    from slipkit.hand.experiments.hold_report import minimum_table, summarise

    cfg = HoldConfig(train_scenarios=2, eval_scenarios=2, trials=2, levels_rad=(0.0, 0.3))
    assert cfg.general and cfg.mass_spread > 0 and cfg.depth_jitter_mm > 0
    ref = [s for s in _recording_specs(cfg) if s.split == "eval"]
    assert len(ref) == cfg.eval_scenarios * cfg.trials * len(cfg.levels_rad)

    class _Cal:
        thresholds, models, best = {}, {}, "mlp"

    loop_seeds = {(s.object_name, s.seed) for s in _closed_specs(cfg, _Cal())}
    assert {(s.object_name, s.seed) for s in ref} == loop_seeds
    assert all(s.mass_spread == cfg.mass_spread and s.depth_jitter_mm > 0 for s in ref)
    # one of them, run: the same object and grasp as the closed-loop trial of that seed
    spec = ref[-1]
    rec = run_trial(spec).record()
    loop = run_trial(
        ClosedLoopSpec(
            **{k: getattr(spec, k) for k in ("object", "object_name", "roll", "disturbance")},
            **{k: getattr(spec, k) for k in ("pull", "motion", "mass_spread", "depth_jitter_mm")},
            seed=spec.seed,
            detector="oracle",
            grip="minforce",
            method="oracle+minforce",
        )
    ).record()
    nominal = run_trial(dataclasses.replace(spec, mass_spread=0.0, depth_jitter_mm=0.0)).record()
    assert rec["mass_kg"] == loop["mass_kg"] != nominal["mass_kg"]
    assert rec["grasp_depth_mm"] == loop["grasp_depth_mm"] != nominal["grasp_depth_mm"]
    assert rec["touch_grip_n"] == pytest.approx(loop["touch_grip_n"], rel=1e-9)
    # the summary takes each trial's own entry of the table kept per condition and seed
    held = {**rec, "held": True}
    twice = {**held, "seed": 7, "median_grip_n": 2 * rec["median_grip_n"]}
    table = minimum_table([held, twice], cfg.held_slip_mm, by_seed=True)
    assert len(table) == 2
    row = {**loop, "held": True, "final_grip_n": 3 * rec["median_grip_n"]}
    assert summarise([row], table).median_final_over_min_held == pytest.approx(3.0)
    assert summarise([{**row, "seed": 7}], table).median_final_over_min_held == pytest.approx(1.5)
