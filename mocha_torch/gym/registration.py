"""The ids `gymnasium.make` and `gymnasium.make_vec` find once mocha_torch is imported."""

from __future__ import annotations

import gymnasium

IDS = {"cheetah": "mocha/Cheetah-v0", "walker": "mocha/Walker-v0", "hopper": "mocha/Hopper-v0", "ant": "mocha/Ant-v0"}
"""Each built-in robot's id; `design=` (and for `make_vec` `designs=`) chooses the robot's design."""
EPISODE_STEPS = 500
"""The built-in robots' episode length (`ParametricRobot.episode_length`, tests/test_gym.py checks),
written here so that `import mocha_torch` need not build the robots."""


def register() -> None:
    """Register every id of `IDS` not registered yet, with `max_episode_steps` the robot's episode
    length, as MO-Gymnasium registers its MuJoCo ids: `gymnasium.make` wraps the env in `TimeLimit`,
    which alone truncates its episodes, and `gymnasium.make_vec` hands the length to `MochaVectorEnv`."""
    for robot, env_id in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="mocha_torch.gym.env:MochaGymEnv",
                               vector_entry_point="mocha_torch.gym.vector:MochaVectorEnv",
                               max_episode_steps=EPISODE_STEPS, kwargs={"robot": robot})
