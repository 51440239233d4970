"""A Gymnasium environment for the pivot task of paper 000: ``slipkit/Pivot-v0``.

Observation: a dict with ``paper_inputs`` (the paper's 60 values: 56 static taxels in kPa,
2 dynamic values, the end-effector angle ``a`` in deg, the gripper closing ``g`` in counts)
and ``target_deg``. Action: the gripper's closing value g in [0, 255] (Robotiq register
style; 0 = open), or with ``normalize=True`` an action in [-1, 1] (mapped onto 0..255) and
observations scaled to [-1, 1] by their bounds. The episode starts from the paper's start (a
firm hold, 10 degrees from vertical, :func:`~slipkit.pivot.experiments.episode.reset_trial`,
the pivot task's own reset); the agent has to loosen the grip, let the bar slip, and
re-close so that it rests at the target.

Reward (:func:`step_reward`), with ``T = max_steps`` (default the task's step cap,
:attr:`~slipkit.pivot.experiments.episode.EndRules.max_steps`): every step costs
``|angle - target| / 180 / T``, and an episode's costs stop adding up at 1; **stopping within
+-5 deg** of the target (the bar resting there for ``REST_S``) ends the episode with +1, the
best outcome; **dropping** the bar ends it with -2, the worst: any episode without a drop
returns at least -1, any with one at most -2. Truncation: ``gymnasium.make``'s
``max_episode_steps`` (default ``MAX_STEPS``), honoured as given; an env built directly
truncates itself at ``max_steps``.
``render_mode``: ``"rgb_array"`` (off-screen, MuJoCo's renderer) or ``"human"`` (MuJoCo's
viewer; needs a display).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slipkit.core.config import ConfigError
from slipkit.core.render import SceneRenderer, require_display
from slipkit.pivot.experiments.episode import START_DEG, EndRules, reset_trial
from slipkit.pivot.experiments.media import pivot_camera
from slipkit.pivot.interface import CONTROL_DT_S, PivotCommand
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

__all__ = ["PivotEnv", "MAX_STEPS", "SUCCESS_TOL_DEG", "REST_S", "step_reward"]

#: The pivot task's step cap (the evaluation's trials end there too).
MAX_STEPS = EndRules().max_steps
#: Success band around the target, deg.
SUCCESS_TOL_DEG = 5.0
#: The bar must rest (below ``REST_SPEED_DEG_S``) inside the band this long, s.
REST_S = 0.3
REST_SPEED_DEG_S = 5.0
DROP_REWARD = -2.0
SUCCESS_REWARD = 1.0


def step_reward(error_deg: float, dropped: bool, resting_in_band: bool, horizon: int) -> float:
    """One step's reward (see the module docstring): drop -2, success +1, else the error."""
    if dropped:
        return DROP_REWARD
    if resting_in_band:
        return SUCCESS_REWARD
    return -min(abs(error_deg), 180.0) / 180.0 / horizon


class PivotEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": int(round(1 / CONTROL_DT_S))}

    def __init__(
        self,
        config: PivotWorldConfig | None = None,
        target_deg: float | None = None,
        max_steps: int = MAX_STEPS,
        render_mode: str | None = None,
        normalize: bool = False,
        width: int = 320,
        height: int = 240,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode = {render_mode!r}: one of None, 'rgb_array', 'human'")
        if int(max_steps) < 1:
            raise ConfigError(f"max_steps = {max_steps!r} must be >= 1")
        if render_mode == "human":
            require_display()
        self.world = PivotWorld(config)
        self.fixed_target = target_deg
        self.max_steps = int(max_steps)
        self.normalize = bool(normalize)
        cfg = self.world.config
        n_tax = 2 * cfg.tactile.rows * cfg.tactile.cols
        self._low = np.concatenate([np.zeros(n_tax + 2), [-360.0, 0.0]]).astype(np.float32)
        self._high = np.concatenate(
            [
                np.full(n_tax, cfg.tactile.full_scale_kpa),
                np.full(2, cfg.dynamic.full_scale),
                [360.0, 255.0],
            ]
        ).astype(np.float32)
        if self.normalize:
            box = spaces.Box(-1.0, 1.0, (n_tax + 4,), dtype=np.float32)
            target = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
            self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        else:
            box = spaces.Box(self._low, self._high, dtype=np.float32)
            target = spaces.Box(0.0, 180.0, (1,), dtype=np.float32)
            self.action_space = spaces.Box(0.0, 255.0, (1,), dtype=np.float32)
        self.observation_space = spaces.Dict({"paper_inputs": box, "target_deg": target})
        self.render_mode = render_mode
        self._size = (int(width), int(height))
        self._renderer: SceneRenderer | None = None
        self._viewer = None
        self.observation = None  # the last PivotObservation (for scripted baselines)

    def _obs(self, obs) -> dict:
        x = np.clip(obs.paper_inputs(), self._low, self._high).astype(np.float32)
        t = np.array([self.target], np.float32)
        if self.normalize:
            x = (2.0 * (x - self._low) / (self._high - self._low) - 1.0).astype(np.float32)
            t = ((t - 90.0) / 90.0).astype(np.float32)
        return {"paper_inputs": x, "target_deg": t}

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
        self.observation = reset_trial(self.world, world_seed, START_DEG)
        self.steps, self._rest_steps, self._cost = 0, 0, 0.0
        if self._renderer is not None:  # a new object compiles a new model
            self._renderer.close()
            self._renderer = None
        return self._obs(self.observation), {"angle_deg": self.world.ground_truth().angle_deg}

    def _closing(self, action) -> int:
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        if self.normalize:
            a = (np.clip(a, -1.0, 1.0) + 1.0) * 127.5
        return int(np.clip(np.rint(a), 0, 255))

    def step(self, action):
        g = self._closing(action)
        self.observation = self.world.step(PivotCommand(grip_position=g))
        truth = self.world.ground_truth()
        self.steps += 1
        error = truth.angle_deg - self.target
        resting = (
            abs(error) <= SUCCESS_TOL_DEG and abs(truth.angular_velocity_deg_s) < REST_SPEED_DEG_S
        )
        self._rest_steps = self._rest_steps + 1 if resting else 0
        success = self._rest_steps >= int(round(REST_S / CONTROL_DT_S))
        reward = step_reward(error, bool(truth.dropped), success, self.max_steps)
        if reward < 0.0 and not truth.dropped:  # the error costs of an episode add up to <= 1
            reward = -min(-reward, 1.0 - self._cost)
            self._cost -= reward
        terminated = bool(truth.dropped) or success
        # made by gymnasium.make (spec set): its TimeLimit truncates at max_episode_steps
        truncated = not terminated and self.spec is None and self.steps >= self.max_steps
        info = {"angle_deg": truth.angle_deg, "dropped": truth.dropped, "success": success}
        if self.render_mode == "human":
            self.render()
        return self._obs(self.observation), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                w, h = self._size
                self._renderer = SceneRenderer(self.world.model, w, h, **pivot_camera(self.world))
            return self._renderer.frame(self.world.data)
        if self.render_mode == "human":
            import mujoco.viewer

            if self._viewer is None or not self._viewer.is_running():
                self._viewer = mujoco.viewer.launch_passive(self.world.model, self.world.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _register() -> None:
    # ``import slipkit.pivot.env`` registers the environment, or let Gymnasium import it:
    # ``gymnasium.make("slipkit.pivot.env:slipkit/Pivot-v0")``.
    if "slipkit/Pivot-v0" not in gym.registry:
        gym.register(
            id="slipkit/Pivot-v0",
            entry_point="slipkit.pivot.env:PivotEnv",
            max_episode_steps=MAX_STEPS,
        )


_register()
