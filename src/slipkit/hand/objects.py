"""Objects for the hand world (paper 001): the foundation's object-file schema, extended.

The paper grasped cylindrical, spherical, rectangular and complex (toy brick) objects. An
object file is one object or a set, YAML or JSON, exactly like the pivot world's files::

    objects:
      - name: can
        shape: cylinder
        diameter_mm: 60
        length_mm: 110
        mass_kg: 0.25
        friction: 0.8
      - name: brick
        shape: brick          # a 2x4 toy brick: a box with studs on the face a finger grips
        length_mm: 64
        width_mm: 32
        height_mm: 38
        mass_kg: 0.2

Geometry in the hand frame (see :mod:`slipkit.hand.world`): the fingers close along the
grasp axis y, the object's ``height_mm`` (box/brick) or diameter (cylinder, sphere) lies
along it; ``length_mm`` runs along z (the finger width direction, the cylinder's axis) and
``width_mm`` along x (the approach direction). Fields not given take the defaults of
:class:`HandObjectSpec`; unknown fields and values out of range are refused with the
field's name and its allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.objects import load_spec, load_spec_set

__all__ = [
    "HandObjectSpec",
    "load_hand_object",
    "load_hand_object_set",
    "DEFAULT_HAND_OBJECTS",
    "bundled_object_set",
]

_BUNDLED = Path(__file__).resolve().parent / "bundled"

SHAPES = ("cylinder", "sphere", "box", "brick")


@dataclass(frozen=True)
class HandObjectSpec:
    """A rigid object grasped between two opposing fingers of the hand."""

    name: str = param("cylinder", doc="Free label used in reports.")
    shape: str = param(
        "cylinder",
        choices=SHAPES,
        doc="cylinder (axis along the finger width), sphere, box, or brick (a box with "
        "2x4 studs on the face gripped by finger 1: a complex, sharp-edged shape).",
    )
    diameter_mm: float = param(
        50.0, unit="mm", ge=20.0, le=110.0, doc="Cylinder and sphere diameter (grasp axis)."
    )
    length_mm: float = param(
        100.0, unit="mm", ge=20.0, le=250.0, doc="Cylinder length, box/brick size along z."
    )
    width_mm: float = param(
        40.0, unit="mm", ge=10.0, le=120.0, doc="Box/brick size along the approach axis x."
    )
    height_mm: float = param(
        50.0, unit="mm", ge=10.0, le=110.0, doc="Box/brick size along the grasp axis y."
    )
    stud_mm: float = param(
        4.0, unit="mm", ge=1.0, le=10.0, doc="Brick stud height (stud diameter: 2.4 x this)."
    )
    mass_kg: float = param(0.2, unit="kg", ge=0.01, le=2.0, doc="Total mass.")
    friction: float = param(
        0.8, ge=0.1, le=2.0, doc="Sliding friction coefficient against the finger rubber."
    )
    grasp_depth_mm: float = param(
        38.0,
        unit="mm",
        ge=10.0,
        le=120.0,
        doc="Distance from the palm to the object's centre along the approach axis.",
    )
    contact_timeconst_s: float = param(
        0.004, unit="s", ge=0.001, le=0.05, doc="Contact softness (MuJoCo solref time constant)."
    )
    youngs_modulus_kpa: float = param(
        0.0,
        unit="kPa",
        ge=0.0,
        le=5000.0,
        doc="Young's modulus of a deformable object (foam ~10-100, soft rubber ~1000); "
        "0 = rigid. Deformable cylinders, spheres and boxes use the reduced model of "
        "slipkit.hand.deformable.",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.youngs_modulus_kpa > 0.0 and self.shape == "brick":
            raise ConfigError(
                f"object {self.name!r}: youngs_modulus_kpa = {self.youngs_modulus_kpa:g} "
                "needs shape cylinder, sphere or box (the brick is rigid; 0 = rigid)"
            )

    @property
    def deformable(self) -> bool:
        return self.youngs_modulus_kpa > 0.0

    @property
    def squeeze_stiffness_n_mm(self) -> float:
        """Stiffness of the object squeezed between two finger links (inf when rigid)."""
        if not self.deformable:
            return math.inf
        from slipkit.hand.deformable import squeeze_stiffness_n_m

        return squeeze_stiffness_n_m(self.shape, self.youngs_modulus_kpa * 1e3) * 1e-3

    def with_(self, **changes) -> HandObjectSpec:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def randomised(
        self, rng: np.random.Generator, mass_spread: float, depth_jitter_mm: float
    ) -> HandObjectSpec:
        """This object for one trial: mass x U(1 - s, 1 + s), grasp depth + U(-j, j) mm
        (contacts on and between sensors), clipped to the fields' ranges."""
        s, j = mass_spread, depth_jitter_mm
        return self.with_(
            mass_kg=float(np.clip(self.mass_kg * rng.uniform(1 - s, 1 + s), 0.01, 2.0)),
            grasp_depth_mm=float(np.clip(self.grasp_depth_mm + rng.uniform(-j, j), 10.0, 120.0)),
        )

    @property
    def grasp_size_mm(self) -> float:
        """Size along the grasp axis (what the fingers close on)."""
        if self.shape in ("cylinder", "sphere"):
            return self.diameter_mm
        if self.shape == "brick":
            return self.height_mm + self.stud_mm
        return self.height_mm


#: The paper's four kinds of object, sized for the Reflex-class hand.
DEFAULT_HAND_OBJECTS: tuple[HandObjectSpec, ...] = (
    HandObjectSpec(name="cylinder", shape="cylinder", diameter_mm=50, length_mm=100, mass_kg=0.3),
    HandObjectSpec(name="sphere", shape="sphere", diameter_mm=56, mass_kg=0.25, grasp_depth_mm=40),
    HandObjectSpec(
        name="box",
        shape="box",
        width_mm=40,
        length_mm=80,
        height_mm=64,
        mass_kg=0.3,
        grasp_depth_mm=32,
    ),
    HandObjectSpec(
        name="brick",
        shape="brick",
        width_mm=32,
        length_mm=64,
        height_mm=44,
        stud_mm=4.0,
        mass_kg=0.25,
        grasp_depth_mm=28,
    ),
)


def load_hand_object(path: str | Path) -> HandObjectSpec:
    """Load one hand object from a YAML/JSON file (a mapping of :class:`HandObjectSpec`)."""
    return load_spec(HandObjectSpec, path, set_loader="load_hand_object_set")


def load_hand_object_set(path: str | Path) -> list[HandObjectSpec]:
    """Load a set (``objects: [...]``) or a single hand object from a YAML/JSON file."""
    return load_spec_set(HandObjectSpec, path)


def bundled_object_set(name: str) -> tuple[HandObjectSpec, ...]:
    """A set shipped with slipkit, ``hand/bundled/<name>.yaml`` (e.g. ``rigidity_test``)."""
    path = _BUNDLED / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in _BUNDLED.glob("*.yaml")))
        raise ConfigError(f"bundled object set {name!r} is not known; allowed: {known}")
    return tuple(load_hand_object_set(path))
