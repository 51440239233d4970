"""Issue 13's rigidity and report parts: the probe's touch fallback and second squeeze, the
measured detection limit, every grasp counted, and JSON without NaN."""

import json
import math

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.hand.control.rigidity import RigidityProbe, RigidityProbeConfig, StiffnessEstimator
from slipkit.hand.distribution import sample
from slipkit.hand.experiments.episode import Phase, run_episode, start_episode
from slipkit.hand.experiments.records import json_ready, read_rows
from slipkit.hand.experiments.rigidity import RigidityConfig
from slipkit.hand.experiments.rigidity_calibration import RigidityCalibration
from slipkit.hand.experiments.rigidity_report import confusion, detection_limit
from slipkit.hand.experiments.rigidity_trial import GraspSpec, rigidity_trial
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld

#: a brick whose far edge meets finger 2's proximal link past its last sensor
_UNSEEN = sample(12, 3)[4]


def test_probe_touches_where_no_sensor_sees_and_calls_the_brick_rigid():
    paper = rigidity_trial(
        GraspSpec(None, _UNSEEN, "b", 0, probe=RigidityProbeConfig(touch_fallback=False))
    ).record()
    assert paper["touch_failed"]
    r = rigidity_trial(GraspSpec(None, _UNSEEN, "b", 0)).record()
    assert not r["touch_failed"] and r["touch_rules"] == {"0": "pressure", "2": "load"}
    # the unseen contact's lever is the link's end: a rigid brick reads stiff (the
    # bundled calibration's threshold is 0.07 mm/N)
    assert abs(r["compliance_mm_n"]) < 0.05 and r["estimate_samples"] >= 20


def _probe(estimator, speed: float):
    obj = HandObjectSpec(name="can", shape="cylinder", diameter_mm=50, mass_kg=0.2)
    world = HandWorld()
    obs, _ = start_episode(
        world, obj, 0, object_seed=1, mass_spread=0.0, depth_jitter_mm=0.0,
        movement=lift_hold_carry(0.0),
    )  # fmt: skip
    probe = RigidityProbe(RigidityProbeConfig(second_squeeze_speed_rad_s=speed), 0.004, estimator)
    ep = run_episode(world, obs, [Phase(probe, 4000)])
    return probe.diagnostics().record, ep.phases[0].steps


def test_an_undecided_grasp_is_squeezed_again_slower():
    never = StiffnessEstimator(min_pressure=1e9)  # leaves every grasp undecided
    once, n_once = _probe(never, 0.0)
    twice, n_twice = _probe(never, 0.5)
    assert not once.second_squeeze and twice.second_squeeze
    # the paper's load change is the first squeeze's; the second, at a quarter of the
    # speed, gives the estimator about 4x the samples
    assert np.allclose(once.final_load_n, twice.final_load_n)
    assert n_twice > n_once + 100 and len(twice.squeeze) > 3 * len(once.squeeze)
    decided, _ = _probe(StiffnessEstimator(), 0.5)
    assert not decided.second_squeeze


def test_detection_limit_is_the_log_interpolated_half_crossing():
    sweep = [
        {"shape": "box", "true_stiffness_n_mm": 4.0, "stiffness_called_deformable": 1.0},
        {"shape": "box", "true_stiffness_n_mm": 16.0, "stiffness_called_deformable": 0.0},
        {"shape": "sphere", "true_stiffness_n_mm": 4.0, "stiffness_called_deformable": 1.0},
    ]
    cal = RigidityCalibration(0.0, 1.0, 0.1, 1.0, 1)
    lim = detection_limit(sweep, cal)
    assert lim["per_shape_n_mm"]["box"] == pytest.approx(8.0)
    assert lim["per_shape_n_mm"]["sphere"] is None and lim["limit_n_mm"] == pytest.approx(8.0)
    assert lim["threshold_limit_n_mm"] == pytest.approx(10.0)


def test_touch_failures_and_undecided_grasps_are_errors():
    rows = [
        {"deformable": True, "stiffness_deformable": True},
        {"deformable": False, "stiffness_deformable": False},
        {"deformable": False, "stiffness_deformable": None},  # undecided
        {"deformable": True, "probe_failed": True},  # no touch: no call at all
    ]
    c = confusion(rows, "stiffness_deformable")
    assert c["n"] == 4 and c["accuracy"] == 0.5 and c["undecided"] == 2


def test_rigidity_sets_follow_the_seed_policy():
    cfg = RigidityConfig()
    cal, test = cfg.calibration_set(), cfg.test_set()
    assert len(cal) == 40 and len(test) == 60 and not set(cal) & set(test)
    assert sum(o.deformable for o in test) >= 15
    with pytest.raises(ConfigError, match="train_seed"):
        RigidityConfig(train_seed=1_000_000)
    objects = RigidityConfig(protocol="objects")
    assert objects.test_set()[0].name == objects.test_set()[0].name != test[0].name


def test_json_ready_writes_null_and_reads_nan_back(tmp_path):
    row = {"latencies_ms": [12.0, math.nan], "touch_time_s": math.nan, "x": np.float64(np.inf)}
    text = json.dumps(json_ready(row), allow_nan=False)  # would raise on a bare NaN
    assert json.loads(text) == {"latencies_ms": [12.0, None], "touch_time_s": None, "x": None}
    (tmp_path / "t.jsonl").write_text(text + "\n")
    (back,) = read_rows(tmp_path / "t.jsonl")
    assert back["latencies_ms"][0] == 12.0 and math.isnan(back["latencies_ms"][1])
    assert math.isnan(back["touch_time_s"])


@pytest.mark.parametrize("soft", [False, True])
def test_a_rigidity_report_for_a_set_of_one_class(tmp_path, soft):
    """A test set with no deformable (or no rigid) object still gets its report and a
    valid summary.json (null, never NaN)."""
    import subprocess
    import sys
    from pathlib import Path

    modulus = ", youngs_modulus_kpa: 100" if soft else ""
    objects = tmp_path / "set.yaml"
    objects.write_text(f"objects:\n  - {{name: can, shape: cylinder, mass_kg: 0.1{modulus}}}\n")
    config = tmp_path / "cfg.json"
    config.write_text('{"hold_trials": 0, "sweep_grasps": 0, "grasps": 1}')
    calibration = Path(__file__).parents[1] / "docs" / "rigidity_evaluation" / "calibration.json"
    exe = Path(sys.executable).with_name("slipkit")
    cmd = [str(exe), "evaluate", "--task", "rigidity", "--config", str(config)]
    cmd += ["--objects", str(objects), "--calibration", str(calibration), "--executor", "serial"]
    r = subprocess.run([*cmd, "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    (run,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    report = (run / "report.md").read_text()
    assert "Every grasp counted" in report and "nan" not in report

    def no_nan(token):
        raise AssertionError(token)

    summary = json.loads((run / "summary.json").read_text(), parse_constant=no_nan)
    assert summary["all_grasps"]["stiffness"]["n"] == 1
