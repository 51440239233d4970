"""Rigid or deformable (paper 001 III.B): the probe, both classifiers, the compliance
estimate, the class-aware grip, and a miniature evaluation through the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.hand.control.events import Tightened
from slipkit.hand.control.grip import LoadGrip, LoadGripConfig, RigidityAwareGrip
from slipkit.hand.control.rigidity import (
    GraspRecord,
    PaperRigidityClassifier,
    RigidityProbeConfig,
    StiffnessClassifier,
    StiffnessEstimator,
    calibrate_threshold,
)
from slipkit.hand.experiments.rigidity import RigidityConfig
from slipkit.hand.experiments.rigidity_calibration import RigidityCalibration
from slipkit.hand.experiments.rigidity_report import confusion
from slipkit.hand.experiments.rigidity_trial import GraspSpec, rigidity_trial
from slipkit.hand.interface import HandObservation
from slipkit.hand.objects import HandObjectSpec

CAN = HandObjectSpec(name="can", shape="cylinder", diameter_mm=50, length_mm=100, mass_kg=0.3)
BALL = HandObjectSpec(name="ball", shape="sphere", diameter_mm=56, mass_kg=0.25, grasp_depth_mm=40)
BRICK = HandObjectSpec(
    name="brick",
    shape="brick",
    width_mm=32,
    length_mm=64,
    height_mm=44,
    mass_kg=0.25,
    grasp_depth_mm=28,
)


def _probe(obj: HandObjectSpec, seed: int = 0, **task) -> dict:
    return rigidity_trial(GraspSpec(None, obj, obj.name, seed, **task)).record()


def _loads(load_n) -> HandObservation:
    z = np.zeros(3)
    return HandObservation(
        0.0, np.zeros((3, 9)), np.asarray(load_n, float), z, 0.0, z, 0.0, False, True
    )


def test_threshold_calibration_separates_and_picks_the_widest_gap():
    thr, acc = calibrate_threshold([1.0, 2.0, 10.0, 12.0], [False, False, True, True])
    assert acc == 1.0 and thr == pytest.approx(6.0)
    thr, acc = calibrate_threshold([0.01, 0.02, 0.5, 1.0], [0, 0, 1, 1], log=True)
    assert acc == 1.0 and thr == pytest.approx(math.sqrt(0.02 * 0.5))
    # overlapping classes: the best balanced accuracy, not 100%
    _, acc = calibrate_threshold([1, 5, 3, 7], [0, 0, 1, 1])
    assert acc == pytest.approx(0.75)
    # imbalanced: 2 rigid, 6 deformable grasps, the rigid ones in the middle of the
    # deformable ones' range. Plain accuracy would call everything deformable (75%);
    # the balanced rule does not make that its answer
    thr, acc = calibrate_threshold([5, 6, 1, 2, 3, 8, 9, 10], [0, 0, 1, 1, 1, 1, 1, 1])
    assert 6.0 < thr < 8.0 and acc == pytest.approx(0.75)
    with pytest.raises(ConfigError, match="labelled grasps"):
        calibrate_threshold([], [])
    with pytest.raises(ConfigError, match="firm_threshold"):
        RigidityProbeConfig(firm_threshold=0.5)


def test_paper_rule_is_the_mean_load_change_of_the_grasping_fingers():
    rec = GraspRecord(
        initial_load_n=np.array([5.0, 0.0, 7.0]), final_load_n=np.array([25.0, 99.0, 17.0])
    )
    clf = PaperRigidityClassifier(threshold_n=14.0)
    assert clf.score(rec) == pytest.approx(15.0)  # finger 1 (not grasping) is ignored
    assert clf.classify(rec)
    assert not PaperRigidityClassifier(threshold_n=16.0).classify(rec)


def _synthetic_squeeze(k_obj: float, d: float, sensors: tuple[int, ...], seed: int = 0):
    """Force balance of the proximal link: T r = k_p theta + F d; closing x = theta d; the
    object (squeeze stiffness k_obj, N/mm) takes half its compression on each side."""
    r, kp = 0.008, 0.05
    rng = np.random.default_rng(seed)
    squeeze = []
    for f in np.linspace(0.5, 5.0, 60):
        theta = 0.2 + (f / k_obj / 2.0) / (d * 1e3)
        t = (kp * theta + f * d) / r
        pres = np.zeros((3, 5))
        for i in sensors:
            pres[[0, 2], i] = 20.0 * f
        angle = np.full(3, theta) + 0.002 * rng.standard_normal(3)
        squeeze.append((np.full(3, t), angle, pres))
    return squeeze


def test_compliance_estimate_recovers_a_synthetic_spring():
    # contact on sensor 3 (x = 42 mm): the lever is known exactly, only encoder noise is left
    est = StiffnessEstimator().estimate(GraspRecord(squeeze=_synthetic_squeeze(2.0, 0.042, (3,))))
    assert est.stiffness_n_mm == pytest.approx(2.0, rel=0.05)
    assert est.samples == 60
    # a contact between sensors 2 and 3 (true lever 40 mm) is placed at their centroid
    # (36.5 mm): compliance scales with the lever squared, so the estimate is biased stiff
    # by (40 / 36.5)^2 = 1.2 -- the price of locating the contact from a 5-sensor row
    between = _synthetic_squeeze(2.0, 0.040, (2, 3))
    est = StiffnessEstimator().estimate(GraspRecord(squeeze=between))
    assert est.stiffness_n_mm == pytest.approx(2.0 * (40 / 36.5) ** 2, rel=0.06)
    # a hand without proximal encoders: a clear error, not a silent "rigid"
    blind = [(t, np.full(3, np.nan), p) for t, _a, p in between]
    with pytest.raises(ConfigError, match="proximal_angle_rad"):
        StiffnessEstimator().estimate(GraspRecord(squeeze=blind))
    # too few samples: the classifier abstains instead of calling the object rigid
    assert StiffnessClassifier(0.1).classify(GraspRecord(squeeze=between[:2])) is None
    with pytest.raises(ConfigError, match="no load readings"):
        _ = GraspRecord().load_change_n


@pytest.fixture(scope="module")
def probes():
    soft = CAN.with_(name="foam", youngs_modulus_kpa=40, mass_kg=0.06)
    return {
        "can": _probe(CAN),
        "foam": _probe(soft),
        "ball": _probe(BALL),
        "soft-ball": _probe(BALL.with_(name="soft", youngs_modulus_kpa=80, mass_kg=0.08)),
        "brick": [_probe(BRICK, seed) for seed in range(3)],
        "soft": soft,
    }


def test_probe_measures_the_objects_compliance(probes):
    for rigid in ("can", "ball"):
        assert abs(probes[rigid]["compliance_mm_n"]) < 0.05
    for soft in ("foam", "soft-ball"):
        r = probes[soft]
        true = 1.0 / r["true_stiffness_n_mm"]
        assert r["compliance_mm_n"] == pytest.approx(true, rel=0.2)
        assert r["probe_compression_mm"] > 1.0
    # a sharp-edged rigid brick: the fingers keep curling (big motor travel and load change,
    # the paper's failure), yet the proximal links do not close: compliance stays rigid
    for r in probes["brick"]:
        assert abs(r["compliance_mm_n"]) < 0.05
    assert max(max(r["motor_travel_rad"]) for r in probes["brick"]) > 1.0
    assert max(r["paper_score_n"] for r in probes["brick"]) > probes["ball"]["paper_score_n"] + 10


def test_load_grip_and_class_aware_loads():
    grip = LoadGrip(20.0, LoadGripConfig(rearm_fraction=0.7, close_rate_rad_s=1.0))
    grip.reset(np.array([1.0, 0.0, 1.0]))
    t = grip.step(_loads([10.0, 0.0, 30.0])).command.motor_position_rad
    assert t[0] > 1.0 and t[2] == 1.0 and t[1] == 0.0  # finger 2 reached its load: holds
    grip.step(_loads([25.0, 0.0, 30.0]))
    action = grip.step(_loads([25.0, 0.0, 10.0]))  # finger 2's load dropped: re-close
    t = action.command.motor_position_rad
    assert action.has(Tightened) and grip.diagnostics().tightening
    assert t[0] == pytest.approx(1.004) and t[2] > 1.0
    assert RigidityAwareGrip(True, 30.0, 10.0).target_load_n == 10.0
    assert RigidityAwareGrip(False, 30.0, 10.0).target_load_n == 30.0
    with pytest.raises(ConfigError, match="target_load_n"):
        LoadGrip(0.0)


def test_class_aware_grip_deforms_a_soft_object_less(probes):
    soft = probes["soft"]
    # both loads below the distal links' curl load: proximal grips only
    task = dict(
        grip="class-aware",
        rigid_load_n=20.0,
        deformable_load_n=12.0,
        stiffness_threshold=0.1,
        held_slip_mm=5.0,
    )
    aware = _probe(soft, 3, **task)
    fixed = _probe(soft, 3, grip="fixed", load_n=20.0, held_slip_mm=5.0)
    assert aware["called_deformable"] and aware["load_n"] == 12.0
    assert aware["held"] and fixed["held"]
    # compression follows the squeeze: about 12 / 20 of the fixed grip's
    ratio = aware["hold_compression_mm"] / fixed["hold_compression_mm"]
    assert 0.4 < ratio < 0.8
    assert aware["hold_grip_n"] < fixed["hold_grip_n"]


def test_confusion_matrix_counts():
    rows = [
        {"deformable": False, "c": False},
        {"deformable": False, "c": True},
        {"deformable": True, "c": True},
        {"deformable": True, "c": True},
    ]
    c = confusion(rows, "c")
    assert c["matrix"] == [[1, 1], [0, 2]] and c["accuracy"] == 0.75
    assert c["rigid_as_deformable"] == 1
    # an undecided grasp counts as an error
    c = confusion(rows + [{"deformable": True, "c": None}], "c")
    assert c["undecided"] == 1 and c["accuracy"] == pytest.approx(3 / 5)


def _run_task(command: str, root, quick: bool = False, **flags):
    import slipkit.hand.experiments.tasks  # noqa: F401  (registers the hand's tasks)
    from slipkit.core.executor import ExecutorConfig
    from slipkit.core.registry import build_config, config_document, get_task
    from slipkit.core.runs import make_run_dir, write_json

    spec = get_task(command, "rigidity")
    cfg = build_config(spec, quick=quick, overrides=flags)
    run = make_run_dir(root, f"{command}-rigidity")
    write_json(run / "config.json", config_document(spec, cfg))
    spec.run(cfg, run, ExecutorConfig(kind="serial"))
    return run


def test_quick_rigidity_calibration_then_evaluation(tmp_path):
    from slipkit.hand.experiments.rigidity import report_from_run

    cal_objects = tmp_path / "calibration.yaml"
    cal_objects.write_text(
        "objects:\n"
        "  - {name: can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.3}\n"
        "  - {name: foam, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.06, "
        "youngs_modulus_kpa: 40}\n"
    )
    cal_run = _run_task("calibrate-rigidity", tmp_path / "cal", True, objects=str(cal_objects))
    cal_path = cal_run / "calibration.json"
    cal = json.loads(cal_path.read_text())
    assert cal["compliance_threshold_mm_n"] > 0 and "fixed_load_n" in cal
    objects = tmp_path / "objects.yaml"
    objects.write_text(
        "objects:\n"
        "  - {name: brick, shape: brick, width_mm: 32, length_mm: 64, height_mm: 44, "
        "mass_kg: 0.25, grasp_depth_mm: 28}\n"
        "  - {name: soft-box, shape: box, width_mm: 40, length_mm: 80, height_mm: 60, "
        "mass_kg: 0.09, grasp_depth_mm: 32, youngs_modulus_kpa: 80}\n"
    )
    run = _run_task(
        "evaluate", tmp_path / "eval", True, objects=str(objects), calibration=str(cal_path)
    )
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stiffness"]["overall"]["n"] == 4
    report = (run / "report.md").read_text()
    assert "Confusion matrices" in report and "Grip study" in report
    for png in ("scores.png", "confusion.png"):
        assert (run / png).stat().st_size > 5000
    # the report renders again from the run folder alone
    (run / "report.md").unlink()
    report_from_run(run)
    assert (run / "report.md").read_text() == report
    # bad input: a clear error naming the field
    bad = tmp_path / "bad.json"
    bad.write_text('{"paper_threshold_n": "high"}')
    with pytest.raises(ConfigError, match="paper_threshold_n"):
        _run_task("evaluate", tmp_path / "bad", calibration=str(bad))


def test_calibration_document_round_trips_key_for_key():
    doc_path = Path(__file__).parents[1] / "docs" / "rigidity_evaluation" / "calibration.json"
    doc = json.loads(doc_path.read_text())
    cal = RigidityCalibration.from_dict(doc)
    assert cal.grip_loads is not None and cal.grip_loads.fixed_load_n == doc["fixed_load_n"]
    back = cal.to_dict()
    assert list(back) == list(doc) and json.dumps(back) == json.dumps(doc)
    with pytest.raises(ConfigError, match="compliance_threshold_mm_n"):
        RigidityCalibration.from_dict({"paper_threshold_n": 40.0})


def test_quick_keeps_every_other_of_the_users_test_objects():
    objs = tuple(
        HandObjectSpec(name=f"can{i}", shape="cylinder", diameter_mm=50, mass_kg=0.2)
        for i in range(5)
    )
    quick = RigidityConfig(test_objects=objs).quick()
    assert [o.name for o in quick.test_objects] == ["can0", "can2", "can4"]
