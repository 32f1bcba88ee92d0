"""Objectives, starts and terminations of the batched env against C MuJoCo's own data.

Each world and its C MuJoCo twin (the design's exported MJCF) start from the same state and
take the same control step; the expected rewards and terminations are computed by hand from
the C data after that step (`qpos`, `qfrc_actuator`, `site_xpos`), with the formulas of the
authors' environments (docs/fidelity.md). The solver runs to convergence on both sides so that
what is left is float32 against float64.
"""

import mujoco
import numpy as np
import pytest
import torch

from envs import get_robot
from envs.builder import design_mjcf
from mocha_torch.env import MochaEnv, SimConfig
from tests.test_sim_exactness import converged

DESIGNS = np.array([[1 / 3] * 6, [0.0] * 6, [1.0] * 6, [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]], dtype=np.float32)
N = len(DESIGNS)


def expected_rewards(name: str, before: mujoco.MjData, after: mujoco.MjData, dt: float) -> np.ndarray:
    """The authors' objectives, each with its shared terms, from C MuJoCo's data."""
    run = (after.qpos[0] - before[0]) / dt
    energy = -3e-5 * np.sum(after.qfrc_actuator[3:] ** 2)
    if name == "cheetah":
        return np.array([run, energy, 10.0 * (after.qpos[1] + 0.2)]) + 1.0
    return np.array([run, energy]) + 1.0 + 0.5 * after.qpos[1]


def expected_fall(name: str, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
    sites = ("head_tip",) if name == "cheetah" else ("head", "butt")
    return any(data.site(s).xpos[2] < 0.1 for s in sites)


def twins(name: str):
    robot = converged(get_robot(name))
    env = MochaEnv(robot, N, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.as_tensor(DESIGNS))
    env.reset()
    models = [mujoco.MjModel.from_xml_string(design_mjcf(robot, d.astype(np.float64))) for d in DESIGNS]
    return robot, env, models


def states(env, models, rng, steps: int):
    """`steps` random states per world (the env's own trajectory under random actions, with a
    fallen pose mixed in), each followed by one control step of env and C MuJoCo from it."""
    for t in range(steps):
        qpos, qvel = env.qpos.double().numpy().copy(), env.qvel.double().numpy().copy()
        if t % 3 == 2:  # a pose near the fall threshold
            if env.robot.name == "cheetah":  # pitched forward by a random angle
                qpos[:, 2] += rng.uniform(0.6, 1.6, N)
            else:  # lying flat at a random height
                qpos[:, 1], qpos[:, 2] = rng.uniform(0.0, 0.3, N), np.pi / 2
            env.qpos.copy_(torch.as_tensor(qpos))
        actions = rng.uniform(-1, 1, (N, 6)).astype(np.float32)
        datas = []
        for i, model in enumerate(models):
            data = mujoco.MjData(model)
            data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
            data.qacc_warmstart[:] = env.sim.qacc_warmstart[i].double().numpy()
            data.ctrl[:] = np.clip(actions[i], -1, 1)
            mujoco.mj_step(model, data)
            datas.append(data)
        obs, rewards, terminated, truncated, info = env.step(torch.as_tensor(actions))
        yield qpos, datas, rewards.double().numpy(), terminated.numpy()
        env.reset()  # every world back at its start, then a few steps of its own to vary the state
        for _ in range(t % 4):
            env.step(torch.as_tensor(rng.uniform(-1, 1, (N, 6)).astype(np.float32)))


@pytest.mark.parametrize("name", ["cheetah", "walker"])
def test_rewards_and_terminations_follow_c_mujocos_data(name):
    robot, env, models = twins(name)
    rng = np.random.default_rng(0)
    falls = stands = 0
    for qpos, datas, rewards, terminated in states(env, models, rng, steps=12):
        for i, data in enumerate(datas):
            expected = expected_rewards(name, qpos[i], data, env.sim.control_dt)
            np.testing.assert_allclose(rewards[i], expected, rtol=2e-4, atol=2e-3, err_msg=f"{name} world {i}")
            fell = expected_fall(name, models[i], data)
            assert terminated[i] == fell, f"{name} world {i}: terminated {terminated[i]}, C MuJoCo's sites say {fell}"
            falls, stands = falls + fell, stands + (not fell)
    assert falls >= 3 and stands >= 3  # both outcomes were checked


@pytest.mark.parametrize("name", ["cheetah", "walker"])
def test_every_design_starts_with_its_lowest_start_site_at_the_clearance(name):
    """The original and the corner designs: joints at 0, at rest, the lower of the start sites
    (foot tips; walker: foot sites) at 0.02 m (walker 0.1 m), and the same start every episode."""
    robot, env, models = twins(name)
    first = env.qpos.clone()
    env.step(torch.zeros(N, 6))
    env.reset()
    torch.testing.assert_close(env.qpos, first, rtol=0, atol=0)
    assert not env.qvel.any() and not env.qpos[:, 3:].any() and not env.qpos[:, [0, 2]].any()
    clearance = {"cheetah": 0.02, "walker": 0.1}[name]
    for i, model in enumerate(models):
        data = mujoco.MjData(model)
        data.qpos[:] = env.qpos[i].double().numpy()
        mujoco.mj_kinematics(model, data)
        lowest = min(data.site(s).xpos[2] for s in robot.start_sites)
        assert lowest == pytest.approx(clearance, abs=1e-6), f"{name} design {DESIGNS[i]}"
