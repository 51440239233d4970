"""stable-baselines3's PPO runs on both environments (a smoke run: no accuracy claimed;
benchmarks/bench_ppo.py trains for longer)."""

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

import slipkit.hand.env  # noqa: F401  (registers slipkit/HandHold-v0)
import slipkit.pivot.env  # noqa: F401  (registers slipkit/Pivot-v0)


def _smoke(env, policy: str, steps: int, n_steps: int, logdir) -> PPO:
    torch.set_num_threads(1)
    model = PPO(policy, env, n_steps=n_steps, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.set_logger(configure(str(logdir), []))  # not SB3's own /tmp/SB3-<date> folder
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=steps)
    assert model.num_timesteps >= steps
    changed = [
        not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True)
    ]
    assert any(changed), "the updates changed the policy"
    episodes = list(model.ep_info_buffer)
    assert episodes and all(np.isfinite(e["r"]) for e in episodes)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
    return model


def test_ppo_runs_on_the_pivot_and_hand_environments(tmp_path):
    pivot = gymnasium.make("slipkit/Pivot-v0", normalize=True, max_episode_steps=256)
    model = _smoke(pivot, "MultiInputPolicy", 2048, 512, tmp_path)
    assert all(e["l"] <= 256 for e in model.ep_info_buffer)  # episodes end by the cap
    _smoke(gymnasium.make("slipkit/HandHold-v0"), "MlpPolicy", 512, 256, tmp_path)
