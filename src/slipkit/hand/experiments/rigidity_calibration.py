"""The rigidity evaluation's calibration (``calibration.json``, paper 001 III.B).

:class:`RigidityCalibration` holds both classifiers' thresholds chosen on the labelled
calibration grasps and, when the grip study ran, the grip loads (:class:`GripLoads`).
:meth:`RigidityCalibration.to_dict` is the ``calibration.json`` document,
:meth:`RigidityCalibration.from_dict` reads one back (``--calibration``) and checks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slipkit.core.config import ConfigError, from_dict, load_mapping, to_dict
from slipkit.hand.objects import HandObjectSpec

__all__ = ["GripLoads", "RigidityCalibration", "ACCURACY_KIND"]

#: how the calibration accuracies are computed
ACCURACY_KIND = "balanced (mean of the rigid and the deformable recall)"


@dataclass(frozen=True)
class GripLoads:
    """The grip study's motor loads: each calibration object's least holding load (None:
    none of the grid held it), the fixed grip's load and the class-aware grip's two."""

    least_holding_load_n: dict[str, float | None]
    rigid_load_n: float
    fixed_load_n: float
    deformable_load_n: float


@dataclass(frozen=True)
class RigidityCalibration:
    """Thresholds of the paper's motor-load rule and of the compliance classifier, their
    accuracy on the calibration grasps, the objects, and the grip loads (if calibrated)."""

    paper_threshold_n: float
    paper_calibration_accuracy: float
    compliance_threshold_mm_n: float
    stiffness_calibration_accuracy: float
    calibration_grasps: int
    calibration_objects: tuple[HandObjectSpec, ...] = ()
    grip_loads: GripLoads | None = None
    accuracy_kind: str = ACCURACY_KIND

    def summary(self) -> dict[str, Any]:
        """The document without the objects (the summary's ``calibration`` section)."""
        out = {
            "paper_threshold_n": self.paper_threshold_n,
            "paper_calibration_accuracy": self.paper_calibration_accuracy,
            "accuracy_kind": self.accuracy_kind,
            "compliance_threshold_mm_n": self.compliance_threshold_mm_n,
            "stiffness_calibration_accuracy": self.stiffness_calibration_accuracy,
            "calibration_grasps": self.calibration_grasps,
        }
        g = self.grip_loads
        if g is not None:
            out["least_holding_load_n"] = dict(g.least_holding_load_n)
            out["rigid_load_n"] = g.rigid_load_n
            out["fixed_load_n"] = g.fixed_load_n
            out["deformable_load_n"] = g.deformable_load_n
        return out

    def to_dict(self) -> dict[str, Any]:
        """The ``calibration.json`` document."""
        items = list(self.summary().items())
        at = [k for k, _ in items].index("calibration_grasps") + 1
        objects = [to_dict(o) for o in self.calibration_objects]
        return dict([*items[:at], ("calibration_objects", objects), *items[at:]])

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "calibration") -> RigidityCalibration:
        """A document of :meth:`to_dict`; the thresholds must be numbers."""
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping")
        for key in ("paper_threshold_n", "compliance_threshold_mm_n"):
            value = data.get(key)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ConfigError(f"{where}: field {key!r} is missing or not a number")
            if not math.isfinite(value) or value < 0:
                raise ConfigError(
                    f"{where}: field {key!r} = {value!r} must be a finite number >= 0"
                )
        try:
            return cls._from_checked(data, where)
        except (TypeError, ValueError, OverflowError, AttributeError) as err:
            detail = " ".join(str(err).split())[:160]
            raise ConfigError(f"{where}: a field has the wrong type or value ({detail})") from None

    @classmethod
    def _from_checked(cls, data: dict[str, Any], where: str) -> RigidityCalibration:
        loads = None
        if "fixed_load_n" in data:
            loads = GripLoads(
                dict(data.get("least_holding_load_n", {})),
                float(data.get("rigid_load_n", data["fixed_load_n"])),
                float(data["fixed_load_n"]),
                float(data.get("deformable_load_n", data["fixed_load_n"])),
            )
        items = data.get("calibration_objects", [])
        if not isinstance(items, list):
            raise ConfigError(f"{where}: calibration_objects must be a list")
        objects = tuple(
            from_dict(HandObjectSpec, o, f"{where}: calibration_objects[{i}]")
            for i, o in enumerate(items)
        )
        return cls(
            paper_threshold_n=float(data["paper_threshold_n"]),
            paper_calibration_accuracy=float(data.get("paper_calibration_accuracy", math.nan)),
            compliance_threshold_mm_n=float(data["compliance_threshold_mm_n"]),
            stiffness_calibration_accuracy=float(
                data.get("stiffness_calibration_accuracy", math.nan)
            ),
            calibration_grasps=int(data.get("calibration_grasps", 0)),
            calibration_objects=objects,
            grip_loads=loads,
            accuracy_kind=str(data.get("accuracy_kind", ACCURACY_KIND)),
        )

    @classmethod
    def load(cls, path: str | Path) -> RigidityCalibration:
        """A ``calibration.json`` file, checked."""
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"calibration {str(p)!r} does not exist")
        return cls.from_dict(load_mapping(p), f"calibration {p.name!r}")
