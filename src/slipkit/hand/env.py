"""A Gymnasium environment for the hold task of paper 001: ``slipkit/HandHold-v0``.

Each episode is one hold trial of the hold evaluation: an object (drawn from
:data:`~slipkit.hand.objects.DEFAULT_HAND_OBJECTS`, mass and grasp depth randomised), the
hand closes until touch (the paper's touch rule, :class:`~slipkit.hand.control.touch.TouchCloser`,
run in ``reset``), then the arm lifts, holds and carries it sideways while a pull tugs at it
(:func:`~slipkit.hand.movement.lift_hold_carry`). The agent sets the grip of the two grasp
fingers: action in [-1, 1] = a change of their motor targets of up to
``MAX_STEP_RAD`` per agent step (``action_repeat`` control periods of 4 ms).

Observation (Box, all in [-1, 1] or [0, 1]): the 27 barometer values scaled by the ADC range,
the three motor loads over ``LOAD_SCALE_N``, the three motor positions over their range and
whether the arm moves. Reward: every step costs the grasp fingers' mean grip force over
``GRIP_SCALE_N``, divided by the number of agent steps (a firm squeeze throughout costs about
1); **dropping** ends the episode with -2; **holding to the end** of the movement ends it with
+1. So any held episode beats any dropped one, and a lighter hold beats a tighter one.
``render_mode="rgb_array"`` renders the hand off-screen.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slipkit.core.config import ConfigError
from slipkit.core.render import SceneRenderer
from slipkit.hand.control.touch import TouchCloser, TouchConfig
from slipkit.hand.experiments.episode import HoldTargets, Phase, command, run_episode, start_episode
from slipkit.hand.interface import GRASP_FINGERS, MOTOR_MAX_RAD, N_FINGERS, N_SENSORS
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS
from slipkit.hand.world import HandWorld, HandWorldConfig

__all__ = ["HandHoldEnv", "MAX_STEP_RAD", "GRIP_SCALE_N", "LOAD_SCALE_N"]

MAX_STEP_RAD = 0.02
GRIP_SCALE_N = 20.0
LOAD_SCALE_N = 50.0
_GRASP = list(GRASP_FINGERS)
_TOUCH_MAX_STEPS = 600
_SETTLE_STEPS = 25


class HandHoldEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        config: HandWorldConfig | None = None,
        roll_deg: float = 90.0,
        pull: bool = True,
        action_repeat: int = 5,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode = {render_mode!r}: one of None, 'rgb_array'")
        if not 1 <= int(action_repeat) <= 100:
            raise ConfigError(f"action_repeat = {action_repeat!r} must be in [1, 100]")
        self.world = HandWorld(config)
        self.movement = lift_hold_carry(float(roll_deg))
        self.pull = bool(pull)
        self.action_repeat = int(action_repeat)
        self.full_scale = float(self.world.config.sensors.full_scale_counts)
        n = N_FINGERS * N_SENSORS + 2 * N_FINGERS + 1
        self.observation_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        dt = self.world.control_dt_s * self.action_repeat
        self.n_steps = int(np.ceil((self.movement.duration_s + 0.2) / dt))
        self.render_mode = render_mode
        self._size = (int(width), int(height))
        self._renderer: SceneRenderer | None = None

    def _obs(self, obs) -> np.ndarray:
        parts = [
            np.asarray(obs.pressure, float).ravel() / self.full_scale,
            np.asarray(obs.motor_load_n, float) / LOAD_SCALE_N,
            np.asarray(obs.motor_position_rad, float) / MOTOR_MAX_RAD,
            [1.0 if obs.arm_moving else 0.0],
        ]
        return np.clip(np.concatenate(parts), -1.0, 1.0).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        objects = DEFAULT_HAND_OBJECTS
        obj = objects[int(self.np_random.integers(len(objects)))]
        world_seed = int(self.np_random.integers(2**31))
        obs, self.object = start_episode(
            self.world, obj, world_seed, object_seed=world_seed + 7919, mass_spread=0.2,
            depth_jitter_mm=3.0, movement=self.movement, pull=self.pull,
        )  # fmt: skip
        dt = self.world.control_dt_s
        touch = run_episode(
            self.world,
            obs,
            [
                Phase(TouchCloser(TouchConfig(), dt), _TOUCH_MAX_STEPS, needs_done=True),
                Phase(HoldTargets(), _SETTLE_STEPS),
            ],
        )
        self.targets = np.asarray(touch.command.motor_position_rad, float).copy()
        self.touched = bool(touch.completed)
        self._obs_last = self.world.step(command(self.targets, play_movement=True))
        self.steps = 0
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self._obs(self._obs_last), {"touched": self.touched, "object": self.object.name}

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        self.targets[_GRASP] = np.clip(self.targets[_GRASP] + a * MAX_STEP_RAD, 0.0, MOTOR_MAX_RAD)
        cmd = command(self.targets)
        for _ in range(self.action_repeat):
            self._obs_last = self.world.step(cmd)
            truth = self.world.ground_truth()
            if truth.dropped:
                break
        self.steps += 1
        grip = float(np.mean(truth.grip_force_n[_GRASP]))
        terminated = bool(truth.dropped) or self.steps >= self.n_steps
        if truth.dropped:
            reward = -2.0
        else:
            reward = -grip / GRIP_SCALE_N / self.n_steps + (1.0 if terminated else 0.0)
        info = {"grip_n": grip, "dropped": bool(truth.dropped), "slip_mm": truth.slip_mm}
        return self._obs(self._obs_last), float(reward), terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            w, h = self._size
            hand = np.asarray(self.world.data.xpos[1], float)
            self._renderer = SceneRenderer(
                self.world.model, w, h, lookat=hand, distance=0.5, azimuth=60.0, elevation=-20.0
            )
        return self._renderer.frame(self.world.data)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


if "slipkit/HandHold-v0" not in gym.registry:
    gym.register(id="slipkit/HandHold-v0", entry_point="slipkit.hand.env:HandHoldEnv")
