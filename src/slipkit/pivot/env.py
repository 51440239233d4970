"""A Gymnasium environment for the pivot task of paper 000.

Observation: a dict with ``paper_inputs`` (the paper's 60 values: 56 static taxels in kPa,
2 dynamic values, the end-effector angle ``a`` in deg, the gripper closing ``g`` in counts)
and ``target_deg``. Action: the gripper's closing value g in [0, 255] (Robotiq register
style; 0 = open). The episode starts from the paper's start (a firm hold, 10 degrees from
vertical, :func:`~slipkit.pivot.experiments.episode.reset_trial`, the pivot task's own
reset); the agent has to loosen the grip, let the bar slip, and re-close so that it rests at
the target. Reward per step: ``-|angle - target| / 100`` (true angle); dropping the bar ends
the episode with -10 (the task's drop rule). Truncated at the task's step cap
(:attr:`~slipkit.pivot.experiments.episode.EndRules.max_steps`, 20 s at 100 Hz).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slipkit.pivot.experiments.episode import START_DEG, EndRules, reset_trial
from slipkit.pivot.interface import PivotCommand
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

__all__ = ["PivotEnv", "MAX_STEPS"]

#: The pivot task's step cap (the evaluation's trials end there too).
MAX_STEPS = EndRules().max_steps


class PivotEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        config: PivotWorldConfig | None = None,
        target_deg: float | None = None,
        max_steps: int = MAX_STEPS,
        render_mode: str | None = None,
    ) -> None:
        self.world = PivotWorld(config)
        self.fixed_target = target_deg
        self.max_steps = max_steps
        cfg = self.world.config
        n_tax = 2 * cfg.tactile.rows * cfg.tactile.cols
        low = np.concatenate([np.zeros(n_tax + 2), [-360.0, 0.0]]).astype(np.float32)
        high = np.concatenate(
            [
                np.full(n_tax, cfg.tactile.full_scale_kpa),
                np.full(2, cfg.dynamic.full_scale),
                [360.0, 255.0],
            ]
        ).astype(np.float32)
        self.observation_space = spaces.Dict(
            {
                "paper_inputs": spaces.Box(low, high, dtype=np.float32),
                "target_deg": spaces.Box(0.0, 180.0, (1,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(0.0, 255.0, (1,), dtype=np.float32)
        self.render_mode = render_mode

    def _obs(self, obs) -> dict:
        x = np.clip(
            obs.paper_inputs(),
            self.observation_space["paper_inputs"].low,
            self.observation_space["paper_inputs"].high,
        )
        return {"paper_inputs": x, "target_deg": np.array([self.target], np.float32)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "target_deg" in options:
            self.target = float(options["target_deg"])
        elif self.fixed_target is not None:
            self.target = float(self.fixed_target)
        else:
            self.target = float(self.np_random.uniform(30.0, 170.0))
        world_seed = int(self.np_random.integers(2**31))
        obs = reset_trial(self.world, world_seed, START_DEG)
        self.steps = 0
        return self._obs(obs), {"angle_deg": self.world.ground_truth().angle_deg}

    def step(self, action):
        g = int(np.clip(np.rint(np.asarray(action, dtype=np.float64).reshape(-1)[0]), 0, 255))
        obs = self.world.step(PivotCommand(grip_position=g))
        truth = self.world.ground_truth()
        self.steps += 1
        terminated = bool(truth.dropped)
        reward = -10.0 if terminated else -abs(truth.angle_deg - self.target) / 100.0
        truncated = self.steps >= self.max_steps
        info = {"angle_deg": truth.angle_deg, "dropped": truth.dropped}
        return self._obs(obs), float(reward), terminated, truncated, info


# ``import slipkit.pivot.env`` registers the environment, or let Gymnasium import it:
# ``gymnasium.make("slipkit.pivot.env:slipkit/Pivot-v0")``.
gym.register(
    id="slipkit/Pivot-v0", entry_point="slipkit.pivot.env:PivotEnv", max_episode_steps=MAX_STEPS
)
