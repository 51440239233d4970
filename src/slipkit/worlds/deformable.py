"""Deformable hand objects: the reduced model used at evaluation scale.

MuJoCo's flex bodies model a soft object properly but run at about 1.5x real time in the
hand world's setting (see :mod:`slipkit.worlds.flex_reference` and
``docs/deformable/flex_reference.md``), too slow for hundreds of grasps on 2 cores. The
reduced model keeps the two things a grasp feels of a soft object:

1. **Compliance along the grasp axis.** The object is a rigid *core* (mass, free joint,
   touching the palm and the table) with two *skins*, copies of its shape on slide joints
   along the grasp axis, one facing each side of the grasp (finger 0 and its neighbour
   finger 1 touch the +y skin, the thumb, finger 2, the -y skin). A finger pressing on its
   skin pushes it in against a linear spring; the object's total compression between two
   fingers is the sum of the two skins' travel. The spring is set from the object's
   Young's modulus through a per-shape factor measured on the flex model
   (:data:`SHAPE_FACTOR`, squeeze stiffness ``k = factor * E * REFERENCE_LENGTH_M``), and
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

from slipkit.worlds.mjcf import fmt

__all__ = [
    "DEFORMABLE_SHAPES",
    "SHAPE_FACTOR",
    "REFERENCE_LENGTH_M",
    "squeeze_stiffness_n_m",
    "skin_bodies_xml",
    "patch_half_length_mm",
    "SKIN_NAMES",
]

#: Shapes that have a deformable version (the brick is the paper's rigid toy brick).
DEFORMABLE_SHAPES = ("cylinder", "sphere", "box")
#: Skin body names: the +y skin (fingers 0, 1) and the -y skin (finger 2).
SKIN_NAMES = ("skin_p", "skin_m")
#: Collision bits of the deformable case: fingers 0 and 1 (+y) and finger 2 (-y).
PLUS_BIT, MINUS_BIT = 16, 32
#: Reference length of the stiffness law (the finger link's width).
REFERENCE_LENGTH_M = 0.02
#: Squeeze stiffness between two finger links per (E x reference length), per shape; from
#: the flex reference (docs/deformable/flex_reference.md), secant at 5-10 N.
SHAPE_FACTOR = {"cylinder": 1.0, "sphere": 1.0, "box": 1.0}
#: Skin mass as a share of the object's mass (each).
SKIN_MASS_SHARE = 0.05
#: The skin's slide joint is given armature so its own frequency stays below this
#: (explicit springs need omega * dt well below 2 at the 1 ms step).
MAX_SKIN_OMEGA_RAD_S = 600.0
#: Travel limit of a skin as a share of the object's half size along the grasp axis.
MAX_COMPRESSION_SHARE = 0.4


def squeeze_stiffness_n_m(shape: str, youngs_modulus_pa: float) -> float:
    """Stiffness (N/m) of the object squeezed between two finger links (both sides)."""
    return SHAPE_FACTOR[shape] * youngs_modulus_pa * REFERENCE_LENGTH_M


def skin_bodies_xml(
    shape: str,
    size: list[float],
    half_along_grasp_m: float,
    youngs_modulus_pa: float,
    mass_kg: float,
    contact: str,
) -> str:
    """The two skin bodies (children of the object body) for one deformable object.

    ``size`` is the MJCF size of the shape's geom; the skins are copies of it. Each skin
    spring carries the full squeeze force, two in series give the squeeze stiffness, so a
    skin's stiffness is twice the object's.
    """
    k_side = 2.0 * squeeze_stiffness_n_m(shape, youngs_modulus_pa)
    m_skin = SKIN_MASS_SHARE * mass_kg
    armature = max(0.0, k_side / MAX_SKIN_OMEGA_RAD_S**2 - m_skin)
    damping = 2.0 * math.sqrt(k_side * (m_skin + armature))  # critically damped
    travel = MAX_COMPRESSION_SHARE * half_along_grasp_m
    out = []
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
            f'contype="0" conaffinity="{bit}" {contact} rgba=".4 .8 .5 .5"/>'
            "</body>"
        )
    return "\n        ".join(out)


def patch_half_length_mm(shape: str, radius_mm: float, compression_mm: float) -> float:
    """Half-length along the link of the patch a skin touches a flat link with."""
    if shape not in ("cylinder", "sphere") or compression_mm <= 0.0:
        return 0.0
    d = min(compression_mm, radius_mm)
    return math.sqrt(max(0.0, 2.0 * radius_mm * d - d * d))
