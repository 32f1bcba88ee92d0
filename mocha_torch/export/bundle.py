"""A bundle: the files that carry one designed robot and its controller out of mocha-torch."""

from __future__ import annotations

import importlib.metadata
import json
import os
from pathlib import Path

import mujoco
import numpy as np
import torch

from envs.builder import check_design, design_mjcf
from envs.parametric import ParametricRobot
from mocha_torch.columns import design_columns
from mocha_torch.export.policy import (ACTION_OUTPUT, OBS_INPUT, DeployedPolicy, onnx_actions, onnx_bytes,
                                       probe_observations)
from mocha_torch.evaluation import pair_returns
from mocha_torch.files import write_bytes
from mocha_torch.policy import TrainedPolicy
from mocha_torch.system import versions

FILES = ("robot.xml", "policy.onnx", "bundle.json")
ONNX_TOLERANCE = 1e-4
"""Largest difference allowed between policy.onnx's actions under ONNX Runtime and mocha-torch's:
float32 rounding is a few 1e-6 (docs/export.md); a wrong graph is off by far more."""
SIZES = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}
"""(qpos, qvel) entries of a joint of this type; slides and hinges have one of each."""


def check_folder(folder: str | Path) -> Path:
    """The bundle's folder, refused where it is a file or already holds a bundle's file."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"-o {folder} is a file; name a folder for the bundle (it is created)")
    held = [name for name in FILES if (folder / name).exists()]
    if held:
        raise ValueError(f"{folder} already holds a bundle ({', '.join(held)}); choose another -o folder "
                         f"or move those files away (nothing was overwritten)")
    return folder


def observation_layout(robot: ParametricRobot, model: mujoco.MjModel) -> list[str]:
    """What each observation entry is: `qpos[i] joint` for the observed i (the planar robots' from 1,
    the ant's from 2), then `qvel[i] joint` (clipped where the robot clips them)."""
    qpos, qvel = [], []
    for j in range(model.njnt):
        name = model.joint(j).name
        for names, size in zip((qpos, qvel), SIZES.get(int(model.jnt_type[j]), (1, 1))):
            names += [name if size == 1 else f"{name}[{k}]" for k in range(size)]
    clip = "" if robot.qvel_obs_clip is None else f", clipped to +-{robot.qvel_obs_clip:g}"
    return ([f"qpos[{i}] {n}" for i, n in enumerate(qpos)][robot.root.unobserved:]
            + [f"qvel[{i}] {n}{clip}" for i, n in enumerate(qvel)])


def export_bundle(run: TrainedPolicy, tradeoff, design, folder: str | Path, trials: int = 16, seed: int = 0,
                  steps: int | None = None, source: dict | None = None) -> dict:
    """Write robot.xml, policy.onnx and bundle.json of `H(w~, d)` into `folder`; return bundle.json's
    content. Nothing is written unless ONNX Runtime's actions match mocha-torch's (`ONNX_TOLERANCE`)."""
    import onnx
    import onnxruntime

    folder = check_folder(folder)
    robot = run.robot
    policy = DeployedPolicy(run, tradeoff, design)  # refuses a trade-off off the simplex, a design outside [0, 1]
    design = check_design(robot, design)
    tradeoff = np.asarray(tradeoff, dtype=np.float64)
    model_bytes = onnx_bytes(policy, run.policy.actor.obs_dim)
    probe = probe_observations(run)
    with torch.no_grad():
        expected = policy(torch.as_tensor(probe)).numpy()
    difference = float(np.abs(onnx_actions(model_bytes, probe) - expected).max())
    if not difference <= ONNX_TOLERANCE:
        raise RuntimeError(f"policy.onnx's actions differ from mocha-torch's by {difference:.2e} (more than "
                           f"{ONNX_TOLERANCE:g}) under onnxruntime {onnxruntime.__version__}; nothing was written")
    mean, sem = pair_returns(run, tradeoff, design, trials, seed, steps)
    mjcf = design_mjcf(robot, design)
    model = mujoco.MjModel.from_xml_string(mjcf)
    names = robot.objective_names
    bundle = {
        "robot": robot.name, "arch": run.policy.arch, "objectives": list(names),
        "tradeoff": dict(zip(names, tradeoff.tolist())), "design": design_columns(robot, design),
        "observation": {"input": OBS_INPUT, "size": int(probe.shape[1]), "dtype": "float32",
                        "layout": observation_layout(robot, model)},
        "action": {"output": ACTION_OUTPUT, "size": policy.action_dim, "range": [-1.0, 1.0],
                   "actuators": [model.actuator(i).name for i in range(model.nu)]},
        "control_dt": float(model.opt.timestep) * robot.control_substeps,
        "control_substeps": robot.control_substeps, "episode_length": robot.episode_length,
        "returns": {"mean": dict(zip(names, mean.tolist())), "standard_error": dict(zip(names, sem.tolist())),
                    "trials": trials, "seed": seed, "steps": steps or robot.episode_length},
        "policy": {"parameters": sum(p.numel() for p in policy.net.parameters()),
                   "onnx_check": {"observations": len(probe), "max_abs_difference": difference}},
        "source": {"run": str(run.dir.path), "iteration": run.iteration, "env_steps": run.env_steps, **(source or {})},
        "versions": {"mocha_torch": importlib.metadata.version("mocha-torch"), **versions(),
                     "onnx": onnx.__version__, "onnxruntime": onnxruntime.__version__,
                     "onnx_opset": onnx.load_from_string(model_bytes).opset_import[0].version},
    }
    contents = {"robot.xml": mjcf.encode(), "policy.onnx": model_bytes,
                "bundle.json": (json.dumps(bundle, indent=2) + "\n").encode()}
    folder.mkdir(parents=True, exist_ok=True)
    partial = {name: folder / f".{name}.partial" for name in contents}
    try:  # whole files or none: each is renamed into place once all are written
        for name, data in contents.items():
            write_bytes(partial[name], data)
    except BaseException:
        for path in partial.values():
            path.unlink(missing_ok=True)
        raise
    for name, path in partial.items():
        os.replace(path, folder / name)
    return bundle
