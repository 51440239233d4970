"""The deep predictive model: artifact, torch-free runtime, and accuracy against baselines."""

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.executor import ExecutorConfig
from slipkit.pivot.data.dataset import DatasetConfig, build_samples, split_samples
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.model.runtime import PAPER_INPUTS, PredictiveModel


@pytest.fixture(scope="module")
def trained(tmp_path_factory, bundled_demos):
    """The paper's set-up at full size: 100 demonstrations (the bundled ones, recorded by
    ``slipkit collect`` on this world; recording is tested in test_dataset), 70/20/10 by
    episodes."""
    from slipkit.pivot.experiments.predictive import train_pipeline

    root = tmp_path_factory.mktemp("dpm")
    shutil.copytree(bundled_demos, root / "demos")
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


BLOCK = textwrap.dedent(
    """
    import importlib.abc, sys

    class _NoTorch(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "torch" or name.startswith("torch."):
                raise ImportError(f"{name} is not installed here (blocked by the torch-free test)")
            return None

    sys.meta_path.insert(0, _NoTorch())
    """
)
RUN = textwrap.dedent(
    """
    import sys
    from slipkit.cli import main
    code = main(sys.argv[1:])
    assert "torch" not in sys.modules, "torch was imported"
    sys.exit(code)
    """
)


def test_evaluate_quick_runs_without_torch(trained, tmp_path):
    """The core install runs the control loop and the evaluation without torch: ``slipkit
    evaluate --task pivot`` (smaller than ``--quick``: half its calibration, one trial at
    one target on one object) in a fresh interpreter where ``import torch`` fails (a
    ``sitecustomize`` on PYTHONPATH blocks it in the spawned workers too)."""
    root, _ = trained
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(BLOCK)
    config = tmp_path / "small.json"  # every step of the evaluation, each small
    small = {"targets_deg": [90.0], "videos": 0, "calibration_trials": 8}
    config.write_text(json.dumps({"evaluation": small}))
    objects = tmp_path / "bars.yaml"
    objects.write_text("objects:\n  - name: bar_200g\n    mass_kg: 0.2\n")
    env = {**os.environ, "PYTHONPATH": str(block), "SLIPKIT_PROGRESS": "lines"}
    probe = subprocess.run([sys.executable, "-c", "import torch"], env=env, capture_output=True)
    assert probe.returncode != 0 and b"blocked by the torch-free test" in probe.stderr
    args = ["evaluate", "--task", "pivot", "--config", str(config), "--trials", "1",
            "--objects", str(objects), "--model", str(root / "run" / "model.onnx"),
            "--data", str(root / "demos"), "--executor", "local", "--workers", "2",
            "--out", str(tmp_path / "runs")]  # fmt: skip
    run = subprocess.run(
        [sys.executable, "-c", RUN, *args], env=env, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr[-3000:]
    (folder,) = (tmp_path / "runs").iterdir()
    rows = [json.loads(line) for line in (folder / "trials.jsonl").read_text().splitlines()]
    assert {r["method"] for r in rows} == {
        "open_loop_timing", "reactive", "model_fixed_lookahead", "model_adaptive_lookahead",
        "model_corrective",
    }  # fmt: skip
    assert all(r["target_deg"] == 90.0 for r in rows)
    assert (folder / "pivot_summary.json").is_file()


def test_artifact_names_its_producer_version_and_purpose(trained):
    import onnx

    from slipkit.pivot.model.dpm import FORMAT_VERSION

    root, _ = trained
    proto = onnx.load(str(root / "run" / "model.onnx"))
    assert proto.producer_name == "slipkit" and "torch" in proto.producer_version
    assert proto.model_version == FORMAT_VERSION >= 1
    assert "next 20 absolute rotations" in proto.doc_string and "relu" in proto.doc_string
