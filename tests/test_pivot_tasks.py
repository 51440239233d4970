"""The pivot tasks in the registry: configs round-trip through config.json, flags apply."""

import json

import pytest

import slipkit.pivot.experiments.tasks  # noqa: F401  (registers the pivot tasks)
from slipkit.core.config import ConfigError
from slipkit.core.registry import build_config, config_document, config_from_document, get_task

PIVOT_TASKS = [
    ("demo", "pivot"),
    ("slip", "pivot"),
    ("collect", "pivot"),
    ("train", "pivot"),
    ("search", "pivot"),
    ("evaluate", "pivot"),
    ("evaluate", "transport"),
]


@pytest.mark.parametrize(("command", "name"), PIVOT_TASKS)
def test_config_json_round_trips(command, name):
    spec = get_task(command, name)
    cfg = spec.config()
    for c in (cfg, cfg.quick()) if hasattr(cfg, "quick") else (cfg,):
        doc = json.loads(json.dumps(config_document(spec, c)))
        assert config_from_document(spec, doc) == c


def test_demo_seed_sets_every_seed_and_quick_is_small():
    spec = get_task("demo", "pivot")
    cfg = build_config(spec, quick=True, overrides={"seed": 7})
    seeds = {
        cfg.demonstrations.seed,
        cfg.dataset.seed,
        cfg.train.seed,
        cfg.evaluation.seed,
        cfg.transport.seed,
    }
    assert seeds == {7}
    assert cfg.demonstrations.episodes == 30 and cfg.evaluation.trials_per_target == 4
    # quick: the in-range set at the targets and 8 unseen objects (not the full 40)
    assert [s.name for s in cfg.object_sets] == ["in_range"] and cfg.unseen.objects == 8
    full = build_config(spec, overrides={"seed": 7})
    assert [s.name for s in full.object_sets] == ["in_range"]
    assert full.unseen.objects == 40 and full.unseen.seed >= 10000
    assert full.demonstrations.objects == "distribution"


def test_evaluate_objects_file_calibrates_on_training_draws(tmp_path):
    f = tmp_path / "my.yaml"
    f.write_text("objects:\n  - name: rod\n    mass_kg: 0.3\n")
    spec = get_task("evaluate", "pivot")
    cfg = build_config(spec, overrides={"objects": str(f), "trials": 2})
    assert [s.name for s in cfg.object_sets] == ["my"]
    assert cfg.object_sets[0].objects[0].mass_kg == 0.3
    # the look-ahead is calibrated on training draws of the distribution, not on the file
    assert len(cfg.calibration_objects) == 40
    assert "rod" not in [o.name for o in cfg.calibration_objects]
    assert all(o.name.startswith("s1_") for o in cfg.calibration_objects)
    assert cfg.evaluation.trials_per_target == 2
    assert cfg.unseen.objects == 0  # the user's objects replace the unseen-object benchmark


def test_no_videos_turns_the_pivot_videos_off(capsys):
    # the flag is shared with the hold task (a yes/no there); the pivot's field counts videos
    spec = get_task("evaluate", "pivot")
    assert build_config(spec, overrides={"videos": False}).evaluation.videos == 0
    assert build_config(spec, overrides={"videos": True}).evaluation.videos == 1
    from slipkit.cli import main

    assert main(["evaluate", "--task", "pivot", "--no-videos"]) == 2
    err = capsys.readouterr().err
    assert "--model" in err and "videos" not in err  # only the missing model is refused


def test_train_flags_map_onto_the_sub_configs():
    spec = get_task("train", "pivot")
    cfg = build_config(
        spec,
        overrides={"seed": 3, "hidden": [64, 64], "compare_splits": False, "max_epochs": 5},
    )
    assert cfg.dataset.seed == cfg.train.seed == 3 and cfg.model.hidden == (64, 64)
    assert not cfg.compare_splits and cfg.train.max_epochs == 5


def test_evaluate_refuses_a_missing_model(tmp_path):
    spec = get_task("evaluate", "pivot")
    with pytest.raises(ConfigError, match="--model"):
        spec.run(spec.config(), tmp_path, None)
