"""The ids `gymnasium.make` and `gymnasium.make_vec` find once mocha_torch is imported."""

from __future__ import annotations

import gymnasium

IDS = {"cheetah": "mocha/Cheetah-v0", "walker": "mocha/Walker-v0", "hopper": "mocha/Hopper-v0", "ant": "mocha/Ant-v0"}
"""Each built-in robot's id; `design=` (and for `make_vec` `designs=`) chooses the robot's design."""


def register() -> None:
    """Register every id of `IDS` not registered yet. No `max_episode_steps`: the environments end
    their episodes themselves, truncated at the robot's episode length (500 control steps)."""
    for robot, env_id in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="mocha_torch.gym.env:MochaGymEnv",
                               vector_entry_point="mocha_torch.gym.vector:MochaVectorEnv", kwargs={"robot": robot})
