"""The Gymnasium environments: checker, seeds, episode caps, rendering, and a reward under
which dropping is the worst outcome and stopping within +-5 deg the best."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import slipkit.hand.env  # noqa: F401  (registers slipkit/HandHold-v0)
from slipkit.core.config import ConfigError
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.env import MAX_STEPS, PivotEnv
from slipkit.pivot.experiments.episode import touch_opening


def test_both_environments_pass_the_checker():
    for kwargs in ({}, {"normalize": True}):
        env = gymnasium.make("slipkit/Pivot-v0", **kwargs)
        check_env(env.unwrapped, skip_render_check=True)
    assert gymnasium.make("slipkit/Pivot-v0").spec.max_episode_steps == MAX_STEPS == 2000
    check_env(gymnasium.make("slipkit/HandHold-v0").unwrapped, skip_render_check=True)


class _TruthClose(ReactiveClose):
    """The reactive protocol closing ``lead`` deg before the TRUE angle reaches the target
    (a test oracle, to show what stopping in the band earns)."""

    lead, truth = 0.0, 0.0

    def should_close(self, obs, t_since_open: float) -> bool:
        return self.truth >= self.target_deg - self.lead


def _episode(policy: str, lead: float = 0.0, seed: int = 0, target: float = 90.0, steps=600):
    env = gymnasium.make("slipkit/Pivot-v0", max_episode_steps=steps)
    _, info = env.reset(seed=seed, options={"target_deg": target})
    u = env.unwrapped
    ctrl = _TruthClose() if policy == "oracle" else ReactiveClose()
    ctrl.lead = lead
    ctrl.reset(
        target, initial_deg=10.0, open_position=touch_opening(u.observation, u.world.config, 2.1)
    )
    g = float(u.world.closing_for_force(u.world.config.hold_force_n))  # the firm hold
    total, n = 0.0, 0
    while True:
        if policy == "drop":
            g = 0.0
        elif policy != "hold":
            ctrl.truth = info["angle_deg"]
            action = ctrl.step(u.observation)
            g = g if action.command is None else float(action.command)
        _, r, term, trunc, info = env.step(np.array([g], np.float32))
        total, n = total + r, n + 1
        if term or trunc:
            return total, n, info


def test_dropping_is_worst_holding_next_a_controller_better_and_the_band_best():
    drop, _, drop_info = _episode("drop")
    hold, hold_steps, hold_info = _episode("hold")
    reactive, _, reactive_info = _episode("reactive")
    assert drop_info["dropped"] and not hold_info["dropped"] and not reactive_info["dropped"]
    assert hold_steps == 600 and abs(hold_info["angle_deg"] - 10.0) < 2.0  # truncated at T
    assert abs(reactive_info["angle_deg"] - 90.0) > 5.0  # overshoots (no look-ahead)
    best = None
    for lead in np.arange(5.0, 45.0, 5.0):
        ret, _, info = _episode("oracle", lead)
        if info["success"]:
            best = ret
            break
    assert best is not None, "closing early enough on the true angle stops the bar in the band"
    assert drop < -2.0 < -1.0 < hold < reactive < 0.0 < 0.9 < best


def test_max_episode_steps_is_honoured_and_normalised_actions_map_onto_0_255():
    made = gymnasium.make("slipkit/Pivot-v0", max_episode_steps=37)
    hold = float(made.unwrapped.world.closing_for_force(25.0))
    for env in (
        made,
        gymnasium.make("slipkit/Pivot-v0", max_episode_steps=2500),
        PivotEnv(max_steps=37),
    ):
        env.reset(seed=1, options={"target_deg": 120.0})
        cap = 2500 if env.spec and env.spec.max_episode_steps == 2500 else 37
        total = 0.0
        for k in range(1, cap + 1):
            _, r, term, trunc, _ = env.step(np.array([hold], np.float32))
            assert not term and trunc == (k == cap)
            total += r
        assert -1.0 <= total < 0.0  # held at 10 deg for a target of 120: costs, never below -1
    norm = PivotEnv(normalize=True)
    assert norm._closing(np.array([-1.0])) == 0 and norm._closing(np.array([1.0])) == 255
    assert norm._closing(np.array([0.0])) == 128
    obs, _ = norm.reset(seed=0)
    assert norm.observation_space.contains(obs)


def test_same_seed_same_episode_for_both_environments():
    def pivot(seed):
        env = gymnasium.make("slipkit/Pivot-v0", normalize=True, max_episode_steps=120)
        obs, _ = env.reset(seed=seed)
        rows = []
        for k in range(120):
            obs, r, term, trunc, info = env.step(np.array([0.6 if k < 60 else 1.0], np.float32))
            rows.append((r, info["angle_deg"], *obs["paper_inputs"]))
            if term or trunc:
                break
        return np.array(rows)

    def hand(seed):
        env = gymnasium.make("slipkit/HandHold-v0")
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for _ in range(40):
            obs, r, *_ = env.step(np.array([0.5], np.float32))
            rows.append(np.append(obs, r))
        return np.concatenate(rows)

    assert np.array_equal(pivot(3), pivot(3)) and not np.array_equal(pivot(3), pivot(4))
    assert np.array_equal(hand(2), hand(2)) and not np.array_equal(hand(2), hand(5))


def test_hand_hold_rewards_a_held_object_over_a_dropped_one():
    def run(action):
        env = gymnasium.make("slipkit/HandHold-v0")
        env.reset(seed=1)
        total = 0.0
        while True:
            _, r, term, trunc, info = env.step(np.array([action], np.float32))
            total += r
            if term or trunc:
                return total, info

    loose, loose_info = run(-1.0)  # opens: the lift leaves the object behind
    firm, firm_info = run(1.0)  # tightens to the limit: held, at a high grip
    assert loose_info["dropped"] and not firm_info["dropped"]
    assert loose < -2.0 < 0.0 < firm < 1.0


def test_rgb_array_renders_the_scene_and_human_needs_a_display(monkeypatch):
    env = gymnasium.make("slipkit/Pivot-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert (frame.reshape(-1, 3).max(axis=1) > 40).mean() > 0.01  # the gripper and bar show
    env.close()
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ConfigError, match="needs a display"):
        PivotEnv(render_mode="human")
