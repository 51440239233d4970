"""Gymnasium environments. ``import slipkit.envs`` registers them:

* ``slipkit/Pivot-v0``: stop a slipping bar at a target angle with the gripper command.
"""

import gymnasium

gymnasium.register(
    id="slipkit/Pivot-v0", entry_point="slipkit.envs.pivot_env:PivotEnv", max_episode_steps=300
)
