"""A rollout of `H(w, d)` recorded where the run is: all a video needs, small enough to move."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch

from envs import get_robot
from envs.builder import design_mjcf
from mocha_torch.env import MochaEnv
from mocha_torch.files import writing
from mocha_torch.policy import TrainedPolicy


@dataclass
class Trajectory:
    """One rollout of the deterministic policy `H(w, d)`: all a video needs, saved as `.npz`."""

    robot: str
    design: np.ndarray  # [design_dim]
    tradeoff: np.ndarray  # [n_obj], the conditioning trade-off
    qpos: np.ndarray  # [T + 1, nq]: the start state, then the state each control step reached
    qvel: np.ndarray  # [T + 1, nv]
    rewards: np.ndarray  # [T, n_obj]
    returns: np.ndarray  # [n_obj]: undiscounted, alive terms included, as `evaluate` reports
    dt: float  # seconds per control step
    mjcf: str  # the design's model, with its start keyframe

    def save(self, path: str | Path) -> None:
        with writing(path), open(path, "wb") as f:  # through a file: np.savez would append ".npz" to another suffix
            np.savez(f, **asdict(self))

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        try:
            saved = np.load(path)
        except ValueError:  # neither .npz nor .npy (numpy would unpickle it: refused)
            saved = None
        missing = [f.name for f in fields(cls) if not isinstance(saved, np.lib.npyio.NpzFile) or f.name not in saved]
        if missing:
            raise ValueError(f"{path} is not a trajectory of mocha-torch render (it lacks {', '.join(missing)}); "
                             f"save one with --save-trajectory FILE")
        with saved:
            values = {f.name: saved[f.name] for f in fields(cls)}
        get_robot(str(values["robot"]))  # an unknown robot is an error that lists the known ones
        return cls(**(values | {"robot": str(values["robot"]), "mjcf": str(values["mjcf"]), "dt": float(values["dt"])}))


class RecordingEnv(MochaEnv):
    """`MochaEnv` that keeps the state each step reached: `step` restarts a finished episode
    before it returns, and a video should end on the pose that finished it."""

    def _reset_worlds(self, mask: torch.Tensor, u: torch.Tensor | None = None) -> None:
        self.reached = self.sim.qpos.clone(), self.sim.qvel.clone()
        super()._reset_worlds(mask, u)


@torch.no_grad()
def rollout_trajectory(run: TrainedPolicy, tradeoff, design, steps: int | None = None, seed: int = 0) -> Trajectory:
    """One episode of `H(w, d)` in a 1-world env on the run's device, until it terminates, reaches
    the time limit or `steps`; `seed` draws the reset noise as `evaluate --trials 1 --seed` does."""
    if steps is not None and steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps}")
    robot = run.robot
    policy = run.policy(tradeoff, design)  # refuses a trade-off off the simplex, a design outside [0, 1]
    env = RecordingEnv(robot, 1, run.policy.device, seed)
    env.set_designs(torch.as_tensor(design, dtype=torch.float32).reshape(1, -1))
    obs = env.reset()
    qpos, qvel, rewards = [env.qpos[0].clone()], [env.qvel[0].clone()], []
    for _ in range(min(steps or robot.episode_length, robot.episode_length)):
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        qpos.append(env.reached[0][0])
        qvel.append(env.reached[1][0])
        rewards.append(reward[0])
        if bool(terminated[0] | truncated[0]):
            break
    env.check_overflow()
    rewards = torch.stack(rewards).cpu().double().numpy()
    design = np.asarray(design, dtype=np.float64)
    return Trajectory(robot.name, design, np.asarray(tradeoff, dtype=np.float64), torch.stack(qpos).cpu().numpy(),
                      torch.stack(qvel).cpu().numpy(), rewards, rewards.sum(0), env.sim.control_dt,
                      design_mjcf(robot, design))
