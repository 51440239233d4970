"""Deformable hand objects: the reduced model used at evaluation scale.

MuJoCo's flex bodies model a soft object properly but cost far more per physics step than
a rigid object (:mod:`slipkit.hand.flex_reference`; timings in
``docs/deformable/flex_reference.md``), they need the ``discrete`` integrator (the hand
world uses ``implicitfast``) and their contacts are invisible to MuJoCo's tactile sensor.
The reduced model keeps the two things a grasp feels of a soft object:

1. **Compliance along the grasp axis.** The object is a rigid *core* (mass, free joint,
   touching the palm and the table) with two *skins*, copies of its shape on slide joints
   along the grasp axis, one facing each side of the grasp (finger 0 and its neighbour
   finger 1 touch the +y skin, the thumb, finger 2, the -y skin). A finger pressing on its
   skin pushes it in against a linear spring; the object's total compression between two
   fingers is the sum of the two skins' travel. The spring is set from the object's
   Young's modulus through a per-shape power law fitted to the flex model
   (:data:`SQUEEZE_LAW`, with the skin contact's compliance in series), and
   ``tests/test_deformable.py`` measures the reduced model's force-compression curve against
   the flex curves in the same squeeze harness. A joint limit at 40% of the half size is the
   core: the object cannot be squeezed flat.
2. **Contact area growing with compression.** A soft curved surface pressed flat by a link
   touches it over a patch, not a point: for a cylinder or sphere of radius R pushed in by
   d the chord half-length is ``sqrt(2 R d - d^2)``. The world spreads each skin contact over
   that patch along the link before the barometers see it (the rubber and the sensor model
   then respond as to a line load), which is what makes a soft object need more force for
   the same sensor reading. A flat box face already touches a link over its overlap.

What it leaves out (stated, not hidden): compliance across the grasp axis, bulging,
viscoelastic creep, and the patch's growth across the finger width.
"""

from __future__ import annotations

import math

import numpy as np

from slipkit.core.mjcf import fmt

__all__ = [
    "DEFORMABLE_SHAPES",
    "SQUEEZE_LAW",
    "squeeze_stiffness_n_m",
    "reduced_object_geoms",
    "patch_half_length_mm",
    "SKIN_NAMES",
]

#: Shapes that have a deformable version (the brick is the paper's rigid toy brick).
DEFORMABLE_SHAPES = ("cylinder", "sphere", "box")
#: Skin body names: the +y skin (fingers 0, 1) and the -y skin (finger 2).
SKIN_NAMES = ("skin_p", "skin_m")
#: Collision bits of the deformable case: fingers 0 and 1 (+y) and finger 2 (-y).
PLUS_BIT, MINUS_BIT = 16, 32
#: The skins' contacts: a harder impedance than the fingers' default (solimp 0.97-0.99,
#: weighted in by solmix), so a skin contact adds less compliance of its own than a finger
#: contact (docs/rigidity_evaluation/NOTES.md).
SKIN_CONTACT = 'solimp="0.97 0.99 0.001" solmix="100"'
#: Spring of the object's body between two finger links, per shape:
#: ``k = K_1E5 * (E / 100 kPa) ** EXPONENT`` N/mm. Fitted to the flex reference
#: (docs/deformable/flex_reference.md) at 3e4-1e6 Pa: secant stiffness at
#: 5-10 N, geometric mean of the 2- and 3-cell trilinear flex meshes, less the skin
#: contact's own compliance (the simulator adds that back, as it does to the flex). Not
#: linear in E: a curved surface's contact patch grows as it is pressed.
SQUEEZE_LAW = {"cylinder": (2.361, 0.863), "sphere": (1.387, 0.836), "box": (3.118, 0.995)}
#: Skin mass as a share of the object's mass (each).
SKIN_MASS_SHARE = 0.05
#: The skin's slide joint is given armature so its own frequency stays below this (a
#: faster skin chatters against the skin contact; docs/rigidity_evaluation/NOTES.md). The
#: static force-compression curve does not depend on it.
MAX_SKIN_OMEGA_RAD_S = 200.0
#: Travel limit of a skin as a share of the object's half size along the grasp axis.
MAX_COMPRESSION_SHARE = 0.4


def squeeze_stiffness_n_m(shape: str, youngs_modulus_pa: float) -> float:
    """Stiffness (N/m) of the object's body (the skin springs in series) between two
    finger links; the contacts add their own compliance in the simulation."""
    k_1e5, exponent = SQUEEZE_LAW[shape]
    return k_1e5 * 1e3 * (youngs_modulus_pa / 1e5) ** exponent


def reduced_object_geoms(
    shape: str,
    size: list[float],
    half_along_grasp_m: float,
    youngs_modulus_pa: float,
    mass_kg: float,
    contact: str,
    core_attrs: str = 'contype="13" conaffinity="14"',
) -> str:
    """The core geom and the two skin bodies of one deformable object (the contents of its
    body; the object's collision bits go on the core, the skins touch only the fingers
    with the bits :data:`PLUS_BIT` / :data:`MINUS_BIT`).

    ``size`` is the MJCF size of the shape's geom; the skins are copies of it. Each skin
    spring carries the full squeeze force, two in series give the squeeze stiffness, so a
    skin's stiffness is twice the object's.
    """
    core_mass = (1.0 - 2.0 * SKIN_MASS_SHARE) * mass_kg
    core = (
        f'<geom name="object" type="{shape}" size="{fmt(size)}" mass="{core_mass:.6g}" '
        f'{core_attrs} {contact} rgba=".2 .5 .9 1"/>'
    )
    k_side = 2.0 * squeeze_stiffness_n_m(shape, youngs_modulus_pa)
    m_skin = SKIN_MASS_SHARE * mass_kg
    armature = max(0.0, k_side / MAX_SKIN_OMEGA_RAD_S**2 - m_skin)
    damping = 2.0 * math.sqrt(k_side * (m_skin + armature))  # critically damped
    travel = MAX_COMPRESSION_SHARE * half_along_grasp_m
    out = [core]
    for name, axis, bit in (
        (SKIN_NAMES[0], "0 -1 0", PLUS_BIT),
        (SKIN_NAMES[1], "0 1 0", MINUS_BIT),
    ):
        out.append(
            f'<body name="{name}">'
            f'<joint name="{name}" type="slide" axis="{axis}" range="0 {travel:.6g}" '
            f'stiffness="{k_side:.6g}" springref="0" damping="{damping:.6g}" '
            f'armature="{armature:.6g}" solreflimit="0.002 1"/>'
            f'<geom name="{name}" type="{shape}" size="{fmt(size)}" mass="{m_skin:.6g}" '
            f'contype="0" conaffinity="{bit}" {contact} {SKIN_CONTACT} rgba=".4 .8 .5 .5"/>'
            "</body>"
        )
    return "\n        ".join(out)


def patch_half_length_mm(shape: str, radius_mm: float, compression_mm):
    """Half-length along the link of the patch a skin touches a flat link with, for one
    compression or an array of them (mm)."""
    d = np.minimum(np.asarray(compression_mm, float), radius_mm)
    if shape not in ("cylinder", "sphere"):
        return np.zeros_like(d)
    return np.where(d > 0.0, np.sqrt(np.maximum(0.0, 2.0 * radius_mm * d - d * d)), 0.0)
