"""Temporal predictive models (frame stack, GRU): training, ONNX export, and the torch-free
runtime that holds the frame history."""

from pathlib import Path

import numpy as np
import onnx
import pytest

from slipkit.core.config import ConfigError
from slipkit.pivot.data.dataset import DatasetConfig, build_samples, context_windows, split_samples
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model
from slipkit.pivot.model.runtime import PredictiveModel

DATASET = Path(__file__).resolve().parent.parent / "data" / "pivot-demos"


@pytest.fixture(scope="module")
def episodes():
    return read_dataset(DATASET)[1][:12]


@pytest.fixture(scope="module", params=["stack", "gru"])
def temporal(request, episodes, tmp_path_factory):
    """A small temporal model of each architecture (6 frames), exported."""
    cfg = ModelConfig(hidden=(32, 32), architecture=request.param, context_frames=6)
    data_cfg = DatasetConfig()
    parts = split_samples(build_samples(episodes, data_cfg, cfg.frames), data_cfg)
    result = train_model(parts["train"], parts["val"], cfg, TrainConfig(max_epochs=3))
    path = export_onnx(result, tmp_path_factory.mktemp(request.param) / "m.onnx", {})
    return result, path, parts


def test_windows_hold_the_last_frames_oldest_first_and_repeat_the_first():
    x = np.arange(5, dtype=np.float32)[:, None] * np.ones((1, 3), np.float32)
    w = context_windows(x, 3)
    assert w.shape == (5, 3, 3)
    assert w[:, :, 0].tolist() == [[0, 0, 0], [0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4]]


def test_onnx_runtime_matches_torch_on_windows(temporal):
    result, path, parts = temporal
    test = parts["test"]
    assert test.x.shape[1:] == (6, 60)
    reference = result.predict(test.x)
    out = PredictiveModel(path).predict(test.x)
    assert out.shape == (len(test), 20)
    assert np.max(np.abs(out - reference)) / np.abs(reference).max() < 1e-5
    assert PredictiveModel(path).predict(test.x[0]).shape == (20,)


def test_predict_step_holds_the_history_and_reset_forgets_it(temporal, episodes):
    from slipkit.pivot.data.dataset import episode_inputs

    _, path, _ = temporal
    model = PredictiveModel(path)
    frames = episode_inputs(episodes[0])[:30]
    expected = model.predict(context_windows(frames, 6))
    for _ in range(2):  # the second pass after reset() repeats the first exactly
        model.reset()
        steps = np.stack([model.predict_step(f) for f in frames])
        np.testing.assert_allclose(steps, expected, rtol=1e-5, atol=1e-4)
    # without reset the history of the last episode leaks into the first frames
    leaked = model.predict_step(frames[0])
    assert np.max(np.abs(leaked - expected[0])) > 1e-3


def test_artifact_names_the_architecture_and_refuses_bad_use(temporal):
    result, path, _ = temporal
    model = PredictiveModel(path)
    arch = result.model_cfg.architecture
    assert model.context_frames == 6 and model.architecture == arch
    assert model.metadata["model"]["architecture"] == arch
    proto = onnx.load(str(path))
    assert "last 6 frames" in proto.doc_string and proto.producer_name == "slipkit"
    with pytest.raises(ConfigError, match="backend='onnxruntime'"):
        PredictiveModel(path, backend="numpy")
    with pytest.raises(ConfigError, match=r"windows \(6, 60\)"):
        model.predict(np.zeros(60, np.float32))
    with pytest.raises(ConfigError, match="one frame of 60"):
        model.predict_step(np.zeros((6, 60), np.float32))


def test_the_mlp_keeps_its_single_frame_api(episodes, tmp_path):
    data_cfg = DatasetConfig()
    parts = split_samples(build_samples(episodes, data_cfg), data_cfg)
    result = train_model(
        parts["train"], parts["val"], ModelConfig(hidden=(16,)), TrainConfig(max_epochs=2)
    )
    model = PredictiveModel(export_onnx(result, tmp_path / "m.onnx", {}))
    x = parts["test"].x
    model.reset()  # a no-op for the MLP
    np.testing.assert_allclose(model.predict_step(x[3]), model.predict(x[3]), rtol=1e-6)
    assert model.predict(x[:5]).shape == (5, 20) and model.context_frames == 1


def test_model_config_validates_the_context():
    assert ModelConfig().frames == 1 and ModelConfig(architecture="gru").frames == 10
    with pytest.raises(ConfigError, match="context_frames = 5: the mlp sees one frame"):
        ModelConfig(context_frames=5)
    with pytest.raises(ConfigError, match="context_frames = 1: a temporal model"):
        ModelConfig(architecture="stack", context_frames=1)
    with pytest.raises(ConfigError, match="architecture"):
        ModelConfig(architecture="lstm")
    with pytest.raises(ConfigError, match="windows of 1 frames"):
        data_cfg = DatasetConfig()
        s = build_samples(read_dataset(DATASET)[1][:10], data_cfg)
        parts = split_samples(s, data_cfg)
        train_model(parts["train"], parts["val"], ModelConfig(architecture="gru"))
