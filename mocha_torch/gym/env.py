"""One world of one fixed design as a `gymnasium.Env`, with MO-Gymnasium's vector reward."""

from __future__ import annotations

from mocha_torch.extras import require

require("gym", "mocha_torch.gym")

import dataclasses  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402

from envs import get_robot  # noqa: E402
from envs.builder import check_design, design_mjcf  # noqa: E402
from mocha_torch.env import MochaEnv, SimConfig  # noqa: E402
from mocha_torch.render.trajectory import RecordingEnv  # noqa: E402

RENDER_MODES = ["rgb_array"]
UNLIMITED = 2**62
"""The episode length of the world inside `MochaGymEnv`: Gymnasium's `TimeLimit` ends its episodes."""


def world_spaces(env: MochaEnv) -> tuple[spaces.Box, spaces.Box, spaces.Box]:
    """One world's observation space (the observed `qpos` unbounded, `qvel` clipped where the robot
    clips them), action space (`[-1, 1]` per motor) and reward space (one unbounded entry per objective)."""
    clip = env.robot.qvel_obs_clip or np.inf
    high = np.concatenate([np.full(env.obs_dim - env.sim.nv, np.inf), np.full(env.sim.nv, clip)]).astype(np.float32)
    return (spaces.Box(-high, high, dtype=np.float32), spaces.Box(-1.0, 1.0, (env.action_dim,), np.float32),
            spaces.Box(-np.inf, np.inf, (env.n_obj,), np.float32))


def check_render_mode(render_mode: str | None) -> None:
    if render_mode not in (None, *RENDER_MODES):
        raise ValueError(f"render_mode {render_mode!r} is not supported; use None or 'rgb_array'")


class WorldRenderer:
    """Pictures `[height, width, 3]` (uint8) of one world's state through `render.frames.StateRenderer`
    (the camera `mocha-torch render` uses), built for the world's design on first use and again
    where the design changed."""

    def __init__(self, robot, width: int, height: int):
        self.robot, self.width, self.height = robot, width, height
        self._design = self._scene = None

    def draw(self, design: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> np.ndarray:
        if self._design is None or not np.array_equal(design, self._design):
            from mocha_torch.render.frames import StateRenderer

            self.close()
            self._scene = StateRenderer(design_mjcf(self.robot, design), self.robot.name, self.width, self.height)
            self._design = np.array(design)
        return self._scene.draw(qpos.cpu().double().numpy(), qvel.cpu().double().numpy())

    def close(self) -> None:
        if self._scene is not None:
            self._scene.close()
            self._design = self._scene = None


def env_metadata(env: MochaEnv, render_modes: list[str]) -> dict:
    """Gymnasium's metadata with the objective names (MO-Gymnasium has no field of its own for them)."""
    return {"render_modes": render_modes, "render_fps": round(1 / env.sim.control_dt), "robot": env.robot.name,
            "objectives": list(env.objective_names), "episode_length": env.robot.episode_length}


class MochaGymEnv(gymnasium.Env):
    """One world of `robot` (a built-in name or `path/to/robot.py:NAME`) with one fixed `design` in
    [0, 1]^design_dim (default: the original robot). Observations and actions are float32 NumPy
    arrays; `step`'s reward is the vector `[n_obj]` of the robot's objectives (`reward_space`,
    names in `metadata["objectives"]`). An episode ends terminated (a fall); the env itself never
    truncates: `gymnasium.make` (and `mocha_torch.gym.make`) wrap it in `TimeLimit` at the robot's
    episode length (`metadata["episode_length"]`), one truncation that `max_episode_steps` changes.
    The start's joint noise is drawn from Gymnasium's `np_random`.
    `render_mode="rgb_array"`: `render()` draws the last state, `[height, width, 3]` uint8."""

    metadata = {"render_modes": RENDER_MODES}  # gymnasium.make reads the class's; each env adds its own entries

    def __init__(self, robot: str = "cheetah", design=None, render_mode: str | None = None, device="cpu",
                 width: int = 640, height: int = 480):
        robot = get_robot(robot)
        check_render_mode(render_mode)
        self.design = check_design(robot, robot.original_design() if design is None else design)
        world = dataclasses.replace(robot, episode_length=UNLIMITED)
        self._env = RecordingEnv(world, 1, device, sim=SimConfig(check_inputs=False))  # step checks the action
        self._env.set_designs(torch.as_tensor(self.design[None], dtype=torch.float32))
        self.observation_space, self.action_space, self.reward_space = world_spaces(self._env)
        self.metadata = env_metadata(self._env, RENDER_MODES) | {"design": self.design.tolist(),
                                                                 "episode_length": robot.episode_length}
        self.render_mode, self.width, self.height = render_mode, width, height
        self._no_noise = torch.zeros(self._env.reset_noise_shape, device=self._env.device)  # a step's own resets
        self._state = None
        self._renderer = WorldRenderer(robot, width, height)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        noise = torch.as_tensor(self.np_random.random(self._env.reset_noise_shape), dtype=torch.float32,
                                device=self._env.device)
        obs = self._env.reset(noise)
        self._state = self._env.qpos[0].clone(), self._env.qvel[0].clone()
        return obs[0].cpu().numpy(), {}

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape or not np.all(np.isfinite(action)):
            got = f"shape {action.shape}" if action.shape != self.action_space.shape else "NaN or inf"
            raise ValueError(f"action must be {self.action_space.shape[0]} finite numbers (one per motor, in "
                             f"[-1, 1]); got {got}")
        obs, rewards, terminated, truncated, info = self._env.step(
            torch.as_tensor(action[None], device=self._env.device), self._no_noise)
        self._state = self._env.reached[0][0], self._env.reached[1][0]
        obs = info["final_obs"] if terminated[0] else obs  # the world restarted already: the state that ended it
        return (obs[0].cpu().numpy(), rewards[0].cpu().numpy(), bool(terminated[0]), False,
                {"diverged": bool(info["diverged"][0])})

    def render(self):
        if self.render_mode is None:
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        return self._renderer.draw(self.design, *self._state)

    def close(self):
        self._renderer.close()
