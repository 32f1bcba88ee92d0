"""mocha-torch's worlds in Gymnasium's API (docs/gym.md): one fixed design (`make`, a `gymnasium.Env`
with MO-Gymnasium's vector reward) or many designs stepped at once (`make_vec`, a
`gymnasium.vector.VectorEnv` whose tensors stay on their device). `import mocha_torch` registers
`mocha/Cheetah-v0`, `mocha/Walker-v0`, `mocha/Hopper-v0` and `mocha/Ant-v0` with gymnasium where it is installed."""

from __future__ import annotations


def make(robot: str = "cheetah", design=None, max_episode_steps: int | None = None, **kwargs):
    """A `gymnasium.Env` of one world of `robot` with `design` (default: the original robot), in
    Gymnasium's `TimeLimit` at `max_episode_steps` (default: the robot's episode length), as
    `gymnasium.make` wraps a registered id; `kwargs`: `MochaGymEnv`'s (render_mode="rgb_array",
    device, width, height)."""
    from mocha_torch.gym.env import MochaGymEnv  # first: it names the extra where gymnasium is missing
    from gymnasium.wrappers import TimeLimit

    env = MochaGymEnv(robot, design, **kwargs)
    return TimeLimit(env, max_episode_steps or env.metadata["episode_length"])


def make_vec(robot: str = "cheetah", designs=None, **kwargs):
    """A `gymnasium.vector.VectorEnv` of `robot`, world `n` with `designs[n]` (`[N, design_dim]`);
    `kwargs`: `MochaVectorEnv`'s (num_envs, design, device, max_episode_steps, to_numpy, sim,
    render_mode="rgb_array", render_world, width, height)."""
    from mocha_torch.gym.vector import MochaVectorEnv

    return MochaVectorEnv(robot, designs=designs, **kwargs)


__all__ = ["make", "make_vec"]
