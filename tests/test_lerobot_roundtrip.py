"""The real LeRobot reads slipkit's dataset, and slipkit reads what LeRobot appends.

LeRobot runs in its own environment (``.venv-lerobot``; requirements/lerobot-env.txt);
``make test`` (and ``make test-lerobot``, this test alone) builds it and points
``SLIPKIT_LEROBOT_PYTHON`` at it, so there the test always runs and fails if the environment
is missing. A plain ``pytest`` without that environment skips it with the command to build it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slipkit.core.executor import ExecutorConfig
from slipkit.hand.experiments.hold_dataset import TASKS, read_recordings, write_recordings
from slipkit.hand.experiments.hold_trial import RecordingSpec, run_trial
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.experiments.demonstrations import TASK, DemoConfig, collect
from slipkit.pivot.world import PivotWorldConfig

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "tests" / "lerobot_roundtrip.py"
#: the hand's recordings of the test: one per disturbance, each its own task string
DISTURBANCES = ("gravity", "pull")


def _lerobot_python() -> Path:
    given = os.environ.get("SLIPKIT_LEROBOT_PYTHON")
    path = Path(given) if given else REPO / ".venv-lerobot" / "bin" / "python"
    if not path.is_file():
        if given:  # make test asked for it: its absence is a failure
            pytest.fail(
                f"SLIPKIT_LEROBOT_PYTHON={given} does not exist (make .venv-lerobot/.installed)"
            )
        pytest.skip("no LeRobot environment: make test (or make test-lerobot) builds it")
    return path


def test_lerobot_loads_iterates_and_appends_and_slipkit_reads_it_back(tmp_path):
    python = _lerobot_python()
    root = tmp_path / "demos"
    collect(
        PivotWorldConfig(),
        DemoConfig(episodes=3, seed=1),
        root,
        ExecutorConfig(kind="serial"),
        progress=lambda m: None,
    )
    _, ours = read_dataset(root)
    hand_root = tmp_path / "hand"
    recordings = [
        run_trial(
            RecordingSpec(DEFAULT_HAND_OBJECTS[1], "obj", 90.0, d, seed=k, level=0.3, record=True)
        ).record()
        for k, d in enumerate(DISTURBANCES)
    ]
    write_recordings(hand_root, recordings, {})
    _, hand_eps = read_recordings(hand_root)
    out = tmp_path / "seen.json"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(tmp_path / "hf")}
    run = subprocess.run(
        [
            str(python),
            "-W",
            "ignore::DeprecationWarning",
            str(SCRIPT),
            str(root),
            str(out),
            str(hand_root),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    seen = json.loads(out.read_text())
    frames = sum(len(ep) for ep in ours)
    assert seen["num_frames"] == frames and seen["num_episodes"] == 3
    assert seen["batches"] == -(-frames // 64)
    # the task strings come back as text, and LeRobot finds the task's index
    assert seen["tasks_seen"] == [TASK] and seen["item_task"] == TASK
    assert seen["task_index"] == 0
    assert seen["ee_angle_shape"] == []  # a shape-[1] feature is a scalar to LeRobot
    # delta_timestamps: frames 3, 4, 5 of observation.state; the next 20 actions of frame 0
    state = ours[0].arrays["observation.state"]
    assert np.allclose(seen["state_frames_3_to_5"], state[3:6])
    assert np.allclose(seen["action_0_to_19"], ours[0].arrays["action"][:20, 0])
    assert seen["action_padded"] > 0  # past each episode's end the actions are padded
    # the episode LeRobot's writer appended, read back by slipkit's validating reader
    info, back = read_dataset(root)
    assert info["total_episodes"] == 4 and len(back) == 4
    appended = back[-1]
    assert appended.task == TASK and appended.meta == {}
    for key, values in seen["appended"].items():
        want = np.asarray(values, np.float32).reshape(len(appended), -1)
        assert np.array_equal(appended.arrays[key].reshape(len(appended), -1), want), key
    # the hand's recordings: both disturbances' tasks come back as text
    assert seen["hand"]["num_frames"] == sum(len(ep) for ep in hand_eps)
    assert seen["hand"]["tasks_seen"] == sorted(TASKS[d] for d in DISTURBANCES)
    assert seen["hand"]["state_shape"] == [3, 33]
    for a, b in zip(ours, back[:3], strict=True):  # the recorded ones are unchanged
        assert np.array_equal(a.arrays["observation.state"], b.arrays["observation.state"])


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
