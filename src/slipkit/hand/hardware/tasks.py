"""``slipkit import-bags --task reflex``: Reflex TakkTile bags into the hand's dataset."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from slipkit.core.bags import load_bag_mapping
from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.hand.hardware.reflex import EXAMPLE_MAPPING, import_reflex_bags

__all__ = ["ReflexImportConfig", "import_reflex"]


@dataclass(frozen=True)
class ReflexImportConfig:
    """Reflex TakkTile bags (one per episode) into a dataset of the hand's channels."""

    bags: tuple[str, ...] = param((), doc="ROS 1 .bag files or ROS 2 bag folders, one per episode.")
    mapping: str = param(str(EXAMPLE_MAPPING), doc="The topics-to-channels mapping file.")
    out: str = param("data/reflex-bags", doc="Dataset folder (LeRobot v3).")

    def __post_init__(self) -> None:
        validate(self)

    def check(self) -> None:
        if not self.bags:
            raise ConfigError("--bags: name at least one bag")
        load_bag_mapping(self.mapping)


@task(
    "reflex",
    config=ReflexImportConfig,
    command="import-bags",
    help="import Reflex TakkTile bags (reflex_msgs/Hand) into a hand dataset",
    flags={"bags": "bags", "mapping": "mapping"},
    output_field="out",
)
def import_reflex(cfg: ReflexImportConfig, out: Path, executor: ExecutorConfig | None = None):
    info = import_reflex_bags(list(cfg.bags), cfg.mapping, out)
    print(f"[import] {out}: {info['total_episodes']} episodes, {info['total_frames']} frames")
