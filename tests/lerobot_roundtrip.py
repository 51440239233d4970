"""Run inside the LeRobot environment (``make .venv-lerobot/.installed``), not by pytest directly.

``python tests/lerobot_roundtrip.py DATASET_ROOT OUT.json [HAND_ROOT]``: loads a slipkit
dataset (and the hand's recordings) with the
real ``LeRobotDataset``, iterates a torch DataLoader with ``delta_timestamps``, reads the
task strings back, appends one episode with LeRobot's own writer, and writes what it saw
to ``OUT.json`` for ``tests/test_lerobot_roundtrip.py`` to compare with slipkit's reader.
"""

import json
import sys

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

REPO_ID = "slipkit/pivot-demos"
APPENDED_FRAMES = 12


def _appended_frames(features: dict, task: str) -> list[dict]:
    rng = np.random.default_rng(7)
    frames = []
    for _ in range(APPENDED_FRAMES):
        frame = {"task": task}
        for name, ft in features.items():
            if ft["names"] is None:  # timestamp, frame_index, ...: LeRobot fills them in
                continue
            frame[name] = rng.uniform(0.0, 100.0, tuple(ft["shape"])).astype(np.float32)
        frames.append(frame)
    return frames


def hand(root: str) -> dict:
    """The hand's recordings: loaded, iterated with a 3-frame state history, tasks as text."""
    ds = LeRobotDataset("slipkit/hand-recordings", root=root,
                        delta_timestamps={"observation.state": [-0.008, -0.004, 0.0]})  # fmt: skip
    loader = torch.utils.data.DataLoader(ds, batch_size=256, shuffle=False, num_workers=0)
    tasks, shape = set(), None
    for batch in loader:
        tasks |= set(batch["task"])
        shape = list(batch["observation.state"].shape[1:])
    return {"num_frames": ds.num_frames, "tasks_seen": sorted(tasks), "state_shape": shape}


def main(root: str, out: str, hand_root: str | None = None) -> None:
    meta = LeRobotDatasetMetadata(REPO_ID, root=root)
    task = meta.tasks.index[0]
    fps = meta.fps
    delta = {
        "observation.state": [-2 / fps, -1 / fps, 0.0],
        "action": [k / fps for k in range(20)],
    }
    ds = LeRobotDataset(REPO_ID, root=root, delta_timestamps=delta)
    loader = torch.utils.data.DataLoader(ds, batch_size=64, shuffle=False, num_workers=0)
    batches = 0
    first_state, tasks_seen, pads = None, set(), 0
    for batch in loader:
        if first_state is None:
            first_state = batch["observation.state"][5].tolist()  # frame 5: frames 3, 4, 5
            first_action = batch["action"][0].tolist()
        assert batch["observation.state"].shape[1:] == (3, 60), batch["observation.state"].shape
        assert batch["action"].shape[1:] == (20,), batch["action"].shape
        tasks_seen |= set(batch["task"])
        pads += int(batch["action_is_pad"].sum())
        batches += 1
    item = ds[0]
    result = {
        "num_frames": ds.num_frames,
        "num_episodes": ds.num_episodes,
        "batches": batches,
        "tasks_seen": sorted(tasks_seen),
        "item_task": item["task"],
        "task_index": meta.get_task_index(task),
        "state_frames_3_to_5": first_state,
        "action_0_to_19": first_action,
        "action_padded": pads,
        "ee_angle_shape": list(item["observation.ee_angle"].shape),
    }
    writer = LeRobotDataset(REPO_ID, root=root)
    frames = _appended_frames(writer.meta.features, task)
    for frame in frames:
        writer.add_frame(dict(frame))
    writer.save_episode()
    writer.finalize()
    if hand_root:
        result["hand"] = hand(hand_root)
    result["appended"] = {
        k: np.stack([f[k] for f in frames]).tolist() for k in frames[0] if k != "task"
    }
    with open(out, "w") as fh:
        json.dump(result, fh)


if __name__ == "__main__":
    main(*sys.argv[1:4])
