"""The documented object distribution of the pivot gripper, and its sampler.

What a lab bench holds for a Robotiq 2F-85-class gripper with 20 x 35 mm pads: boxes and
cylinders of 0.05-0.5 kg, 120-300 mm long, gripped off their centre of mass, with a pad
friction of 0.4-1.5. The ranges of the sizes the pads see follow from the gripper
(:mod:`slipkit.pivot.world`):

* ``width_mm`` (in-plane, across the pad): 8-18 mm, inside the pad's 20 mm taxel height so
  the footprint's edges show on the 4 x 7 image (the touch estimate reads the footprint);
* ``thickness_mm`` (squeezed between the fingers): 13-30 mm. From 12.5 mm the reset's firm
  hold (``hold_force_n``, 25 N, i.e. 12.5 mm of the compliant servo's travel beyond
  contact) is reachable within the 85 mm stroke; the fully closed gripper presses with the
  servo stiffness times the thickness (26-60 N at 2000 N/m, under the 235 N force limit);
* a cylinder's diameter is its thickness and its width (``ObjectSpec``);
* ``grasp_offset`` is a fraction of the largest offset ``ObjectSpec`` allows
  (``length_mm / 2 - 10``), so every draw is a valid object.

Every range is a field of :class:`PivotObjectDistribution` (documented, validated);
:func:`sample` draws from it. Draws are reproducible and prefix-stable: object ``i`` of
seed ``s`` comes from its own generator ``default_rng([s, i])`` and is named
``s{s}_{i:03d}_{shape}``, so ``sample(5, s)`` is the start of ``sample(50, s)`` and the
names of two seeds never collide.

Seed policy
-----------
Objects a model or a calibration is trained on and objects it is evaluated on never share a
seed: **training seeds are 0 .. TRAINING_SEED_LIMIT - 1 (9999), evaluation seeds are
TRAINING_SEED_LIMIT (10000) and up.** :func:`training_objects` refuses an evaluation seed
and :func:`evaluation_objects` a training seed (:class:`ConfigError`, exit code 2 from the
CLI); demonstrations drawn from the distribution (``slipkit collect``) and the look-ahead
calibration go through :func:`training_objects`, the unseen-object benchmark through
:func:`evaluation_objects`. :func:`sample` (``slipkit objects sample``) takes any seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.pivot.objects import ObjectSpec

__all__ = [
    "PivotObjectDistribution",
    "DEFAULT_DISTRIBUTION",
    "TRAINING_SEED_LIMIT",
    "sample",
    "object_at",
    "training_objects",
    "evaluation_objects",
    "check_training_seed",
    "check_evaluation_seed",
    "check_ranges",
]

#: Seeds below this draw training objects; seeds from it on draw evaluation objects.
TRAINING_SEED_LIMIT = 10_000

#: ObjectSpec's rule: the grasp point stays 10 mm inside the object's end
_END_MARGIN_MM = 10.0

_RANGES = ("mass_kg", "length_mm", "width_mm", "thickness_mm", "grasp_offset_fraction", "friction")


@dataclass(frozen=True)
class PivotObjectDistribution:
    """Uniform ranges ``(low, high)`` of every object parameter, and the share of cylinders."""

    cylinder_fraction: float = param(
        0.3, ge=0.0, le=1.0, doc="Share of cylinders (round rods); the rest are boxes."
    )
    mass_kg: tuple[float, ...] = param(
        (0.05, 0.5), unit="kg", ge=0.01, le=2.0, doc="Total mass, uniform."
    )
    length_mm: tuple[float, ...] = param(
        (120.0, 300.0), unit="mm", ge=60.0, le=500.0, doc="Length along the long axis, uniform."
    )
    width_mm: tuple[float, ...] = param(
        (8.0, 18.0),
        unit="mm",
        ge=4.0,
        le=30.0,
        doc="Box: in-plane width seen by the pads (inside the pad's 20 mm taxel height).",
    )
    thickness_mm: tuple[float, ...] = param(
        (13.0, 30.0),
        unit="mm",
        ge=4.0,
        le=30.0,
        doc="Size between the fingers (a cylinder's diameter); from 12.5 mm the reset's "
        "25 N hold is within the stroke.",
    )
    grasp_offset_fraction: tuple[float, ...] = param(
        (0.25, 0.75),
        ge=0.0,
        le=1.0,
        doc="Grasp offset from the centre of mass as a fraction of the largest valid one "
        "(length_mm / 2 - 10 mm), uniform.",
    )
    friction: tuple[float, ...] = param(
        (0.4, 1.5), ge=0.05, le=2.0, doc="Sliding friction coefficient, pad on object, uniform."
    )

    def __post_init__(self) -> None:
        validate(self)
        check_ranges(self, _RANGES)

    def draw(self, rng: np.random.Generator, prefix: str) -> ObjectSpec:
        """One object from ``rng``, named ``{prefix}_{shape}`` (values rounded to 0.1 mm,
        1 g and 0.01 of friction)."""
        u = lambda r: float(rng.uniform(r[0], r[1]))  # noqa: E731
        shape = "cylinder" if rng.random() < self.cylinder_fraction else "box"
        mass = round(u(self.mass_kg), 3)
        length = round(u(self.length_mm), 1)
        thickness = round(u(self.thickness_mm), 1)
        width = thickness if shape == "cylinder" else round(u(self.width_mm), 1)
        max_offset = length / 2 - _END_MARGIN_MM
        offset = min(round(u(self.grasp_offset_fraction) * max_offset, 1), max_offset)
        return ObjectSpec(
            name=f"{prefix}_{shape}",
            shape=shape,
            length_mm=length,
            width_mm=width,
            thickness_mm=thickness,
            mass_kg=max(mass, 0.01),
            grasp_offset_mm=offset,
            friction=round(u(self.friction), 2),
        )


def check_ranges(cfg, names: tuple[str, ...]) -> None:
    """Each field of ``names`` is a range ``(low, high)`` with ``low <= high``."""
    for name in names:
        lo_hi = getattr(cfg, name)
        if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
            raise ConfigError(
                f"{name} = {tuple(lo_hi)!r} must be a range (low, high) with low <= high"
            )


DEFAULT_DISTRIBUTION = PivotObjectDistribution()


def _check_n(n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10000:
        raise ConfigError(f"n = {n!r} is out of range: allowed [1, 10000] objects")


def sample(
    n: int, seed: int, dist: PivotObjectDistribution | None = None
) -> tuple[ObjectSpec, ...]:
    """``n`` objects drawn from ``dist`` (default :data:`DEFAULT_DISTRIBUTION`) with
    ``seed`` (any seed >= 0; see the seed policy in the module docstring)."""
    _check_n(n)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed = {seed!r} is out of range: allowed integers >= 0")
    dist = dist or DEFAULT_DISTRIBUTION
    return tuple(object_at(i, seed, dist) for i in range(n))


def object_at(index: int, seed: int, dist: PivotObjectDistribution | None = None) -> ObjectSpec:
    """Object ``index`` of ``sample(n, seed, dist)`` for any ``n > index``, drawn alone."""
    return (dist or DEFAULT_DISTRIBUTION).draw(
        np.random.default_rng([seed, index]), f"s{seed}_{index:03d}"
    )


def check_training_seed(seed: int, field: str = "seed") -> None:
    """Refuse a seed of the evaluation range for a training draw."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < TRAINING_SEED_LIMIT:
        raise ConfigError(
            f"{field} = {seed!r} is out of range for training objects: allowed "
            f"[0, {TRAINING_SEED_LIMIT - 1}] (seeds from {TRAINING_SEED_LIMIT} on draw "
            "evaluation objects, never trained on)"
        )


def check_evaluation_seed(seed: int, field: str = "seed") -> None:
    """Refuse a seed of the training range for an evaluation draw."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < TRAINING_SEED_LIMIT:
        raise ConfigError(
            f"{field} = {seed!r} is out of range for evaluation objects: allowed >= "
            f"{TRAINING_SEED_LIMIT} (seeds below draw training objects)"
        )


def training_objects(
    n: int, seed: int, dist: PivotObjectDistribution | None = None
) -> tuple[ObjectSpec, ...]:
    """``n`` training objects: :func:`sample` with a seed below :data:`TRAINING_SEED_LIMIT`."""
    check_training_seed(seed)
    return sample(n, seed, dist)


def evaluation_objects(
    n: int, seed: int, dist: PivotObjectDistribution | None = None
) -> tuple[ObjectSpec, ...]:
    """``n`` unseen objects: :func:`sample` with a seed from :data:`TRAINING_SEED_LIMIT` on."""
    check_evaluation_seed(seed)
    return sample(n, seed, dist)
