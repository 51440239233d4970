"""Issue 13, rigidity near the detection limit: the compliance estimate's standard error,
the second squeeze it triggers, the two squeezes' weighting, the force-balance filter and
contacts no sensor sees."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slipkit.hand.control.rigidity import (
    GraspRecord,
    RigidityProbe,
    RigidityProbeConfig,
    StiffnessEstimator,
)
from slipkit.hand.experiments.episode import Phase, run_episode, start_episode
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld

_R, _KP, _NOISE = 0.008, 0.05, 0.002


def _squeeze(k_obj, d, forces, seed=0, noise=_NOISE, sensor=3, pressure=True):
    """Synthetic samples of a free object between two fingers (lever ``d`` m, squeeze
    stiffness ``k_obj`` N/mm, half its compression on each side, encoder noise)."""
    rng = np.random.default_rng(seed)
    out = []
    for f in forces:
        theta = 0.2 + (f / k_obj / 2.0) / (d * 1e3)
        pres = np.zeros((3, 5))
        if pressure:
            pres[[0, 2], sensor] = 20.0 * f
        angle = np.full(3, theta) + noise * rng.standard_normal(3)
        out.append((np.full(3, (_KP * theta + f * d) / _R), angle, pres))
    return out


def test_standard_error_is_the_spread_of_the_estimate_under_encoder_noise():
    forces = np.linspace(0.5, 5.0, 60)
    est = StiffnessEstimator()
    fits = [est.estimate(GraspRecord(squeeze=_squeeze(8.0, 0.042, forces, s))) for s in range(40)]
    c = np.array([e.compliance_mm_n for e in fits])
    se = np.array([e.stderr_mm_n for e in fits])
    # the sum of both links' closing carries sqrt(2) encoder noises, at a 42 mm lever
    theory = math.sqrt(2) * _NOISE * 42.0 / math.sqrt(np.sum((forces - forces.mean()) ** 2))
    assert np.mean(se) == pytest.approx(theory, rel=0.15)
    assert np.std(c) == pytest.approx(theory, rel=0.35)
    assert np.mean(c) == pytest.approx(1 / 8.0, abs=2 * theory)


def test_two_squeezes_are_weighted_by_their_inverse_variance():
    est = StiffnessEstimator()
    short = _squeeze(8.0, 0.042, np.linspace(1.0, 2.0, 15), seed=1)
    long = _squeeze(8.0, 0.042, np.linspace(1.0, 2.0, 60), seed=2)
    a = est.estimate(GraspRecord(squeeze=short))
    b = est.estimate(GraspRecord(squeeze=long))
    both = est.estimate(GraspRecord(first_squeeze=short, squeeze=long))
    w = np.array([a.stderr_mm_n, b.stderr_mm_n]) ** -2.0
    assert both.compliance_mm_n == pytest.approx(
        (w[0] * a.compliance_mm_n + w[1] * b.compliance_mm_n) / w.sum()
    )
    assert both.stderr_mm_n == pytest.approx(w.sum() ** -0.5)
    assert both.stderr_mm_n < min(a.stderr_mm_n, b.stderr_mm_n)
    assert both.samples == 75
    # a squeeze with no estimate leaves the other's
    none = est.estimate(GraspRecord(first_squeeze=short[:2], squeeze=long))
    assert none.compliance_mm_n == pytest.approx(b.compliance_mm_n)


def test_closing_where_one_finger_stops_carrying_force_is_not_compression():
    """A rigid object (1000 N/mm) squeezed until finger 2 stops; finger 0 then pushes on
    (its motor load 1 N up per sample) and closes 1 mm while finger 2's force stays: the
    object turns against the palm (a shallow grasp of a brick does this)."""
    rigid = _squeeze(1000.0, 0.040, np.linspace(0.5, 4.0, 50), noise=0.0005)
    load, angle, pres = rigid[-1]
    extra = []
    for i in range(1, 13):
        ld, an, pr = load.copy(), angle.copy(), pres.copy()
        ld[0] += 1.0 * i
        an[0] += 0.025 * i / 12  # 1 mm at the 40 mm lever
        pr[0, 3] += 1.0 * i
        extra.append((ld, an, pr))
    rec = GraspRecord(squeeze=rigid + extra)
    balanced = StiffnessEstimator().estimate(rec)
    blind = StiffnessEstimator(max_imbalance=math.inf).estimate(rec)
    assert blind.samples == 62 and balanced.samples < 60
    assert blind.compliance_mm_n > 0.1  # would read deformable (thresholds: about 0.1)
    # the samples past a 30% force difference are left out; those before it still carry
    # some of the turn
    assert abs(balanced.compliance_mm_n) < min(0.08, 0.5 * blind.compliance_mm_n)
    # an offset between the fingers' forces (finger 2's return spring stiffer than the
    # model's: 0.02 N m less tendon torque reaches its contact) is no parting: every
    # sample stays
    offset = [(np.where(np.arange(3) == 2, ld - 0.02 / _R, ld), an, pr) for ld, an, pr in rigid]
    kept = StiffnessEstimator().estimate(GraspRecord(squeeze=offset))
    assert kept.samples == 50 and abs(kept.compliance_mm_n) < 0.01


def test_a_pressure_touch_whose_contact_no_sensor_sees_uses_the_link_end():
    # a sensor's noise fired the pressure rule on finger 2, but its contact sits past the
    # last sensor (no pressure through the squeeze): its lever is the link's length
    seen = _squeeze(5.0, 0.062, np.linspace(0.5, 4.0, 60), seed=3, sensor=4)
    unseen = _squeeze(5.0, 0.062, np.linspace(0.5, 4.0, 60), seed=3, pressure=False)
    rec = GraspRecord(
        squeeze=[(ld, an, np.where(np.arange(3)[:, None] == 2, p2, p0))
                 for (ld, an, p0), (_, _, p2) in zip(seen, unseen, strict=True)],
        touch_rules={0: "pressure", 2: "pressure"},
    )  # fmt: skip
    est = StiffnessEstimator().estimate(rec)
    # finger 0's lever is sensor 4 (53 mm), finger 2's the link end (62 mm): mean within
    assert est.stiffness_n_mm == pytest.approx(5.0, rel=0.2)
    assert est.samples == 60


def _probe(stderr_mm_n: float) -> GraspRecord:
    obj = HandObjectSpec(name="ball", shape="sphere", diameter_mm=56, mass_kg=0.12)
    world = HandWorld()
    obs, _ = start_episode(
        world, obj, 0, object_seed=1, mass_spread=0.0, depth_jitter_mm=0.0,
        movement=lift_hold_carry(0.0),
    )  # fmt: skip
    cfg = RigidityProbeConfig(second_squeeze_stderr_mm_n=stderr_mm_n)
    probe = RigidityProbe(cfg, world.control_dt_s, StiffnessEstimator())
    run_episode(world, obs, [Phase(probe, 4000)])
    return probe.diagnostics().record


def test_an_uncertain_grasp_is_squeezed_again_and_the_estimate_tightens():
    once = _probe(10.0)  # no first squeeze is that uncertain
    assert not once.second_squeeze and not once.first_squeeze
    twice = _probe(1e-6)  # every first squeeze is
    assert twice.second_squeeze and len(twice.squeeze) > 2 * len(twice.first_squeeze)
    est = StiffnessEstimator()
    first = est.fit(twice.arrays(first=True), twice.touch_rules)
    both = est.estimate(twice)
    assert both.stderr_mm_n < 0.7 * first.stderr_mm_n
    # a rigid ball: both read stiff
    assert abs(both.compliance_mm_n) < 0.05 and abs(first.compliance_mm_n) < 0.05
