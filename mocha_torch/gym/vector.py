"""Many designs at once as a `gymnasium.vector.VectorEnv`: the batched worlds, tensors on their device."""

from __future__ import annotations

import dataclasses

from mocha_torch.extras import require

require("gym", "mocha_torch.gym")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402
from gymnasium.vector.utils import batch_space  # noqa: E402

from envs import get_robot  # noqa: E402
from envs.builder import check_design  # noqa: E402
from mocha_torch.checks import as_float_tensor, check_count  # noqa: E402
from mocha_torch.env import MochaEnv, SimConfig  # noqa: E402
from mocha_torch.gym.env import RENDER_MODES, WorldRenderer, check_render_mode, env_metadata, world_spaces  # noqa: E402


def world_designs(robot, num_envs: int | None, designs, design) -> np.ndarray:
    """`[N, design_dim]`: `designs` as given, or `design` (default the original) in each of `num_envs` worlds."""
    if designs is not None:
        if design is not None:
            raise ValueError("give designs= (one per world) or design= (the same in every world), not both")
        d = as_float_tensor(designs, "designs", "cpu").double().numpy()
        if d.ndim != 2 or (num_envs is not None and len(d) != num_envs):
            raise ValueError(f"designs must have shape [num_envs, {robot.design_dim}] (one design per world); "
                             f"got {d.shape}{'' if num_envs is None else f' for num_envs={num_envs}'}")
        return np.stack([check_design(robot, row) for row in d])
    if num_envs is None:
        raise ValueError("give num_envs (with design=, or the original robot in every world) or designs=")
    check_count("num_envs", num_envs)
    return np.tile(check_design(robot, robot.original_design() if design is None else design), (num_envs, 1))


class MochaVectorEnv(VectorEnv):
    """`num_envs` worlds of `robot` stepped at once, world `n` with `designs[n]` (or `design` in all).

    Follows `gymnasium.vector.VectorEnv`: `reset(seed=)` -> `(obs [N, obs_dim], {})`, `step(actions
    [N, A])` -> `(obs, rewards [N, n_obj], terminated [N], truncated [N], info)`. Autoreset mode
    `AutoresetMode.SAME_STEP`: a world that ends restarts within that step; the returned obs is the
    new episode's first, `info["final_obs"]` holds the last one where `info["_final_obs"]` is True.
    Tensors stay on `device` (`to_numpy=True`: NumPy arrays). `reward_space` is one world's, as in
    MO-Gymnasium's vector envs. All worlds share one generator for the start's joint noise.
    `render_mode="rgb_array"`: `render()` draws world `render_world` (default 0) as it is now (after
    a same-step restart: the new episode's start), `[height, width, 3]` uint8, as `MochaGymEnv` draws
    a world of that design.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, robot: str = "cheetah", num_envs: int | None = None, designs=None, design=None,
                 device="cpu", max_episode_steps: int | None = None, to_numpy: bool = False,
                 sim: SimConfig | None = None, render_mode: str | None = None, render_world: int = 0,
                 width: int = 640, height: int = 480):
        robot = get_robot(robot)
        if max_episode_steps is not None:  # gymnasium.make_vec passes the spec's limit
            check_count("max_episode_steps", max_episode_steps)
            robot = dataclasses.replace(robot, episode_length=max_episode_steps)
        check_render_mode(render_mode)
        designs = world_designs(robot, num_envs, designs, design)
        if not 0 <= render_world < len(designs):
            raise ValueError(f"render_world {render_world} is not a world of these {len(designs)}: "
                             f"choose 0 to {len(designs) - 1}")
        self.num_envs, self.to_numpy = len(designs), to_numpy
        self._env = MochaEnv(robot, self.num_envs, device, sim=sim)
        self._env.set_designs(torch.as_tensor(designs, dtype=torch.float32))
        self.device = self._env.device
        self.single_observation_space, self.single_action_space, self.reward_space = world_spaces(self._env)
        self.single_reward_space = self.reward_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = env_metadata(self._env, RENDER_MODES) | self.metadata
        self.render_mode, self.render_world = render_mode, render_world
        self._renderer = WorldRenderer(robot, width, height)
        self._seeded = self._started = False

    @property
    def designs(self) -> torch.Tensor:
        """`[N, design_dim]`: each world's design."""
        return self._env.designs

    def set_designs(self, designs) -> None:
        """Give world `n` the design `designs[n]`; call `reset` next."""
        self._env.set_designs(designs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
            raise TypeError(f"seed must be one int (every world draws from one generator); got {seed!r}")
        super().reset(seed=seed)
        if seed is not None or not self._seeded:  # Gymnasium's rule: a seed restarts the randomness, a first
            self._env.generators[0].manual_seed(int(self.np_random.integers(2**63)))  # reset without one draws it
            self._seeded = True
        self._started = True
        return self._out(self._env.reset()), {}

    def step(self, actions):
        actions = as_float_tensor(actions, "actions", self.device)
        obs, rewards, terminated, truncated, info = self._env.step(actions)
        info = {"final_obs": info["final_obs"], "_final_obs": terminated | truncated, "diverged": info["diverged"]}
        return (self._out(obs), self._out(rewards), self._out(terminated), self._out(truncated),
                {k: self._out(v) for k, v in info.items()})

    def render(self):
        if self.render_mode is None:
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        n = self.render_world
        return self._renderer.draw(self.designs[n].cpu().double().numpy(), self._env.qpos[n], self._env.qvel[n])

    def close_extras(self, **kwargs) -> None:
        self._renderer.close()

    def _out(self, tensor: torch.Tensor):
        return tensor.cpu().numpy() if self.to_numpy else tensor
