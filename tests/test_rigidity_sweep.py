"""Issue 13: the detection limit rests on the sweep's grasps per modulus; the report also
gives the limit from the sweep's first 3 grasps (the earlier default) and the accuracy
within it, so a moved limit shows next to the score it moves."""

from __future__ import annotations

import math

import pytest

from slipkit.hand.experiments.rigidity_calibration import RigidityCalibration
from slipkit.hand.experiments.rigidity_report import summarise

_CAL = RigidityCalibration(
    paper_threshold_n=20.0,
    paper_calibration_accuracy=1.0,
    compliance_threshold_mm_n=0.1,
    stiffness_calibration_accuracy=1.0,
    calibration_grasps=0,
)


def _row(split, seed, k, compliance, name="cyl"):
    """One recorded grasp (a probe record's fields) of a cylinder of squeeze stiffness
    ``k`` N/mm (None: rigid) whose compliance read ``compliance`` mm/N."""
    return {
        "split": split, "object_name": name, "seed": seed, "shape": "cylinder",
        "deformable": k is not None, "true_stiffness_n_mm": k,
        "youngs_modulus_kpa": 0.0 if k is None else 100.0 * k, "mass_kg": 0.1,
        "grasp_depth_mm": 35.0, "probe_time_s": 1.0, "touch_failed": False,
        "probe_failed": False, "load_change_n": [20.0, 20.0], "final_load_n": [30.0, 30.0],
        "distal_curl_load_n": 37.5, "paper_score_n": 20.0, "motor_travel_rad": [0.1, 0.1],
        "firm_reached": True, "touch_rules": {"0": "pressure", "2": "pressure"},
        "second_squeeze": False, "compliance_mm_n": compliance,
        "compliance_stderr_mm_n": 0.01, "estimate_samples": 50, "probe_compression_mm": 0.0,
        "stiffness_estimate_n_mm": 1.0 / compliance if compliance else None,
    }  # fmt: skip


def _sweep(k, called):
    """Nine grasps of one modulus: the first ``called`` read deformable (0.2 mm/N), the
    rest rigid (0.05 mm/N)."""
    return [_row("sweep", 30_000 + i, k, 0.2 if i < called else 0.05) for i in range(9)]


def test_the_limit_from_the_first_three_sweep_grasps_is_reported_with_its_score():
    # 10 N/mm: all nine called deformable; 20 N/mm: the first two of nine (the two
    # high-reading grasps), so the first three say 67% and all nine 22%
    sweep = _sweep(10.0, 9) + _sweep(20.0, 2) + _sweep(40.0, 0)
    # a test object at 18 N/mm read rigid: within the three-grasp limit, beyond the other
    test = [_row("test", 10_000 + i, 18.0, 0.05, name="soft") for i in range(3)]
    test += [_row("test", 10_100 + i, None, 0.0, name="rigid") for i in range(3)]
    s = summarise(_CAL, test, [], sweep)
    lim = s.detection_limit
    # log-interpolated 50% crossings: all nine between 10 and 20 N/mm, three between 20 and 40
    full = math.exp(math.log(10.0) + (1.0 - 0.5) / (1.0 - 2 / 9) * math.log(2.0))
    few = math.exp(math.log(20.0) + (2 / 3 - 0.5) / (2 / 3) * math.log(2.0))
    assert lim["per_shape_n_mm"]["cylinder"] == pytest.approx(full)
    assert lim["fewer_grasps"]["per_shape_n_mm"]["cylinder"] == pytest.approx(few)
    assert full < 18.0 < few
    # all nine: the soft object is beyond the limit, the rigid grasps all right
    assert s.all_grasps["stiffness_within_limit"]["n"] == 3
    assert s.all_grasps["stiffness_within_limit"]["accuracy"] == 1.0
    # the first three: it is within, and its three grasps are errors
    within_few = lim["fewer_grasps"]["stiffness_within_limit"]
    assert within_few["n"] == 6 and within_few["accuracy"] == pytest.approx(0.5)


def test_a_sweep_of_three_grasps_has_no_second_limit():
    s = summarise(_CAL, [_row("test", 1, None, 0.0)], [], [
        _row("sweep", 30_000 + i, k, 0.2 if k < 15 else 0.05) for k in (10.0, 20.0)
        for i in range(3)
    ])  # fmt: skip
    assert s.detection_limit["fewer_grasps"] is None
    assert s.detection_limit["per_shape_n_mm"]["cylinder"] == pytest.approx(
        math.exp(math.log(10.0) + 0.5 * math.log(2.0))
    )
