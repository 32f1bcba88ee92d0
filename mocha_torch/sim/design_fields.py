"""Which compiled-model fields a design changes, and their values for a batch of designs.

C MuJoCo compiling each design with MjSpec is the reference: the batched MuJoCo Warp model
holds, per world, exactly the arrays of that world's compiled design.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
from mujoco_warp._src import types as mjw_types
from mujoco_warp._src import warp_util

from envs.builder import compile_design, root_position, start_qpos
from envs.parametric import ParametricRobot

# Fields a design changes that MuJoCo Warp cannot batch, with why that is harmless.
UNBATCHABLE_OK = {"dof_length": "used by MuJoCo Warp only for sleeping, which these robots do not use"}


def _mjw_batchable() -> dict[str, bool]:
    """MuJoCo Warp Model array fields, and whether each has a per-world leading dimension."""
    return {
        f.name: getattr(f.type, "shape", ("",))[0] == "*"
        for f in dataclasses.fields(mjw_types.Model)
        if warp_util.is_array_spec(f.type)
    }


def probe_designs(robot: ParametricRobot) -> list[np.ndarray]:
    """Designs whose compiled models reveal every design-dependent field: corners and a random one."""
    rng = np.random.default_rng(0)
    n = robot.design_dim
    return [robot.original_design(), np.zeros(n), np.ones(n), rng.random(n)]


def differing_fields(models: list[mujoco.MjModel]) -> list[str]:
    """Names of MjModel array fields that are not identical across `models`."""
    first = models[0]
    names = []
    for name in dir(first):
        value = getattr(first, name)
        if name.startswith("_") or not isinstance(value, np.ndarray):
            continue
        if any(not np.array_equal(value, getattr(m, name)) for m in models[1:]):
            names.append(name)
    return names


@lru_cache(maxsize=None)
def design_fields(robot: ParametricRobot) -> tuple[str, ...]:
    """MuJoCo Warp fields that must be batched per world for `robot`'s designs.

    Raises if a design changes a field MuJoCo Warp uses but cannot batch.
    """
    models = [compile_design(robot, d) for d in probe_designs(robot)]
    batchable = _mjw_batchable()
    fields = []
    for name in differing_fields(models):
        if name not in batchable:
            continue  # compile-time data MuJoCo Warp does not read (bvh_aabb, dof_M0, ...)
        if batchable[name]:
            fields.append(name)
        elif name not in UNBATCHABLE_OK:
            raise RuntimeError(
                f"{robot.name}: designs change model field {name!r}, which MuJoCo Warp cannot "
                f"batch per world; the robot description must keep it fixed."
            )
    return tuple(fields)


@dataclass(frozen=True)
class DesignBatch:
    """Compiled values for `M` designs: what a world needs to become one of them."""

    fields: dict[str, np.ndarray]  # name -> [M, *per-world shape] (float64)
    start_qpos: np.ndarray  # [M, nq]
    start_root_xpos: np.ndarray  # [M, 3]: the torso's world position at the start


def compile_designs(robot: ParametricRobot, designs: np.ndarray) -> DesignBatch:
    """Compile each design with C MuJoCo and collect its batched fields and start state."""
    names = design_fields(robot)
    values = {name: [] for name in names}
    qpos, root_xpos = [], []
    for design in designs:
        model = compile_design(robot, design)
        for name in names:
            values[name].append(np.asarray(getattr(model, name), dtype=np.float64))
        qpos.append(start_qpos(robot, model))
        root_xpos.append(root_position(model, qpos[-1]))
    return DesignBatch(fields={name: np.stack(v) for name, v in values.items()}, start_qpos=np.stack(qpos),
                       start_root_xpos=np.stack(root_xpos))
