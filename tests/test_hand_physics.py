"""The hand world against its physical laws (paper 001, issue 11), with their tolerances.

Each test is one law of ``slipkit.hand.experiments.physics`` on a small, seeded sweep:
the friction law with the fingers' contact geometry, the sphere's squeeze-out, the
barometers' response on and between sensors, the convergence in the physics step.
"""

import dataclasses
import math

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.validation import write_physics_report
from slipkit.hand.experiments import physics
from slipkit.hand.experiments.physics import (
    HandPhysicsConfig,
    friction_utilisation,
    run_hand_physics,
)
from slipkit.hand.interface import HandCommand
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.world import HandWorld, ObjectContacts

G = 9.81
CFG = HandPhysicsConfig(seed=0)


def _two_contacts(theta_deg: float, n: float, mu: float = 0.8) -> ObjectContacts:
    """Two point contacts, mirrored about the grasp axis, normals tilted by theta towards
    the palm, the centre of mass on their line (hand frame = world frame, approach axis x,
    grasp axis y)."""
    th = math.radians(theta_deg)
    normals = np.array([[-math.sin(th), -math.cos(th), 0.0], [-math.sin(th), math.cos(th), 0.0]])
    return ObjectContacts(
        finger=np.array([0, 2]),
        link=np.array([0, 0]),
        pos_m=np.array([[0.0, 0.025, 0.0], [0.0, -0.025, 0.0]]),
        normal=normals,
        normal_force_n=np.array([n, n]),
        friction=np.array([[mu, 1e-3], [mu, 1e-3]]),
        com_m=np.zeros(3),
        mass_kg=0.3,
        hand_rotation=np.eye(3),
        palm_m=np.zeros(3),
    )


@pytest.mark.parametrize("theta_deg", [0.0, 12.0])
def test_friction_utilisation_reproduces_the_wedge_laws(theta_deg):
    mu, mg, th = 0.8, 0.3 * G, math.radians(theta_deg)
    # fingers down: the weight along +x (out of the hand), the tilted normals carry part of it
    down = mg / (2.0 * (mu * math.cos(th) + math.sin(th)))
    assert friction_utilisation(_two_contacts(theta_deg, down), np.array([mg, 0, 0])) == (
        pytest.approx(1.0, abs=2e-3)
    )
    # fingers horizontal: the weight across the finger width, the wedge's push costs friction
    across = mg / (2.0 * math.sqrt(mu**2 - math.tan(th) ** 2))
    assert friction_utilisation(_two_contacts(theta_deg, across), np.array([0, 0, mg])) == (
        pytest.approx(1.0, abs=2e-3)
    )
    # gravity off: the normals alone need tan(theta) / mu of the friction
    assert friction_utilisation(_two_contacts(theta_deg, 2.0), np.zeros(3)) == pytest.approx(
        math.tan(th) / mu, abs=2e-3
    )


def test_least_holding_grip_follows_the_friction_law_with_the_contact_geometry():
    cfg = dataclasses.replace(CFG, masses_kg=(0.3,), hold_objects=CFG.hold_objects[:1])
    check = dataclasses.replace(cfg, rolls_deg=(0.0, 90.0))
    law = physics.check_holding_force(check, progress=lambda _m: None)
    assert law.passed, [(m.conditions, m.predicted, m.measured) for m in law.measurements]
    by_roll = {m.conditions["roll_deg"]: m for m in law.measurements}
    assert all(abs(m.error) <= 0.2 for m in law.measurements)
    textbook = 0.3 * G / (2 * 0.8)
    # fingers down the converging links carry part of the weight: well under m g / (2 mu)
    assert by_roll[0.0].measured < 0.9 * textbook and by_roll[0.0].predicted < 0.9 * textbook
    # fingers horizontal the wedge's push and the weight's lever cost friction: above it
    assert by_roll[90.0].measured > 1.05 * textbook and by_roll[90.0].predicted > 1.05 * textbook


def test_rigid_sphere_squeezed_out_at_the_tips_drawn_in_or_held_as_the_geometry_says():
    out = physics._squeeze_trial(CFG, 120.0, 1.0, 0.3)  # tips under the sphere, slippery
    drawn = physics._squeeze_trial(CFG, 80.0, 2.5, 0.3)  # distal links curled over it
    held = physics._squeeze_trial(CFG, 40.0, 2.5, 0.8)  # on the proximal links, grippy
    signed, travel, angle = out
    assert signed > 1.1 and angle > math.degrees(math.atan(0.3)) and travel > 20.0
    signed, travel, angle = drawn
    assert signed < -1.1 and angle < -math.degrees(math.atan(0.3)) and travel < -10.0
    signed, travel, _angle = held
    assert abs(signed) < 0.5 and abs(travel) < 1.0


def test_barometer_response_on_and_between_sensors_follows_the_sensor_model():
    law = physics.check_barometer_response(CFG, progress=lambda _m: None)
    assert law.passed and all(abs(m.error) <= 0.1 for m in law.measurements)
    v = law.extra
    between = v["between sensors: reading per N"] / v["on sensor: reading per N"]
    spread, half_pitch = CFG.world.sensors.spread_mm, CFG.world.sensors.pitch_mm / 2
    assert between == pytest.approx(math.exp(-(half_pitch**2) / (2 * spread**2)), rel=0.05)
    # along the row a response is flat on its sensor and steep between two: faster there
    along = "change per N per mm along the row"
    assert v[f"between sensors: {along}"] > 5.0 * v[f"on sensor: {along}"]
    # across the row both fall off the same way, the one between sensors at its weaker level
    across = "change per N per mm across the row"
    assert v[f"between sensors: {across}"] < 0.5 * v[f"on sensor: {across}"]
    assert "but not for slips along it" in law.notes


def test_halving_the_physics_step_keeps_the_holding_grip_and_the_slip():
    cfg = dataclasses.replace(
        CFG, masses_kg=(0.3,), hold_objects=CFG.hold_objects[:1], timestep_rolls_deg=(90.0,)
    )
    law = physics.check_timestep(cfg, progress=lambda _m: None)
    assert law.passed, [(m.conditions["what"], m.predicted, m.measured) for m in law.measurements]
    grips = [m for m in law.measurements if "grip" in m.conditions["what"]]
    assert len(grips) == 2 and all(abs(m.error) <= 0.1 for m in grips)


def test_touch_sensors_carry_the_solvers_normal_forces_and_the_suite_writes_its_report(tmp_path):
    world = HandWorld()
    world.reset(seed=3, movement=lift_hold_carry(90.0))
    for _ in range(60):
        world.step(HandCommand(motor_position_rad=(1.5, 0.0, 1.5)))
    contacts = world.object_contacts()
    per_finger = [contacts.normal_force_n[contacts.finger == k].sum() for k in range(3)]
    touch = world.data.sensordata[:6].reshape(3, 2).sum(axis=1)
    assert per_finger[0] > 1.0 and touch == pytest.approx(per_finger, rel=1e-9, abs=1e-9)
    checks = run_hand_physics(CFG, tmp_path, progress=lambda _m: None, laws=["barometer_response"])
    assert [c.law for c in checks] == ["barometer_response"] and checks[0].robot == "hand"
    assert (tmp_path / checks[0].plot).stat().st_size > 5000
    report = write_physics_report(checks, tmp_path).read_text()
    assert "barometer response on and between sensors" in report


def test_bad_physics_config_and_unknown_law_are_refused_by_name(tmp_path):
    with pytest.raises(ConfigError, match=r"hold_tolerance_rel"):
        HandPhysicsConfig(hold_tolerance_rel=0.0)
    with pytest.raises(ConfigError, match=r"squeeze_object"):
        HandPhysicsConfig(squeeze_object=CFG.hold_objects[0])
    with pytest.raises(ConfigError, match="unknown hand law 'creep'"):
        run_hand_physics(CFG, tmp_path, laws=["creep"])
    quick = CFG.quick()
    assert len(quick.squeeze_depths_mm) < len(CFG.squeeze_depths_mm)
