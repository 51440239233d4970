"""Object descriptions: one documented schema for code, YAML and JSON files.

An object file is either one object (a mapping of the fields below) or an object set::

    objects:
      - name: bar_200g
        shape: box
        length_mm: 200
        width_mm: 12
        thickness_mm: 16
        mass_kg: 0.2
        grasp_offset_mm: 50
        friction: 0.8

Fields not given take the defaults of :class:`ObjectSpec`. Unknown fields and values out of
range are refused with the field's name and its allowed range. :class:`ObjectSet` names a
set for the reports; :func:`bundled_object_set` loads the sets shipped in ``pivot/bundled``
(``pivot_in_range``: inside the demonstrations' training range; ``pivot_out_of_range``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.objects import load_spec, load_spec_set

__all__ = [
    "ObjectSpec",
    "ObjectSet",
    "bundled_object_set",
    "bundled_sets",
    "load_object",
    "load_object_set",
    "DEFAULT_BAR",
]


@dataclass(frozen=True)
class ObjectSpec:
    """An elongated object gripped off its centre of mass.

    Geometry in the object frame: the long axis is local x (``length_mm``), local z is
    the in-plane width that the tactile pads see (``width_mm``), local y is the thickness
    squeezed between the fingers (``thickness_mm``). The grasp point lies on the long axis,
    ``grasp_offset_mm`` from the centre of mass.
    """

    name: str = param("bar", doc="Free label used in reports.")
    shape: str = param(
        "box",
        choices=("box", "cylinder"),
        doc="box: a rectangular bar; cylinder: a round rod along the long axis (then width = thickness = diameter).",
    )
    length_mm: float = param(200.0, unit="mm", ge=60.0, le=500.0, doc="Length along the long axis.")
    width_mm: float = param(
        12.0, unit="mm", ge=4.0, le=30.0, doc="In-plane width seen by the pads."
    )
    thickness_mm: float = param(
        16.0, unit="mm", ge=4.0, le=60.0, doc="Size along the grasp axis (between the fingers)."
    )
    mass_kg: float = param(0.2, unit="kg", ge=0.01, le=2.0, doc="Total mass.")
    grasp_offset_mm: float = param(
        50.0,
        unit="mm",
        ge=0.0,
        le=200.0,
        doc="Distance from the centre of mass to the grasp point.",
    )
    friction: float = param(
        1.2, ge=0.05, le=2.0, doc="Sliding friction coefficient (rubber pad on the object)."
    )
    contact_timeconst_s: float = param(
        0.004,
        unit="s",
        ge=0.001,
        le=0.05,
        doc="Contact softness: MuJoCo solref time constant; larger is softer.",
    )
    contact_dampratio: float = param(1.0, ge=0.1, le=5.0, doc="Contact damping ratio (solref).")

    def __post_init__(self) -> None:
        validate(self)
        if self.grasp_offset_mm > self.length_mm / 2 - 10.0:
            raise ConfigError(
                f"grasp_offset_mm = {self.grasp_offset_mm:g} is out of range: allowed "
                f"[0, length_mm/2 - 10] = [0, {self.length_mm / 2 - 10.0:g}] mm for this length"
            )

    def with_(self, **changes) -> ObjectSpec:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


DEFAULT_BAR = ObjectSpec()


def load_object(path: str | Path) -> ObjectSpec:
    """Load one object from a YAML/JSON file (a mapping of :class:`ObjectSpec` fields)."""
    return load_spec(ObjectSpec, path)


def load_object_set(path: str | Path) -> list[ObjectSpec]:
    """Load an object set (``objects: [...]``) or a single object from a YAML/JSON file."""
    return load_spec_set(ObjectSpec, path)


@dataclass(frozen=True)
class ObjectSet:
    """A named set of objects (the name heads its table in the reports)."""

    name: str = param("objects", doc="Name of the set in the reports.")
    objects: tuple[ObjectSpec, ...] = param((DEFAULT_BAR,), doc="The objects.")

    def __post_init__(self) -> None:
        validate(self)
        if not self.objects:
            raise ConfigError(f"object set {self.name!r}: objects must not be empty")


def bundled_object_set(name: str) -> tuple[ObjectSpec, ...]:
    """One of the object sets shipped with slipkit (``pivot/bundled/<name>.yaml``)."""
    with resources.as_file(resources.files("slipkit.pivot") / "bundled" / f"{name}.yaml") as path:
        return tuple(load_object_set(path))


def bundled_sets() -> tuple[ObjectSet, ...]:
    """The evaluation's default sets: objects inside and outside the training range."""
    return tuple(
        ObjectSet(name, bundled_object_set(f"pivot_{name}"))
        for name in ("in_range", "out_of_range")
    )
