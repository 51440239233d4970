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

Two more shapes describe what the four primitives cannot::

    objects:
      - name: l_bracket
        shape: compound       # rigid parts, each a box, cylinder or sphere
        mass_kg: 0.3
        parts:
          - {shape: box, size_mm: [40, 50, 60], pos_mm: [0, 0, 0]}
          - {shape: box, size_mm: [40, 30, 40], pos_mm: [0, -10, 50]}
      - name: egg
        shape: mesh           # an STL or OBJ file (MuJoCo's own mesh loader)
        mesh_file: egg.obj    # a path, or the name of a mesh in hand/bundled/meshes/
        mesh_scale: 1.0       # mesh units -> mm

A compound object's origin (``pos_mm`` = 0) and a mesh's coordinate origin sit at the grasp
point (``grasp_depth_mm`` from the palm, between the fingers); part sizes are full extents
along (x, y, z) of the hand frame, a cylinder part's axis along z. MuJoCo collides a mesh
through its convex hull: a concave mesh is gripped as its hull.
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
    "HandPartSpec",
    "resolve_mesh_file",
    "mesh_vertices",
    "load_hand_object",
    "load_hand_object_set",
    "DEFAULT_HAND_OBJECTS",
    "bundled_object_set",
]

_BUNDLED = Path(__file__).resolve().parent / "bundled"
#: meshes shipped with slipkit: a ``mesh_file`` that is not a path to a file names one of these
BUNDLED_MESHES = _BUNDLED / "meshes"

SHAPES = ("cylinder", "sphere", "box", "brick", "compound", "mesh")
PART_SHAPES = ("box", "cylinder", "sphere")
MESH_SUFFIXES = (".stl", ".obj")


@dataclass(frozen=True)
class HandPartSpec:
    """One rigid part of a compound object (hand frame, relative to the grasp point)."""

    shape: str = param("box", choices=PART_SHAPES, doc="box, cylinder (axis along z) or sphere.")
    size_mm: tuple[float, ...] = param(
        (40.0, 40.0, 40.0),
        unit="mm",
        ge=2.0,
        le=250.0,
        doc="Full extents along x, y, z (a cylinder: diameter, -, length; a sphere: diameter).",
    )
    pos_mm: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), unit="mm", ge=-200.0, le=200.0, doc="Part centre from the grasp point."
    )
    mass_share: float = param(
        1.0, gt=0.0, le=1000.0, doc="Relative mass (the parts share the object's mass_kg)."
    )

    def __post_init__(self) -> None:
        validate(self)
        if len(self.size_mm) != 3 or len(self.pos_mm) != 3:
            raise ConfigError("parts[].size_mm and parts[].pos_mm need 3 values (x, y, z) each")

    @property
    def half_extent_mm(self) -> np.ndarray:
        """Half sizes of the part's bounding box along x, y, z."""
        if self.shape == "sphere":
            return np.full(3, self.size_mm[0] / 2)
        if self.shape == "cylinder":
            r = self.size_mm[0] / 2
            return np.array([r, r, self.size_mm[2] / 2])
        return np.asarray(self.size_mm, float) / 2


def resolve_mesh_file(name: str) -> Path:
    """The mesh file ``name``: a path to an existing STL/OBJ file, or the name of a mesh in
    ``hand/bundled/meshes/``; refused with the allowed values otherwise."""
    p = Path(name)
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(f"mesh_file = {name!r} must be an .stl or .obj file")
    if p.is_file():
        return p.resolve()
    bundled = BUNDLED_MESHES / p.name
    if bundled.is_file():
        return bundled
    known = ", ".join(sorted(q.name for q in BUNDLED_MESHES.glob("*"))) or "none"
    raise ConfigError(
        f"mesh_file = {name!r} is neither a file nor a bundled mesh; bundled: {known}"
    )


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
    parts: tuple[HandPartSpec, ...] = param(
        (), doc="Compound objects: their rigid parts (box, cylinder, sphere), at least two."
    )
    mesh_file: str = param(
        "", doc="Mesh objects: an STL or OBJ file, or the name of a bundled mesh."
    )
    mesh_scale: float = param(
        1.0, gt=0.0, le=1000.0, doc="Mesh objects: millimetres per mesh unit."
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
        if self.youngs_modulus_kpa > 0.0 and self.shape not in ("cylinder", "sphere", "box"):
            raise ConfigError(
                f"object {self.name!r}: youngs_modulus_kpa = {self.youngs_modulus_kpa:g} "
                f"needs shape cylinder, sphere or box (a {self.shape} is rigid; 0 = rigid)"
            )
        if self.shape == "compound" and len(self.parts) < 2:
            raise ConfigError(f"object {self.name!r}: a compound object needs at least 2 parts")
        if self.shape != "compound" and self.parts:
            raise ConfigError(f"object {self.name!r}: parts need shape compound")
        if self.shape == "mesh":
            if not self.mesh_file:
                raise ConfigError(f"object {self.name!r}: shape mesh needs mesh_file")
            resolve_mesh_file(self.mesh_file)
        elif self.mesh_file:
            raise ConfigError(f"object {self.name!r}: mesh_file needs shape mesh")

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
        """Size along the grasp axis (what the fingers close on; a compound or mesh
        object: its bounding box's)."""
        if self.shape in ("cylinder", "sphere"):
            return self.diameter_mm
        if self.shape == "brick":
            return self.height_mm + self.stud_mm
        if self.shape in ("compound", "mesh"):
            lo, hi = self.bounds_mm()
            return float(hi[1] - lo[1])
        return self.height_mm

    def bounds_mm(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's bounding box (low, high corners, mm) relative to the grasp point."""
        if self.shape == "compound":
            lo = np.min([np.asarray(p.pos_mm) - p.half_extent_mm for p in self.parts], axis=0)
            hi = np.max([np.asarray(p.pos_mm) + p.half_extent_mm for p in self.parts], axis=0)
            return lo, hi
        if self.shape == "mesh":
            v = mesh_vertices(resolve_mesh_file(self.mesh_file)) * self.mesh_scale
            return v.min(axis=0), v.max(axis=0)
        if self.shape in ("cylinder", "sphere"):
            r = self.diameter_mm / 2
            half = np.array([r, r, r if self.shape == "sphere" else self.length_mm / 2])
        else:
            half = np.array([self.width_mm, self.grasp_size_mm, self.length_mm]) / 2
        return -half, half


def mesh_vertices(path: Path) -> np.ndarray:
    """The vertices (n, 3) of an OBJ file (``v`` lines) or an STL file (ASCII or binary),
    in mesh units; a file without vertices is refused."""
    data = path.read_bytes()
    if path.suffix.lower() == ".obj":
        rows = [
            line.split()[1:4]
            for line in data.decode("utf-8", "replace").splitlines()
            if line.startswith("v ")
        ]
        v = np.asarray(rows, dtype=float) if rows else np.zeros((0, 3))
    elif data[:5] == b"solid" and b"vertex" in data[:2000]:
        rows = [
            line.split()[1:4]
            for line in data.decode("utf-8", "replace").splitlines()
            if line.strip().startswith("vertex")
        ]
        v = np.asarray(rows, dtype=float) if rows else np.zeros((0, 3))
    else:
        n = int(np.frombuffer(data[80:84], "<u4")[0]) if len(data) >= 84 else 0
        rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        if len(data) < 84 + n * rec.itemsize:
            raise ConfigError(f"mesh file {path.name!r}: truncated binary STL")
        v = np.frombuffer(data, rec, count=n, offset=84)["v"].reshape(-1, 3).astype(float)
    if len(v) < 4 or not np.all(np.isfinite(v)):
        raise ConfigError(f"mesh file {path.name!r}: needs at least 4 finite vertices")
    return v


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
