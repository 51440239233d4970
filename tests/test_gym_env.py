"""The Gymnasium environment passes the checker and is deterministic under a seed."""

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

from slipkit.pivot.env import MAX_STEPS  # (importing registers slipkit/Pivot-v0)


def test_env_checker_passes():
    env = gymnasium.make("slipkit/Pivot-v0")
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == MAX_STEPS == 2000  # the pivot task's 20 s cap


def test_same_seed_same_episode_and_the_bar_turns_when_opened():
    def run(seed):
        env = gymnasium.make("slipkit/Pivot-v0")
        obs, info = env.reset(seed=seed, options={"target_deg": 90.0})
        hold = obs["paper_inputs"][59]
        angles, rewards = [], []
        for k in range(120):
            action = np.array(
                [hold + 2.0 if k < 100 else 255.0], np.float32
            )  # slightly open, then close
            obs, r, term, trunc, info = env.step(action)
            angles.append(info["angle_deg"])
            rewards.append(r)
        return np.array(angles), np.array(rewards), obs

    a1, r1, o1 = run(3)
    a2, r2, o2 = run(3)
    assert np.array_equal(a1, a2) and np.array_equal(o1["paper_inputs"], o2["paper_inputs"])
    assert a1[-1] > 15.0, "opening to just past the contact lets the bar slip"
    assert abs(a1[-1] - a1[-5]) < 1.0, "re-closed: the bar stays put"
    assert np.all(r1 <= 0.0)
