"""mocha-torch: multi-objective robot co-design with hypernetworks on batched MuJoCo Warp."""

from __future__ import annotations

import numpy as np

__version__ = "0.1.0"


def make_env(robot: str, num_worlds: int, device="cpu", seed: int = 0, sim=None):
    """Batched torch environment of `robot` (a built-in name or `path/to/robot.py:NAME`), one design per world."""
    from mocha_torch.env import make_env as _make_env

    return _make_env(robot, num_worlds, device, seed, sim)


def design_mjcf(robot: str, design) -> str:
    """MJCF text of one design of `robot` (`design` in [0, 1]^design_dim); compiles in C MuJoCo."""
    from envs import get_robot
    from envs.builder import design_mjcf as _design_mjcf

    return _design_mjcf(get_robot(robot), np.asarray(design, dtype=np.float64))


def load_run(path, device=None):
    """A trained run (networks, observation normaliser, config) from its directory or checkpoint."""
    from mocha_torch.runner.run import load_run as _load_run

    return _load_run(path, device)


def __getattr__(name: str):
    """`mocha_torch.gym` and `mocha_torch.export` on first use: each needs its extra (mocha_torch.extras)."""
    if name in ("gym", "export"):
        import importlib

        return importlib.import_module(f"mocha_torch.{name}")
    raise AttributeError(f"module 'mocha_torch' has no attribute {name!r}")


def _register_gym_ids() -> None:
    """Where gymnasium is installed, make `gymnasium.make("mocha/Cheetah-v0", design=d)` and the other ids
    work (mocha_torch.gym.registration); without it mocha_torch imports all the same."""
    from mocha_torch.extras import installed

    if installed("gymnasium"):
        from mocha_torch.gym.registration import register

        register()


_register_gym_ids()

__all__ = ["design_mjcf", "load_run", "make_env"]
