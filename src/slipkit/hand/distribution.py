"""The hand's procedural object and disturbance distribution (paper 001, generalised).

:class:`HandDistribution` holds the ranges (validated, frozen): shapes (cylinder, sphere,
box, brick, compound objects of primitive parts, meshes from the bundled STL/OBJ files),
sizes, masses, frictions, stiffnesses and grasp depths; the pull disturbances (ramp, step,
impulse, sinusoid, in any direction) and the arm motions (lift, carry, shake).
:func:`sample` draws objects (``slipkit objects sample --robot hand``),
:func:`sample_scenarios` draws whole trials' conditions: an object, a hand orientation, an
arm motion and a pull.

Seed policy (enforced by :func:`check_seed`): the seeds of training draws lie in
:data:`TRAINING_SEEDS`, those of evaluation draws in :data:`EVALUATION_SEEDS`; the two ranges
do not overlap, and every draw of a set seeds its own stream from ``(seed, i)``, so a
training set and an evaluation set never share an object or a disturbance. Detectors and
classifiers are trained and calibrated on training draws only and evaluated on evaluation
draws (or on the user's own objects).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.hand.movement import MOTIONS
from slipkit.hand.objects import (
    BUNDLED_MESHES,
    HandObjectSpec,
    HandPartSpec,
    mesh_vertices,
    resolve_mesh_file,
)
from slipkit.hand.world import PULL_PROFILES, DisturbanceConfig

__all__ = [
    "HandDistribution",
    "HandScenario",
    "TRAINING_SEEDS",
    "EVALUATION_SEEDS",
    "check_seed",
    "sample",
    "sample_scenarios",
]

#: seeds of training draws (detector training, threshold calibration); the same split as the
#: pivot's (``slipkit.pivot.distribution.TRAINING_SEED_LIMIT``)
TRAINING_SEEDS = range(0, 10_000)
#: seeds of evaluation draws: never used in training
EVALUATION_SEEDS = range(10_000, 2**31)

_SHAPES = ("cylinder", "sphere", "box", "brick", "compound", "mesh")
_DEFORMABLE_SHAPES = ("cylinder", "sphere", "box")


def check_seed(seed: int, split: str, field: str = "seed") -> int:
    """``seed`` if it lies in the ``split``'s range (``train`` or ``eval``), else a
    ConfigError naming ``field`` and the allowed range."""
    allowed = {"train": TRAINING_SEEDS, "eval": EVALUATION_SEEDS}[split]
    if int(seed) not in allowed:
        what = "training" if split == "train" else "evaluation"
        raise ConfigError(
            f"{field} = {seed} is out of range: {what} seeds lie in "
            f"[{allowed.start}, {allowed.stop - 1}] (training and evaluation seeds never overlap)"
        )
    return int(seed)


def _pair(lo_min: float, hi_max: float, unit: str, doc: str, default: tuple[float, float]):
    return param(default, unit=unit, ge=lo_min, le=hi_max, doc=doc + " (low, high).")


@dataclass(frozen=True)
class HandDistribution:
    """Ranges of the hand's objects and disturbances (uniform unless noted)."""

    shapes: tuple[str, ...] = param(
        _SHAPES, choices=None, doc="Shapes drawn with equal probability (repeat one to weight it)."
    )
    grasp_size_mm: tuple[float, ...] = _pair(
        20.0, 66.0, "mm", "Size along the grasp axis", (30.0, 62.0)
    )
    length_mm: tuple[float, ...] = _pair(
        25.0, 250.0, "mm", "Size along the finger width (a cylinder's length)", (40.0, 130.0)
    )
    width_mm: tuple[float, ...] = _pair(
        10.0, 120.0, "mm", "Box and brick size along the approach axis", (20.0, 70.0)
    )
    mass_kg: tuple[float, ...] = _pair(0.01, 2.0, "kg", "Mass, log-uniform", (0.05, 0.5))
    friction: tuple[float, ...] = _pair(0.1, 2.0, "", "Friction against the rubber", (0.4, 1.2))
    deformable_fraction: float = param(
        0.3, ge=0.0, le=1.0, doc="Share of cylinders, spheres and boxes that are deformable."
    )
    youngs_modulus_kpa: tuple[float, ...] = _pair(
        1.0, 5000.0, "kPa", "Young's modulus of deformable objects, log-uniform", (20.0, 3000.0)
    )
    palm_gap_mm: tuple[float, ...] = _pair(
        1.0, 60.0, "mm", "Gap between the palm and the object's nearest point", (3.0, 20.0)
    )
    mesh_files: tuple[str, ...] = param(
        ("egg.obj", "hex_prism.stl"), doc="Meshes of the mesh shape (bundled names or paths)."
    )
    pull_profiles: tuple[str, ...] = param(
        PULL_PROFILES, choices=None, doc="Pull profiles drawn with equal probability."
    )
    pull_fraction: float = param(0.7, ge=0.0, le=1.0, doc="Share of scenarios with a pull.")
    pull_max_n: tuple[float, ...] = _pair(0.0, 100.0, "N", "Peak pull force", (1.0, 6.0))
    pull_rate_n_s: tuple[float, ...] = _pair(
        0.1, 200.0, "N/s", "Ramp rate, log-uniform", (2.0, 100.0)
    )
    pull_start_s: tuple[float, ...] = _pair(0.0, 60.0, "s", "Pull start", (1.3, 2.6))
    impulse_s: tuple[float, ...] = _pair(0.005, 10.0, "s", "Impulse length", (0.05, 0.3))
    sinusoid_hz: tuple[float, ...] = _pair(0.05, 50.0, "Hz", "Sinusoid frequency", (0.5, 4.0))
    pull_down_bias: float = param(
        0.5,
        ge=0.0,
        le=1.0,
        doc="Share of pulls straight down; the rest in a uniformly random direction.",
    )
    motions: tuple[str, ...] = param(
        tuple(MOTIONS), choices=None, doc="Arm motions drawn with equal probability."
    )
    shake_amplitude_mm: tuple[float, ...] = _pair(1.0, 100.0, "mm", "Shake amplitude", (5.0, 20.0))
    shake_hz: tuple[float, ...] = _pair(0.2, 10.0, "Hz", "Shake frequency", (1.0, 3.5))
    rolls_deg: tuple[float, ...] = param(
        (0.0, 45.0, 90.0),
        unit="deg",
        ge=-180.0,
        le=180.0,
        doc="Hand orientations drawn with equal probability, each jittered by roll_jitter_deg.",
    )
    roll_jitter_deg: float = param(10.0, unit="deg", ge=0.0, le=90.0, doc="Roll jitter (+-).")

    def __post_init__(self) -> None:
        validate(self)
        for name in (
            "grasp_size_mm",
            "length_mm",
            "width_mm",
            "mass_kg",
            "friction",
            "youngs_modulus_kpa",
            "palm_gap_mm",
            "pull_max_n",
            "pull_rate_n_s",
            "pull_start_s",
            "impulse_s",
            "sinusoid_hz",
            "shake_amplitude_mm",
            "shake_hz",
        ):
            v = getattr(self, name)
            if len(v) != 2 or v[0] > v[1]:
                raise ConfigError(
                    f"distribution.{name} = {list(v)} must be (low, high), low <= high"
                )
        for name, allowed in (
            ("shapes", _SHAPES),
            ("pull_profiles", PULL_PROFILES),
            ("motions", tuple(MOTIONS)),
        ):
            v = getattr(self, name)
            bad = [x for x in v if x not in allowed]
            if bad or not v:
                raise ConfigError(
                    f"distribution.{name} = {list(v)}: allowed values are {', '.join(allowed)}"
                )
        if not self.rolls_deg:
            raise ConfigError("distribution.rolls_deg must hold at least one orientation")
        for f in self.mesh_files:
            resolve_mesh_file(f)
        if "mesh" in self.shapes and not self.mesh_files:
            raise ConfigError("distribution.mesh_files: the mesh shape needs at least one mesh")


@dataclass(frozen=True)
class HandScenario:
    """One trial's conditions: the object, the hand's roll, the arm motion (with its
    shake), and the pull (None: gravity alone)."""

    object: HandObjectSpec
    roll_deg: float
    motion: str
    pull: DisturbanceConfig | None
    shake_amplitude_mm: float = 15.0
    shake_hz: float = 3.0

    @property
    def label(self) -> str:
        """The disturbance's name in reports: the pull profile or ``gravity``."""
        return "gravity" if self.pull is None else self.pull.pull_profile


def _uniform(rng: np.random.Generator, lohi, log: bool = False) -> float:
    lo, hi = float(lohi[0]), float(lohi[1])
    if log and lo > 0.0:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def _depth(d: HandDistribution, rng, obj: HandObjectSpec) -> HandObjectSpec:
    """The object at a grasp depth: its nearest point ``palm_gap_mm`` from the palm."""
    lo, _hi = obj.bounds_mm()
    depth = -float(lo[0]) + _uniform(rng, d.palm_gap_mm)
    return obj.with_(grasp_depth_mm=round(float(np.clip(depth, 10.0, 120.0)), 2))


def _compound(d: HandDistribution, rng, size: float, length: float, width: float) -> tuple:
    """Two parts: the gripped box or cylinder at the grasp point and a second part beyond
    the fingers' width (+z): an L (a wider box), a T-handle (a cylinder) or a knob (a
    sphere)."""
    first = "box" if rng.random() < 0.6 else "cylinder"
    l0 = max(30.0, 0.6 * length)
    p0 = HandPartSpec(first, (width if first == "box" else size, size, l0), (0.0, 0.0, 0.0), 1.0)
    kind = str(rng.choice(["box", "cylinder", "sphere"]))
    if kind == "box":
        h1 = min(110.0, size * rng.uniform(1.2, 2.0))
        l1 = rng.uniform(15.0, 40.0)
        pos = (0.0, (h1 - size) / 2 * rng.choice([-1.0, 1.0]), l0 / 2 + l1 / 2)
        p1 = HandPartSpec("box", (width, h1, l1), pos, h1 * l1 / (size * l0))
    elif kind == "cylinder":
        dia, l1 = rng.uniform(12.0, 0.8 * size), rng.uniform(20.0, 60.0)
        p1 = HandPartSpec("cylinder", (dia, dia, l1), (0.0, 0.0, l0 / 2 + l1 / 2), 0.4)
    else:
        dia = rng.uniform(0.8, 1.6) * size
        p1 = HandPartSpec("sphere", (dia,) * 3, (0.0, 0.0, l0 / 2 + dia / 2 - 2.0), 0.6)
    return tuple(
        HandPartSpec(
            p.shape,
            tuple(round(float(x), 3) for x in p.size_mm),
            tuple(round(float(x), 3) for x in p.pos_mm),
            round(float(p.mass_share), 4),
        )
        for p in (p0, p1)
    )


def _mesh(d: HandDistribution, rng, size: float) -> tuple[str, float]:
    """A mesh file and its scale (mm per unit) so its grasp-axis extent is ``size``,
    clipped to 0.6-1.6x the file's own size."""
    name = str(rng.choice(list(d.mesh_files)))
    v = mesh_vertices(resolve_mesh_file(name))
    extent = float(v[:, 1].max() - v[:, 1].min())
    return name, float(np.clip(size / extent, 0.6, 1.6))


def _object(d: HandDistribution, rng: np.random.Generator, tag: str) -> HandObjectSpec:
    shape = str(rng.choice(list(d.shapes)))
    name = f"{shape}-{tag}"
    size, length = _uniform(rng, d.grasp_size_mm), _uniform(rng, d.length_mm)
    width = _uniform(rng, d.width_mm)
    common = {
        "name": name,
        "shape": shape,
        "mass_kg": _uniform(rng, d.mass_kg, log=True),
        "friction": _uniform(rng, d.friction),
    }
    if shape in ("cylinder", "sphere"):
        common.update(diameter_mm=size, length_mm=length)
    elif shape in ("box", "brick"):
        stud = 4.0 if shape == "brick" else 0.0
        common.update(height_mm=max(10.0, size - stud), length_mm=length, width_mm=width)
    elif shape == "compound":
        common["parts"] = _compound(d, rng, size, length, width)
    else:
        common["mesh_file"], common["mesh_scale"] = _mesh(d, rng, size)
    if shape in _DEFORMABLE_SHAPES and rng.random() < d.deformable_fraction:
        common["youngs_modulus_kpa"] = _uniform(rng, d.youngs_modulus_kpa, log=True)
    common = {k: round(v, 4) if isinstance(v, float) else v for k, v in common.items()}
    return _depth(d, rng, HandObjectSpec(**common))


def _direction(d: HandDistribution, rng) -> tuple[float, float, float]:
    if rng.random() < d.pull_down_bias:
        return (0.0, 0.0, -1.0)
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    return tuple(float(round(x, 4)) for x in v)


def _pull(d: HandDistribution, rng: np.random.Generator) -> DisturbanceConfig:
    profile = str(rng.choice(list(d.pull_profiles)))
    kw = {
        "pull_profile": profile,
        "pull_start_s": _uniform(rng, d.pull_start_s),
        "pull_max_n": _uniform(rng, d.pull_max_n),
        "pull_direction": _direction(d, rng),
    }
    if profile == "ramp":
        kw["pull_rate_n_s"] = _uniform(rng, d.pull_rate_n_s, log=True)
    elif profile == "impulse":
        kw["pull_duration_s"] = _uniform(rng, d.impulse_s)
    elif profile == "sinusoid":
        kw["pull_frequency_hz"] = _uniform(rng, d.sinusoid_hz)
    return DisturbanceConfig(**kw)


def _streams(n: int, seed: int, tag: int) -> list[np.random.Generator]:
    if not 1 <= n <= 10000:
        raise ConfigError(f"n = {n} is out of range: allowed [1, 10000]")
    if seed < 0:
        raise ConfigError(f"seed = {seed} is out of range: allowed >= 0")
    return [np.random.default_rng(np.random.SeedSequence([int(seed), tag, i])) for i in range(n)]


def sample(
    n: int, seed: int, distribution: HandDistribution | None = None
) -> tuple[HandObjectSpec, ...]:
    """``n`` objects drawn from ``distribution`` (default: :class:`HandDistribution`);
    object ``i`` comes from its own stream of ``(seed, i)`` and is named
    ``<shape>-s<seed>-<i>``."""
    d = distribution or HandDistribution()
    return tuple(_object(d, rng, f"s{seed}-{i}") for i, rng in enumerate(_streams(n, seed, 0)))


def sample_scenarios(
    n: int, seed: int, distribution: HandDistribution | None = None
) -> tuple[HandScenario, ...]:
    """``n`` scenarios: the objects of :func:`sample` ``(n, seed)`` with, from a stream of
    their own, a hand roll, an arm motion and (with probability ``pull_fraction``) a pull."""
    d = distribution or HandDistribution()
    out = []
    for obj, rng in zip(sample(n, seed, d), _streams(n, seed, 1), strict=True):
        roll = float(rng.choice(list(d.rolls_deg))) + rng.uniform(-1, 1) * d.roll_jitter_deg
        motion = str(rng.choice(list(d.motions)))
        pull = _pull(d, rng) if rng.random() < d.pull_fraction else None
        out.append(
            HandScenario(
                obj,
                float(np.clip(roll, -180.0, 180.0)),
                motion,
                pull,
                _uniform(rng, d.shake_amplitude_mm),
                _uniform(rng, d.shake_hz),
            )
        )
    return tuple(out)


def bundled_meshes() -> tuple[str, ...]:
    """The names of the meshes shipped in ``hand/bundled/meshes/``."""
    return tuple(sorted(p.name for p in BUNDLED_MESHES.glob("*") if p.suffix in (".stl", ".obj")))
