"""The deep predictive model: artifact, torch-free runtime, and accuracy against baselines."""

import json
import subprocess
import sys

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.executor import ExecutorConfig
from slipkit.pivot.data.dataset import DatasetConfig, build_samples, split_samples
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.experiments.demonstrations import DemoConfig, collect
from slipkit.pivot.model.runtime import PAPER_INPUTS, PredictiveModel
from slipkit.pivot.world import PivotWorldConfig


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The paper's set-up at full size: 100 demonstrations, 70/20/10 by episodes."""
    from slipkit.pivot.experiments.predictive import train_pipeline

    root = tmp_path_factory.mktemp("dpm")
    collect(
        PivotWorldConfig(),
        DemoConfig(episodes=100),
        root / "demos",
        ExecutorConfig(kind="local"),
        progress=lambda m: None,
    )
    metrics = train_pipeline(
        root / "demos", root / "run", compare_splits=False, progress=lambda m: None
    )
    return root, metrics


def test_model_beats_both_baselines_beyond_the_first_step(trained):
    _, metrics = trained
    for target in ("label", "true"):
        e = metrics["test"][target]
        model = np.array(e["model"]["rmse_deg"])
        for baseline in ("no_change", "constant_velocity"):
            base = np.array(e[baseline]["rmse_deg"])
            assert np.all(model[1:] < base[1:]), (target, baseline, model, base)
    # against the true angle the model is good to a few degrees over the whole 200 ms
    assert max(metrics["test"]["true"]["model"]["rmse_deg"]) < 10.0


def test_runtime_matches_torch_on_the_test_split(trained):
    from slipkit.pivot.model.dpm import train_model

    root, _ = trained
    cfg = DatasetConfig()
    _, episodes = read_dataset(root / "demos")
    parts = split_samples(build_samples(episodes, cfg), cfg)
    from slipkit.pivot.model.dpm import TrainConfig, export_onnx

    result = train_model(parts["train"], parts["val"], train_cfg=TrainConfig(max_epochs=3))
    path = export_onnx(result, root / "small.onnx", {})
    reference = result.predict(parts["test"].x)
    scale = np.abs(reference).max()
    for backend in ("onnxruntime", "numpy"):
        out = PredictiveModel(path, backend=backend).predict(parts["test"].x)
        assert np.max(np.abs(out - reference)) / scale < 1e-5, backend
    single = PredictiveModel(path).predict(parts["test"].x[0])
    assert single.shape == (20,)


def test_artifact_carries_schema_normalisation_horizon_and_metadata(trained):
    root, _ = trained
    model = PredictiveModel(root / "run" / "model.onnx")
    meta = model.metadata
    assert model.horizon == 20 and meta["n_inputs"] == 60
    assert [i["feature"] for i in meta["inputs"]] == [p[0] for p in PAPER_INPUTS]
    assert len(meta["normalization"]["x_mean"]) == 60 and len(meta["normalization"]["y_std"]) == 20
    # the protocol holds a at 10 deg: the model must ignore a (scale 0), not amplify it
    assert meta["normalization"]["x_scale"][58] == 0.0
    assert meta["training"]["learning_rate"] == 0.001 and meta["model"]["activation"] == "relu"
    assert len(meta["model"]["hidden"]) == 5
    assert meta["training"]["dataset_config"]["split"] == "episodes"


def test_schema_mismatch_and_bad_files_are_refused(trained, tmp_path):
    root, _ = trained
    other = list(PAPER_INPUTS)
    other[0] = ("observation.tactile.static", 32, "kPa")
    with pytest.raises(ConfigError, match=r"schema mismatch.*observation.tactile.static\[56\]"):
        PredictiveModel(root / "run" / "model.onnx", expected_inputs=tuple(other))
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x80\x04not a model")
    with pytest.raises(ConfigError, match="not a readable ONNX model|no slipkit metadata"):
        PredictiveModel(junk)
    with pytest.raises(ConfigError, match="does not exist"):
        PredictiveModel(tmp_path / "missing.onnx")
    with pytest.raises(ConfigError, match="60"):
        PredictiveModel(root / "run" / "model.onnx").predict(np.zeros(59))


def test_the_control_loop_runtime_does_not_import_torch(trained):
    root, _ = trained
    code = (
        "import sys; from slipkit.pivot.model.runtime import PredictiveModel;"
        f"m = PredictiveModel({str(root / 'run' / 'model.onnx')!r}); import numpy as np;"
        "m.predict(np.zeros(60, np.float32)); sys.exit('torch' in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_train_run_folder_holds_plots_and_tables(trained):
    root, _ = trained
    run = root / "run"
    for name in (
        "model.onnx",
        "metrics.json",
        "horizon_errors.txt",
        "horizon_errors.png",
        "predictions.png",
    ):
        assert (run / name).stat().st_size > 0, name
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["model"]["hidden"] == [128] * 5


def test_grid_search_runs_through_the_executor_and_saves_the_choice(trained, tmp_path):
    from slipkit.pivot.experiments.predictive import SearchConfig, search_pipeline

    root, _ = trained
    cfg = SearchConfig(depths=(2, 5), widths=(32,), activations=("relu", "tanh"), max_epochs=4)
    result = search_pipeline(
        root / "demos",
        tmp_path,
        cfg,
        executor_cfg=ExecutorConfig(kind="local", workers=2),
        progress=lambda m: None,
    )
    rows = (tmp_path / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4
    best = json.loads((tmp_path / "best_model_config.json").read_text())
    assert best == result["best"]
    assert min(r["val_rmse_deg"] for r in result["rows"]) == result["rows"][0]["val_rmse_deg"]


@pytest.mark.parametrize("activation", ["tanh", "elu", "gelu"])
def test_every_activation_exports_and_runs_in_both_runtimes(trained, tmp_path, activation):
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model

    root, _ = trained
    cfg = DatasetConfig()
    _, episodes = read_dataset(root / "demos")
    parts = split_samples(build_samples(episodes[:20], cfg), cfg)
    result = train_model(
        parts["train"],
        parts["val"],
        ModelConfig(hidden=(16, 16), activation=activation),
        TrainConfig(max_epochs=2),
    )
    path = export_onnx(result, tmp_path / "m.onnx", {})
    reference = result.predict(parts["test"].x)
    scale = np.abs(reference).max()
    for backend in ("onnxruntime", "numpy"):
        out = PredictiveModel(path, backend=backend).predict(parts["test"].x)
        assert np.max(np.abs(out - reference)) / scale < 1e-5, backend
