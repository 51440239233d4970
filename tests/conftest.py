import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path

import pytest

DATASET = Path(__file__).resolve().parent.parent / "data" / "pivot-demos"


@pytest.fixture(scope="session")
def small_model(tmp_path_factory):
    """A small predictive model (3 epochs on the bundled demonstrations), exported to ONNX:
    what evaluations need to run, not a model to measure."""
    from slipkit.pivot.data.dataset import DatasetConfig, build_samples, split_samples
    from slipkit.pivot.data.lerobot import read_dataset
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model

    cfg = DatasetConfig()
    _, episodes = read_dataset(DATASET)
    parts = split_samples(build_samples(episodes, cfg), cfg)
    result = train_model(
        parts["train"],
        parts["val"],
        model_cfg=ModelConfig(hidden=(32, 32)),
        train_cfg=TrainConfig(max_epochs=3),
    )
    return export_onnx(result, tmp_path_factory.mktemp("model") / "small.onnx", {})
