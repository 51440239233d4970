"""Reference deformable objects built with MuJoCo flex, and a two-pad squeeze harness.

This is the *reference* against which cheaper deformable-object models are checked: a
``flexcomp`` solid (cylinder, sphere or box) whose stiffness is given in physical units
(Young's modulus, Pa), squeezed between two rigid pads the size of the hand's proximal
link (box half-sizes 31 x 6 x 10 mm, contact ``condim=4 friction="0.8 0.003 0.0001"
solref="0.004 1"`` as in :mod:`slipkit.hand.world`).

Frames: every object is centred at the origin; y is the squeezed axis. A cylinder has
its diameter along y and its axis (length) along z; a sphere has a diameter; a box has
its width along x, its height along y and its length along z.

Flex settings (why these, with the measurements: ``docs/deformable/flex_reference.md``):
``dof="trilinear"`` with ``cellcount="2 2 2"`` (27 interpolation nodes, 81 dofs), 13
surface points along the longest axis, 1 mm collision radius, the flexcomp primitive of
the shape (``type="cylinder" | "ellipsoid" | "box"``: a surface fan of tetrahedra around
the centre), ``integrator="discrete"`` at 1 ms (``implicit``/``implicitfast`` refuse flex
elasticity in MuJoCo 4.0.x).

Functions:

- :func:`flex_object_xml` -- MJCF fragment (inside ``<worldbody>``) of a flex object.
- :func:`rigid_object_xml` -- the rigid baseline (one geom on a pinned body).
- :func:`squeeze_curve` -- force-compression curve through two force-driven pads.
- :func:`flex_contact_forces` -- positions and normal forces of flex-vs-geom contacts.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.mjcf import fmt

__all__ = [
    "FlexObjectSpec",
    "flex_object_xml",
    "rigid_object_xml",
    "squeeze_curve",
    "flex_contact_forces",
    "object_size_along_y_mm",
    "load_reference_curves",
    "PAD_HALF_SIZE_M",
    "HAND_CONTACT",
    "REFERENCE_CURVES_PATH",
]

#: The hand's proximal link as a pad: half-sizes along x (link length), y (thickness,
#: the squeeze axis) and z (link width), metres.
PAD_HALF_SIZE_M = (0.031, 0.006, 0.010)
#: Contact parameters of the hand (slipkit.hand.world) with a 4 ms contact time constant.
HAND_CONTACT = 'condim="4" friction="0.8 0.003 0.0001" solref="0.004 1"'
#: Raw curves measured by benchmarks/bench_flex_reference.py.
REFERENCE_CURVES_PATH = Path(__file__).with_name("flex_reference_curves.json")

SHAPES = ("cylinder", "sphere", "box")
_FLEX_TYPE = {"cylinder": "cylinder", "sphere": "ellipsoid", "box": "box"}


@dataclasses.dataclass(frozen=True)
class FlexObjectSpec:
    """A deformable object of uniform isotropic material, as a MuJoCo ``flexcomp``.

    Only the sizes that belong to the shape are used: a cylinder uses
    ``diameter_mm`` (along y and x) and ``length_mm`` (along z); a sphere uses
    ``diameter_mm``; a box uses ``width_mm`` (x), ``height_mm`` (y) and ``length_mm`` (z).
    """

    shape: str = param("cylinder", doc="object shape", choices=SHAPES)
    diameter_mm: float = param(50.0, unit="mm", doc="cylinder/sphere diameter", gt=5.0, le=300.0)
    length_mm: float = param(100.0, unit="mm", doc="cylinder/box length along z", gt=5.0, le=300.0)
    width_mm: float = param(40.0, unit="mm", doc="box width along x", gt=5.0, le=300.0)
    height_mm: float = param(64.0, unit="mm", doc="box height along y (squeezed)", gt=5.0, le=300.0)
    mass_kg: float = param(0.1, unit="kg", doc="total mass", gt=0.0, le=10.0)
    youngs_modulus_pa: float = param(1e5, unit="Pa", doc="Young's modulus", ge=1e3, le=1e8)
    poisson: float = param(0.3, doc="Poisson's ratio", ge=0.0, lt=0.5)
    damping: float = param(
        0.002,
        unit="s",
        doc="elasticity damping (stiffness-proportional, Rayleigh beta)",
        ge=0.0,
        le=0.1,
    )
    dof: str = param(
        "trilinear",
        doc="flexcomp dof: trilinear (chosen), quadratic, or full (passes through at 20 N)",
        choices=("trilinear", "quadratic", "full"),
    )
    cellcount: int = param(
        2, doc="interpolation cells per axis (trilinear/quadratic background grid)", ge=1, le=6
    )
    points_per_axis: int = param(
        13, doc="flexcomp count along the longest axis (surface resolution)", ge=3, le=41
    )
    radius_mm: float = param(1.0, unit="mm", doc="flex collision radius", ge=0.0, le=5.0)
    contact: str = param(HAND_CONTACT, doc="contact attributes of the flex (MJCF text)")
    contype: int = param(1, doc="flex contype bits", ge=0)
    conaffinity: int = param(1, doc="flex conaffinity bits", ge=0)
    name: str = param("object", doc="flexcomp name")

    def __post_init__(self) -> None:
        validate(self)
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ConfigError(f"name = {self.name!r} must be a non-empty identifier")

    @property
    def extents_m(self) -> tuple[float, float, float]:
        """Full size along x, y, z (metres)."""
        if self.shape == "cylinder":
            return (self.diameter_mm / 1e3, self.diameter_mm / 1e3, self.length_mm / 1e3)
        if self.shape == "sphere":
            return (self.diameter_mm / 1e3,) * 3
        return (self.width_mm / 1e3, self.height_mm / 1e3, self.length_mm / 1e3)

    @property
    def size_along_y_mm(self) -> float:
        return self.extents_m[1] * 1e3

    def count_spacing(self) -> tuple[tuple[int, int, int], tuple[float, float, float]]:
        """flexcomp ``count`` and ``spacing``: the longest axis gets ``points_per_axis``
        points, the others about the same spacing (at least 3 points). The vertices span
        the size minus twice the collision radius, so the collision surface (vertices
        inflated by ``radius_mm``) has the nominal size."""
        r = self.radius_mm / 1e3
        ext = [e - 2.0 * r for e in self.extents_m]  # the collision radius pads the surface
        step = max(ext) / (self.points_per_axis - 1)
        count = tuple(max(3, round(e / step) + 1) for e in ext)
        if self.shape in ("cylinder", "sphere"):  # round cross-section: same count on x, y
            count = (max(count[0], count[1]), max(count[0], count[1]), count[2])
        spacing = tuple(e / (n - 1) for e, n in zip(ext, count, strict=True))
        return count, spacing  # type: ignore[return-value]

    def xml(self) -> str:
        count, spacing = self.count_spacing()
        cells = f'cellcount="{self.cellcount} {self.cellcount} {self.cellcount}" '
        if self.dof == "full":
            cells = ""
        return (
            f'<flexcomp name="{self.name}" type="{_FLEX_TYPE[self.shape]}" dim="3" '
            f'dof="{self.dof}" {cells}count="{" ".join(str(c) for c in count)}" '
            f'spacing="{fmt(spacing)}" radius="{self.radius_mm / 1e3:.6g}" '
            f'mass="{self.mass_kg:.6g}" rgba=".2 .7 .7 1">\n'
            f'  <elasticity young="{self.youngs_modulus_pa:.6g}" '
            f'poisson="{self.poisson:.6g}" damping="{self.damping:.6g}"/>\n'
            f'  <contact selfcollide="none" contype="{self.contype}" '
            f'conaffinity="{self.conaffinity}" {self.contact}/>\n'
            "</flexcomp>"
        )


def flex_object_xml(
    shape: str,
    *,
    diameter_mm: float = 50.0,
    length_mm: float = 100.0,
    width_mm: float = 40.0,
    height_mm: float = 64.0,
    mass_kg: float = 0.1,
    youngs_modulus_pa: float = 1e5,
    poisson: float = 0.3,
    damping: float = 0.002,
    name: str = "object",
    **options,
) -> str:
    """MJCF fragment (for ``<worldbody>``) of a deformable object centred at the origin.

    ``options`` are the other :class:`FlexObjectSpec` fields (``dof``,
    ``points_per_axis``, ``radius_mm``, ``contact``, ``contype``, ``conaffinity``).
    Needs ``integrator="discrete"`` in the world's ``<option>`` (``Euler`` only with
    small steps or soft material).
    """
    return FlexObjectSpec(
        shape=shape,
        diameter_mm=diameter_mm,
        length_mm=length_mm,
        width_mm=width_mm,
        height_mm=height_mm,
        mass_kg=mass_kg,
        youngs_modulus_pa=youngs_modulus_pa,
        poisson=poisson,
        damping=damping,
        name=name,
        **options,
    ).xml()


def object_size_along_y_mm(
    shape: str,
    *,
    diameter_mm: float = 50.0,
    height_mm: float = 64.0,
    length_mm: float | None = None,
    width_mm: float | None = None,
) -> float:
    """Size of an object along the squeeze axis y (mm); the other sizes are ignored."""
    del length_mm, width_mm
    return height_mm if shape == "box" else diameter_mm


def rigid_object_xml(
    shape: str,
    *,
    diameter_mm: float = 50.0,
    length_mm: float = 100.0,
    width_mm: float = 40.0,
    height_mm: float = 64.0,
    mass_kg: float = 0.1,
    contact: str = HAND_CONTACT,
    name: str = "object",
) -> str:
    """Rigid baseline: the same shape as one geom on a body welded to the world, so the
    compression measured through :func:`squeeze_curve` is the contact softness alone."""
    if shape not in SHAPES:
        raise ConfigError(f"shape = {shape!r} is not allowed: one of {', '.join(SHAPES)}")
    if shape == "cylinder":
        geom = f'type="cylinder" size="{fmt([diameter_mm / 2e3, length_mm / 2e3])}"'
    elif shape == "sphere":
        geom = f'type="sphere" size="{diameter_mm / 2e3:.6g}"'
    else:
        geom = f'type="box" size="{fmt([width_mm / 2e3, height_mm / 2e3, length_mm / 2e3])}"'
    return (
        f'<body name="{name}"><geom name="{name}" {geom} mass="{mass_kg:.6g}" '
        f'contype="1" conaffinity="1" {contact} rgba=".7 .7 .2 1"/></body>'
    )


def _world_xml(
    object_xml: str,
    *,
    half_gap_m: float,
    pad_plus_attrs: str,
    pad_minus_attrs: str,
    pad_contact: str,
    pad_mass_kg: float,
    pad_damping: float,
    integrator: str,
    timestep_s: float,
    option_attrs: str,
) -> str:
    hx, hy, hz = PAD_HALF_SIZE_M
    pads = []
    for side, sign, attrs in (("plus", 1.0, pad_plus_attrs), ("minus", -1.0, pad_minus_attrs)):
        pads.append(
            f'<body name="pad_{side}" pos="0 {sign * (half_gap_m + hy):.6g} 0">'
            f'<joint name="pad_{side}" type="slide" axis="0 1 0" damping="{pad_damping:.6g}"/>'
            f'<geom name="pad_{side}" type="box" size="{fmt([hx, hy, hz])}" '
            f'mass="{pad_mass_kg:.6g}" {attrs} {pad_contact} rgba=".15 .15 .15 1"/></body>'
        )
    return f"""<mujoco model="squeeze">
  <option timestep="{timestep_s:.6g}" integrator="{integrator}"
          {option_attrs} gravity="0 0 0"/>
  <size memory="64M"/>
  <worldbody>
    {object_xml}
    {pads[0]}
    {pads[1]}
  </worldbody>
  <actuator>
    <motor name="pad_plus" joint="pad_plus" gear="-1"/>
    <motor name="pad_minus" joint="pad_minus" gear="1"/>
  </actuator>
</mujoco>"""


def _contact_normal(model, data, i: int, buf: np.ndarray) -> float:
    mujoco.mj_contactForce(model, data, i, buf)
    return float(buf[0])


def pad_normal_forces(model, data, pad_ids: Sequence[int]) -> list[float]:
    """Total contact normal force (N) on each pad geom, from ``efc_force``."""
    out = [0.0] * len(pad_ids)
    buf = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0:
            continue
        for k, g in enumerate(pad_ids):
            if g in (c.geom[0], c.geom[1]):
                out[k] += _contact_normal(model, data, i, buf)
    return out


def flex_contact_forces(
    model, data, geom_ids: Sequence[int]
) -> list[tuple[int, np.ndarray, float]]:
    """Contacts between any flex and the rigid geoms ``geom_ids``.

    In MuJoCo a flex-geom contact has ``contact.geom = -1`` and ``contact.flex >= 0`` on
    the flex side (``contact.geom1``/``geom2`` are -1 there too). Returns one
    ``(geom_id, position (3,) world, normal force N)`` per active contact; the normal
    force comes from ``efc_force`` through ``mj_contactForce`` (also for pyramidal cones).
    """
    wanted = {int(g) for g in geom_ids}
    out = []
    buf = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0:
            continue
        for side in (0, 1):
            other = 1 - side
            if c.flex[side] >= 0 and c.geom[side] < 0 and int(c.geom[other]) in wanted:
                out.append(
                    (int(c.geom[other]), np.array(c.pos), _contact_normal(model, data, i, buf))
                )
                break
    return out


def squeeze_curve(
    object_xml: str,
    forces_n: Sequence[float],
    *,
    size_along_y_mm: float,
    pad_plus_attrs: str = 'contype="1" conaffinity="1"',
    pad_minus_attrs: str = 'contype="1" conaffinity="1"',
    pad_contact: str = HAND_CONTACT,
    integrator: str = "discrete",
    timestep_s: float = 0.001,
    option_attrs: str = 'cone="elliptic" impratio="100"',
    settle_s: float = 0.3,
    max_settle_s: float = 2.0,
    start_gap_mm: float = 0.5,
    pad_mass_kg: float = 0.03,
    pad_damping: float = 20.0,
    settle_speed_mm_s: float = 0.2,
    keep_model: bool = False,
) -> dict:
    """Squeeze an object between two pads through each force level in ``forces_n``.

    Two pads (the hand's proximal link: box half-sizes 31 x 6 x 10 mm) face each other
    across the object along y, each on a slide joint along y with viscous damping
    ``pad_damping`` (N s/m, so they settle; implicit under ``discrete``), pressed together by equal and opposite
    motors of ``force`` newton each (``force`` is the squeeze force: the force each pad
    presses with, and the normal force each pad should measure). Gravity is off. The
    object is not pinned: the pads are symmetric and the forces cancel, so the momentum
    of the whole system stays zero and the object stays centred (the benchmark checks the
    drift); a rigid object fragment may be welded to the world (see
    :func:`rigid_object_xml`). The pads start ``start_gap_mm`` clear of the object.
    ``option_attrs`` go into ``<option>``; the default is the hand's elliptic cone with
    ``impratio=100``. ``integrator="discrete"`` is needed for flex elasticity in MuJoCo
    4.0.x (``Euler`` compiles but is unstable at 1 ms for E >= 1e6 Pa;
    ``implicit``/``implicitfast`` refuse flex elasticity at run time).

    Each level is held at least ``settle_s`` and until both pads move slower than
    ``settle_speed_mm_s`` (at most ``max_settle_s``); then the gap between the pad faces,
    the compression (``size_along_y_mm`` minus the gap) and the contact normal force on
    each pad (from ``efc_force``) are recorded. Returns a dict of lists, one entry per
    force: ``force_n, gap_mm, compression_mm, force_plus_n, force_minus_n,
    flex_force_plus_n, flex_force_minus_n, settle_s, settled, center_drift_mm``, plus
    ``ms_per_step`` (wall time per physics step, whole run), ``steps`` and ``nv``; with
    ``keep_model`` also ``model``, ``data`` (the state after the last level) and
    ``pad_geom_ids``.
    """
    half_gap = (size_along_y_mm + start_gap_mm) / 2e3
    xml = _world_xml(
        object_xml,
        half_gap_m=half_gap,
        pad_plus_attrs=pad_plus_attrs,
        pad_minus_attrs=pad_minus_attrs,
        pad_contact=pad_contact,
        pad_mass_kg=pad_mass_kg,
        pad_damping=pad_damping,
        integrator=integrator,
        timestep_s=timestep_s,
        option_attrs=option_attrs,
    )
    rig = _PadRig(mujoco.MjModel.from_xml_string(xml), half_gap)
    min_steps = max(1, round(settle_s / timestep_s))
    max_steps, tol = max(min_steps, round(max_settle_s / timestep_s)), settle_speed_mm_s / 1e3
    out: dict = {k: [] for k in _CURVE_KEYS}
    steps = 0
    t0 = time.perf_counter()
    for force in forces_n:
        if not (math.isfinite(force) and force >= 0.0):
            raise ConfigError(f"forces_n: {force!r} must be a finite force >= 0 N")
        rig.data.ctrl[:] = force
        n, settled = rig.settle(min_steps, max_steps, tol)
        steps += n
        row = rig.reading(size_along_y_mm)
        row.update(force_n=float(force), settle_s=n * timestep_s, settled=settled)
        for k in _CURVE_KEYS:
            out[k].append(row[k])
    wall_ms = (time.perf_counter() - t0) * 1e3
    out.update(ms_per_step=wall_ms / max(steps, 1), steps=steps, nv=int(rig.model.nv))
    if keep_model:
        out["model"], out["data"], out["pad_geom_ids"] = rig.model, rig.data, rig.pads
    return out


_CURVE_KEYS = (
    "force_n",
    "gap_mm",
    "compression_mm",
    "force_plus_n",
    "force_minus_n",
    "flex_force_plus_n",
    "flex_force_minus_n",
    "settle_s",
    "settled",
    "center_drift_mm",
)


class _PadRig:
    """The two pads of :func:`squeeze_curve` on their slide joints, and their readings."""

    def __init__(self, model, half_gap_m: float) -> None:
        self.model, self.data = model, mujoco.MjData(model)
        sides = ("plus", "minus")
        self.pads = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"pad_{s}") for s in sides]
        self.qadr = [model.jnt_qposadr[model.joint(f"pad_{s}").id] for s in sides]
        self.vadr = [model.jnt_dofadr[model.joint(f"pad_{s}").id] for s in sides]
        hy = PAD_HALF_SIZE_M[1]
        self.y0 = [half_gap_m + hy, -(half_gap_m + hy)]

    def settle(self, min_steps: int, max_steps: int, tol_m_s: float) -> tuple[int, bool]:
        """Step at least ``min_steps`` and until both pads are slower than ``tol_m_s``."""
        n = 0
        while n < max_steps:
            mujoco.mj_step(self.model, self.data)
            n += 1
            if n >= min_steps and max(abs(self.data.qvel[v]) for v in self.vadr) < tol_m_s:
                return n, True
        return n, False

    def reading(self, size_along_y_mm: float) -> dict:
        hy = PAD_HALF_SIZE_M[1]
        y_plus = self.y0[0] + self.data.qpos[self.qadr[0]]
        y_minus = self.y0[1] + self.data.qpos[self.qadr[1]]
        gap = (y_plus - hy) - (y_minus + hy)
        fp, fm = pad_normal_forces(self.model, self.data, self.pads)
        flex = flex_contact_forces(self.model, self.data, self.pads)
        return {
            "gap_mm": gap * 1e3,
            "compression_mm": size_along_y_mm - gap * 1e3,
            "force_plus_n": fp,
            "force_minus_n": fm,
            "flex_force_plus_n": sum(f for g, _, f in flex if g == self.pads[0]),
            "flex_force_minus_n": sum(f for g, _, f in flex if g == self.pads[1]),
            "center_drift_mm": (y_plus + y_minus) / 2 * 1e3,
        }


def load_reference_curves(path: str | Path = REFERENCE_CURVES_PATH) -> dict:
    """The measured flex reference table (written by benchmarks/bench_flex_reference.py)."""
    return json.loads(Path(path).read_text(encoding="utf-8"))
