"""Can the fully closed gripper hold an object at an angle? The validated friction law.

The pads follow the soft-finger law that the physics suite validates
(:mod:`slipkit.pivot.experiments.physics`, ``docs/physics/pivot.md``): per pad, the
elliptic limit surface ``(f / (mu N))^2 + (tau / (mu_s(N) N))^2 <= 1`` with the Hertzian
spin coefficient ``mu_s(N) = 3 pi / 16 * mu * a(N)`` and the patch radius ``a(N) =
pad.patch_radius_mm * (N / pad.patch_ref_force_n) ** pad.patch_exponent``. Two pads share
the load. A bar held still at angle ``theta`` (from straight up, the world's angle) loads
the grasp with its weight ``m g`` along the pads (the axial force, limit ``2 mu N``) and
gravity's torque ``m g r sin(theta)`` about the grasp point; the torque the grasp holds
while it carries the weight is ``2 mu_s(N) N sqrt(1 - (m g / (2 mu N))^2)``.

The fully closed gripper (closing 255) presses with its compliant servo: the servo
stiffness times the travel beyond contact (the object's thickness at full closure),
capped by the force limit (``gripper.force_max_n``).

This is for recording protocols and evaluations (which objects a controller must be able
to hold, and how far to open a demonstration), never for a controller: it uses the
object's mass, friction and grasp offset. MuJoCo-free: it reads only the world config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from slipkit.core.config import ConfigError
from slipkit.pivot.interface import CLOSING_MAX
from slipkit.pivot.objects import ObjectSpec

if TYPE_CHECKING:  # the config only; this module never builds a world
    from slipkit.pivot.world import PivotWorldConfig

__all__ = [
    "Feasibility",
    "holdable",
    "normal_force_at_closing",
    "holding_torque_nm",
    "slip_onset_force_n",
    "G",
]

G = 9.81


@dataclass(frozen=True)
class Feasibility:
    """The law's verdict for one object held still at ``target_deg`` by one grip.

    ``margin`` is how much larger the load could be before the grasp slips: ``1 / u - 1``
    with ``u`` the load's place on the limit surface (``u = 1`` on it); positive: held,
    negative: not held (``-0.2``: the load is 25% over the limit).
    """

    holdable: bool
    target_deg: float
    #: normal force per pad of the grip (N)
    normal_force_n: float
    #: the torque the grasp holds while it carries the weight (both pads, N m)
    holding_torque_nm: float
    #: gravity's torque about the grasp point at the target (N m)
    gravity_torque_nm: float
    #: the weight along the pads (N) and the grasp's sliding limit 2 mu N (N)
    axial_force_n: float
    axial_limit_n: float
    #: ``u``: sqrt((f / (2 mu N))^2 + (tau / (2 mu_s N))^2)
    utilisation: float
    margin: float
    #: the largest angle from vertical at which the grip holds the bar (90: everywhere)
    rest_angle_deg: float


def normal_force_at_closing(obj: ObjectSpec, world_cfg: PivotWorldConfig, closing: int) -> float:
    """Normal force per pad (N) of the servo at closing value ``closing`` on ``obj``: the
    servo stiffness times the travel beyond contact, capped by the force limit."""
    if isinstance(closing, bool) or not 0 <= int(closing) <= CLOSING_MAX:
        raise ConfigError(f"closing = {closing!r} is out of range: allowed [0, {CLOSING_MAX}]")
    g = world_cfg.gripper
    travel_mm = closing * g.mm_per_count - (g.stroke_mm - obj.thickness_mm)
    return min(max(travel_mm, 0.0) * 1e-3 * g.servo_stiffness_n_m, g.force_max_n)


def _spin_m(obj: ObjectSpec, world_cfg: PivotWorldConfig, n_per_pad: float) -> float:
    return float(world_cfg.pad.spin_coefficient_m(obj.friction, n_per_pad))


def holding_torque_nm(
    obj: ObjectSpec, world_cfg: PivotWorldConfig, n_per_pad: float, tangential_n: float
) -> float:
    """Torque (both pads, N m) the grasp holds at ``n_per_pad`` while it also carries a
    tangential load ``tangential_n`` (both pads): the elliptic limit surface."""
    if n_per_pad <= 0.0:
        return 0.0
    share = tangential_n / (2.0 * obj.friction * n_per_pad)
    if share >= 1.0:
        return 0.0
    return 2.0 * _spin_m(obj, world_cfg, n_per_pad) * n_per_pad * math.sqrt(1.0 - share**2)


def holdable(
    obj: ObjectSpec,
    world_cfg: PivotWorldConfig,
    target_deg: float,
    closing: int = CLOSING_MAX,
    normal_force_n: float | None = None,
) -> Feasibility:
    """Whether the grip at ``closing`` (default: fully closed) holds ``obj`` still at
    ``target_deg`` (the object's angle from straight up); ``normal_force_n`` replaces the
    servo's force (e.g. a measured one)."""
    if not math.isfinite(target_deg) or not 0.0 <= target_deg <= 180.0:
        raise ConfigError(f"target_deg = {target_deg!r} is out of range: allowed [0, 180] deg")
    n = (
        normal_force_at_closing(obj, world_cfg, closing)
        if normal_force_n is None
        else normal_force_n
    )
    weight = obj.mass_kg * G
    lever = weight * obj.grasp_offset_mm * 1e-3
    gravity = lever * abs(math.sin(math.radians(target_deg)))
    capacity = holding_torque_nm(obj, world_cfg, n, weight)
    axial_limit = 2.0 * obj.friction * n
    spin_limit = 2.0 * _spin_m(obj, world_cfg, n) * n
    u = math.inf if n <= 0.0 else math.hypot(weight / axial_limit, gravity / spin_limit)
    rest = 90.0 if capacity >= lever else math.degrees(math.asin(capacity / lever))
    return Feasibility(
        holdable=u <= 1.0,
        target_deg=float(target_deg),
        normal_force_n=float(n),
        holding_torque_nm=capacity,
        gravity_torque_nm=gravity,
        axial_force_n=weight,
        axial_limit_n=axial_limit,
        utilisation=u,
        margin=(1.0 / u - 1.0) if u > 0.0 else math.inf,
        rest_angle_deg=rest,
    )


def slip_onset_force_n(
    obj: ObjectSpec, world_cfg: PivotWorldConfig, angle_deg: float, hi_n: float = 500.0
) -> float:
    """The normal force per pad (N) at which the grasp's holding torque equals gravity's
    torque at ``angle_deg``: below it a bar held still there starts to turn. At 0 deg (no
    torque) it is the sliding limit ``m g / (2 mu)``. Bisection on the monotonic law."""
    weight = obj.mass_kg * G
    linear = weight / (2.0 * obj.friction)
    gravity = weight * obj.grasp_offset_mm * 1e-3 * abs(math.sin(math.radians(angle_deg)))
    lo, hi = linear, hi_n
    if holding_torque_nm(obj, world_cfg, hi, weight) < gravity:
        return math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if holding_torque_nm(obj, world_cfg, mid, weight) >= gravity:
            hi = mid
        else:
            lo = mid
    return hi
