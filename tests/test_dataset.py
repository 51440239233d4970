"""Demonstrations on disk: LeRobot v3 layout, episode boundaries, resume after Ctrl-C."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from slipkit.core.config import ConfigError
from slipkit.core.control import Done
from slipkit.core.executor import ExecutorConfig
from slipkit.pivot.control.protocol import Opened
from slipkit.pivot.data.dataset import DatasetConfig, Normalizer, build_samples, split_samples
from slipkit.pivot.data.lerobot import (
    FEATURES,
    STAT_NAMES,
    DatasetEpisode,
    DatasetError,
    read_dataset,
)
from slipkit.pivot.experiments.demonstrations import DemoConfig, Demonstrator, collect
from slipkit.pivot.world import PivotWorldConfig

SERIAL = ExecutorConfig(kind="serial")
DATASET = Path(__file__).resolve().parent.parent / "data" / "pivot-demos"


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "demos"
    collect(
        PivotWorldConfig(), DemoConfig(episodes=6, seed=3), root, SERIAL, progress=lambda m: None
    )
    return root


def test_layout_and_schema_are_lerobot_v3(small_dataset):
    root = small_dataset
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 100
    assert info["total_episodes"] == 6 and info["slipkit"]["complete"]
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert name in info["features"]
    assert info["features"]["observation.tactile.static"]["shape"] == [56]
    assert info["features"]["observation.tactile.static"]["dtype"] == "float32"
    assert info["features"]["observation.state"]["shape"] == [60]
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    # shape-[1] features are scalar columns, as LeRobot reads them
    assert data.schema.field("observation.ee_angle").type == pa.float32()
    assert data.schema.field("action").type == pa.float32()
    assert data.num_rows == info["total_frames"]
    static_type = data.schema.field("observation.tactile.static").type
    assert pa.types.is_fixed_size_list(static_type) and static_type.list_size == 56
    assert static_type.value_type == pa.float32()
    assert data.schema.field("index").type == pa.int64()
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats["observation.tactile.dynamic"]) == set(STAT_NAMES)
    assert len(stats["observation.tactile.static"]["q99"]) == 56
    tasks = pq.read_table(root / "meta/tasks.parquet")
    pandas_meta = json.loads(tasks.schema.metadata[b"pandas"])  # the task is the index
    assert pandas_meta["index_columns"] == ["__index_level_0__"]
    assert tasks.to_pydict() == {
        "task_index": [0],
        "__index_level_0__": [info["slipkit"]["task_description"]],
    }
    assert not (root / "staging").exists()


def test_episode_boundaries_and_implicit_columns(small_dataset):
    eps = pq.read_table(small_dataset / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    data = pq.read_table(small_dataset / "data/chunk-000/file-000.parquet")
    index = np.asarray(data.column("index"))
    assert np.array_equal(index, np.arange(len(index)))
    end = 0
    for k, ep in enumerate(eps):
        assert ep["episode_index"] == k and ep["dataset_from_index"] == end
        end = ep["dataset_to_index"]
        assert ep["length"] == ep["dataset_to_index"] - ep["dataset_from_index"]
        rows = data.slice(ep["dataset_from_index"], ep["length"])
        assert set(np.asarray(rows.column("episode_index")).tolist()) == {k}
        assert np.array_equal(np.asarray(rows.column("frame_index")), np.arange(ep["length"]))
        ts = np.asarray(rows.column("timestamp"))
        assert np.allclose(np.diff(ts), 0.01, atol=1e-5)
        assert len(ep["stats/label.true_angle/mean"]) == 1
        for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
            assert ep[f"stats/{name}/count"] == [ep["length"]]
        assert ep["stats/episode_index/min"] == [k] == ep["stats/episode_index/max"]
    assert end == data.num_rows


def test_demonstrations_follow_the_papers_protocol(small_dataset):
    _, episodes = read_dataset(small_dataset)
    for ep in episodes:
        true = ep.arrays["label.true_angle"].ravel()
        assert abs(true[0] - 10.0) < 1.0, "the gripper starts rotated by 10 degrees"
        # the recording ends right past 180, or past 150 once the bar has nearly come to rest
        # (Coulomb friction stops it short of hanging straight down)
        speed = abs(true[-1] - true[-2]) / 0.01  # deg/s over the last frame
        assert (true[:-1] <= 180.0).all()
        assert true[-1] > 180.0 or (true[-1] > 150.0 and speed < 45.0)
        assert ep.meta["outcome"] == "done"
        a = ep.arrays["observation.ee_angle"].ravel()
        assert np.allclose(a, 10.0)
        # the slight opening: the closing value drops from the hold to the opening
        cmd = ep.arrays["action"].ravel()
        assert cmd[0] == ep.meta["hold_closing"] and cmd[-1] == ep.meta["open_closing"]
        assert ep.meta["open_closing"] < ep.meta["hold_closing"]
        # labels come from the accelerometer: close to the true angle, not equal
        lab = ep.arrays["label.accel_angle"].ravel()
        assert np.median(np.abs(lab - true)) < 5.0 and not np.allclose(lab, true)


def test_interrupted_collection_keeps_episodes_and_resumes_identically(tmp_path, small_dataset):
    root = tmp_path / "demos"
    calls = []

    def interrupt_after_three(message):
        calls.append(message)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        collect(
            PivotWorldConfig(),
            DemoConfig(episodes=6, seed=3),
            root,
            SERIAL,
            progress=interrupt_after_three,
        )
    with pytest.raises(DatasetError, match=r"incomplete dataset \(3 of 6 episodes\)"):
        read_dataset(root)  # training refuses it by default
    info, partial = read_dataset(root, require_complete=False)  # readable after the interruption
    assert info["total_episodes"] == 3 and not info["slipkit"]["complete"]
    messages = []
    collect(
        PivotWorldConfig(), DemoConfig(episodes=6, seed=3), root, SERIAL, progress=messages.append
    )
    assert any("resuming: 3 episodes already recorded, 3 to go" in m for m in messages)
    _, resumed = read_dataset(root)
    _, reference = read_dataset(small_dataset)
    for a, b in zip(resumed, reference, strict=True):
        for key in a.arrays:
            assert np.array_equal(a.arrays[key], b.arrays[key]), key


def test_resume_with_other_configs_is_refused(tmp_path):
    root = tmp_path / "demos"
    (root / "staging").mkdir(parents=True)
    (root / "staging" / "configs.json").write_text("{}")
    with pytest.raises(ConfigError, match="other configs"):
        collect(PivotWorldConfig(), DemoConfig(episodes=2), root, SERIAL, progress=lambda m: None)


def test_local_pool_and_ray_record_the_same_dataset(tmp_path, small_dataset):
    _, reference = read_dataset(small_dataset)
    for kind in ("local", "ray"):
        root = tmp_path / kind
        collect(
            PivotWorldConfig(),
            DemoConfig(episodes=6, seed=3),
            root,
            ExecutorConfig(kind=kind, workers=2),
            progress=lambda m: None,
        )
        _, eps = read_dataset(root)
        for a, b in zip(eps, reference, strict=True):
            assert np.array_equal(
                a.arrays["observation.tactile.static"], b.arrays["observation.tactile.static"]
            )


def _fake_episode(index, labels):
    n = len(labels)
    arrays = {f.name: np.zeros((n, *f.shape), np.float32) for f in FEATURES}
    arrays["label.accel_angle"] = np.asarray(labels, np.float32).reshape(n, 1)
    arrays["label.true_angle"] = np.asarray(labels, np.float32).reshape(n, 1) + 0.5
    arrays["observation.tactile.static"][:] = np.arange(n)[:, None]
    arrays["timestamp"] = np.arange(n) * 0.01
    return DatasetEpisode(index, arrays, {})


def test_targets_are_the_next_20_labels_with_the_end_rule():
    labels = [-5.0] + list(np.linspace(10, 175, 30)) + [181.0]
    s = build_samples([_fake_episode(0, labels)], DatasetConfig(horizon=20))
    # the first (-5) and last (181) samples are removed; the rest keep their frame index
    assert s.frame[0] == 1 and s.frame[-1] == 30 and len(s) == 30
    lab = np.asarray(labels, np.float32)
    assert np.array_equal(s.y[0], lab[2:22])
    # near the end the last recorded label (181) is repeated
    assert np.array_equal(s.y[-1], np.full(20, 181.0, np.float32))
    assert np.array_equal(s.y[-5][:4], lab[27:31]) and (s.y[-5][4:] == 181.0).all()
    assert np.allclose(s.y_true, s.y + 0.5)


def test_episode_split_holds_out_whole_demonstrations_sample_split_leaks():
    eps = [_fake_episode(i, np.linspace(10, 170, 40)) for i in range(20)]
    s = build_samples(eps, DatasetConfig())
    by_ep = split_samples(s, DatasetConfig(split="episodes"))
    sets = {k: set(v.episode.tolist()) for k, v in by_ep.items()}
    assert not (sets["train"] & sets["test"]) and not (sets["train"] & sets["val"])
    assert [len(sets[k]) for k in ("train", "val", "test")] == [14, 4, 2]
    by_sample = split_samples(s, DatasetConfig(split="samples"))
    assert set(by_sample["train"].episode.tolist()) & set(by_sample["test"].episode.tolist())
    assert abs(len(by_sample["train"]) / len(s) - 0.7) < 0.01


def test_normalisation_uses_the_training_split_only():
    eps = [_fake_episode(i, np.linspace(10, 170, 40)) for i in range(10)]
    s = build_samples(eps, DatasetConfig())
    parts = split_samples(s, DatasetConfig())
    norm = Normalizer.fit(parts["train"])
    assert np.allclose(norm.x_mean, parts["train"].x.mean(0))
    # the fake taxels vary; every other feature is constant and gets scale 0 (ignored)
    assert np.all(norm.x_scale[:56] > 0) and np.all(norm.x_scale[56:] == 0)
    assert np.allclose(norm.x_scale[:56], 1.0 / parts["train"].x[:, :56].std(0), rtol=1e-5)


def test_a_complete_dataset_is_not_mixed_with_other_configs(small_dataset):
    messages = []
    info = collect(
        PivotWorldConfig(),
        DemoConfig(episodes=6, seed=3),
        small_dataset,
        SERIAL,
        progress=messages.append,
    )
    assert info["total_episodes"] == 6 and "already a complete dataset" in messages[0]
    with pytest.raises(ConfigError, match="recorded with other configs"):
        collect(
            PivotWorldConfig(),
            DemoConfig(episodes=6, seed=4),
            small_dataset,
            SERIAL,
            progress=lambda m: None,
        )


def test_label_median_filter_removes_spikes_without_lag():
    from slipkit.pivot.data.dataset import median_filter

    ramp = np.linspace(10.0, 180.0, 100).astype(np.float32)
    spiky = ramp.copy()
    spiky[[20, 21, 50, 77]] += np.array([40.0, -35.0, 60.0, -50.0], np.float32)
    clean = median_filter(spiky, 9)
    step = float(ramp[1] - ramp[0])
    # spikes of 35-60 deg are gone; the ramp comes through without lag, to within one sample
    assert np.max(np.abs(clean - ramp)[5:-5]) <= step + 1e-4
    assert np.median(np.abs(clean - ramp)) < 1e-4
    assert np.array_equal(median_filter(spiky, 0), spiky)
    eps = [_fake_episode(0, list(spiky))]
    s = build_samples(eps, DatasetConfig(label_median_frames=9))
    assert np.max(np.abs(s.label - ramp[s.frame])[5:-5]) <= step + 1e-4


def test_the_demonstrator_opens_once_after_the_hold_and_reports_the_command_in_force():
    d = Demonstrator(hold_position=214, hold_frames=5)
    d.reset(180.0, 10.0, open_position=203)
    actions, commanded = [], []
    for k in range(9):
        actions.append(d.step(SimpleNamespace(time_s=0.01 * k)))
        commanded.append(d.diagnostics().commanded)
    assert [a.command for a in actions] == [None] * 5 + [203] + [None] * 3
    assert [type(e) for e in actions[5].events] == [Opened, Done]
    # the frame of the opening was sensed under the hold; the next ones under the opening
    assert commanded == [214] * 6 + [203] * 3
    assert d.diagnostics().t_open == pytest.approx(0.05)


@pytest.fixture(scope="module")
def distribution_demos(tmp_path_factory):
    """12 demonstrations of 12 sampled training objects, and 3 of 3 unseen objects."""
    root = tmp_path_factory.mktemp("dist")
    train = DemoConfig(episodes=12, objects="distribution", n_objects=12, object_seed=5)
    unseen = DemoConfig(episodes=3, objects="unseen", n_objects=3, object_seed=10_000)
    for name, cfg in (("train", train), ("unseen", unseen)):
        collect(PivotWorldConfig(), cfg, root / name, SERIAL, progress=lambda m: None)
    return root, train


def test_demonstrations_from_the_distribution_slip_on_every_object(distribution_demos):
    """Every sampled object slips through the protocol, opened between the sliding limit
    and the force at which the bar starts to turn."""
    from slipkit.pivot.distribution import sample
    from slipkit.pivot.feasibility import G, slip_onset_force_n

    root, cfg = distribution_demos
    world = PivotWorldConfig()
    _, episodes = read_dataset(root / "train")
    objects = sample(12, 5)
    for ep in episodes:
        obj = objects[ep.index]
        assert ep.meta["object"]["name"] == obj.name
        assert ep.meta["outcome"] == "done"
        true = ep.arrays["label.true_angle"].ravel()
        assert abs(true[0] - 10.0) < 1.0 and true[-1] > 150.0
        lo = obj.mass_kg * G / (2 * obj.friction)
        hi = slip_onset_force_n(obj, world, cfg.initial_rotation_deg)
        f = ep.meta["open_force_n"]
        assert lo + 0.2 * (hi - lo) < f < lo + 0.6 * (hi - lo)
    assert len({ep.meta["object"]["shape"] for ep in episodes}) == 2  # boxes and cylinders
    with pytest.raises(ConfigError, match="object_seed = 10000 .* training objects"):
        DemoConfig(objects="distribution", object_seed=10000)
    paper = cfg.paper()
    assert paper.objects == "paper" and paper.episodes == 100


def test_diverse_demonstrations_teach_unseen_objects_better_than_one_family(distribution_demos):
    """The same small MLP on 12 demonstrations of 12 sampled objects vs 12 of the paper's
    one object family (the bundled dataset): on unseen objects its 200 ms error is less
    than half."""
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, train_model

    root, _ = distribution_demos
    cfg = DatasetConfig()
    test = build_samples(read_dataset(root / "unseen")[1], cfg)
    rmse = {}
    for name, episodes in (
        ("diverse", read_dataset(root / "train")[1]),
        ("paper", read_dataset(DATASET)[1][:12]),
    ):
        s = build_samples(episodes, cfg)
        val = np.isin(s.episode, [episodes[0].index, episodes[1].index])
        r = train_model(
            s.take(~val), s.take(val), ModelConfig(hidden=(64, 64)), TrainConfig(max_epochs=40)
        )
        rmse[name] = float(np.sqrt(np.mean((r.predict(test.x)[:, -1] - test.y_true[:, -1]) ** 2)))
    assert rmse["diverse"] < 0.5 * rmse["paper"], rmse
    assert rmse["diverse"] < 15.0, rmse


def test_demonstrations_of_unseen_objects_are_refused_for_training(distribution_demos, tmp_path):
    from slipkit.pivot.experiments.predictive import train_pipeline

    root, _ = distribution_demos
    _, episodes = read_dataset(root / "unseen")
    assert [ep.meta["object"]["name"][:10] for ep in episodes] == [
        "s10000_000",
        "s10000_001",
        "s10000_002",
    ]
    with pytest.raises(ConfigError, match="unseen .*seed policy"):
        train_pipeline(root / "unseen", tmp_path / "run", progress=lambda m: None)
    with pytest.raises(ConfigError, match="object_seed = 9999 .* evaluation objects"):
        DemoConfig(objects="unseen", object_seed=9999)
