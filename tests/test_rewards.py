"""Objectives, starts and terminations of the batched env against C MuJoCo's own data.

Each world and its C MuJoCo twin (the design's exported MJCF) start from the same state and
take the same control step; the expected rewards and terminations are computed by hand from
the C data after that step (`qpos`, `qfrc_actuator`, `site_xpos`), with each robot's formulas
(`EXPECTED`: the authors' environments, docs/fidelity.md; the hopper's, docs/robots.md). The solver runs to convergence on both sides so that
what is left is float32 against float64.
"""

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np
import pytest
import torch

from envs import get_robot
from envs.builder import design_mjcf
from mocha_torch.env import MochaEnv, SimConfig
from tests.test_sim_exactness import converged

# fractions of the box, cut to each robot's design dimension
DESIGNS = np.array([[1 / 3] * 6, [0.0] * 6, [1.0] * 6, [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]], dtype=np.float32)
N = len(DESIGNS)


@dataclass(frozen=True)
class Expected:
    """One robot's formulas, from the authors' environments (docs/fidelity.md) or, for the
    hopper, docs/robots.md: what each objective adds to run and energy, and when it falls."""

    extra: Callable[[mujoco.MjData], list[float]]  # objectives after run and energy
    shared: Callable[[mujoco.MjData], float]  # added to every objective
    fell: Callable[[mujoco.MjData], bool]  # from the step's start-state site heights, or its qpos
    fallen_pose: Callable[[np.ndarray, np.random.Generator], None]  # edits qpos [N, nq] in place
    start_sites: tuple[str, ...]
    clearance: float


def _pitched(qpos, rng):  # pitched forward by a random angle
    qpos[:, 2] += rng.uniform(0.6, 1.6, N)


def _flat(qpos, rng, low=0.0, high=0.3, pitches=(np.pi / 2,)):  # lying at a random height and pitch
    qpos[:, 1], qpos[:, 2] = rng.uniform(low, high, N), rng.choice(pitches, N)


EXPECTED = {
    "cheetah": Expected(extra=lambda d: [10.0 * (d.qpos[1] + 0.2)], shared=lambda d: 1.0,
                        fell=lambda d: d.site("head_tip").xpos[2] < 0.1, fallen_pose=_pitched,
                        start_sites=("ffoot_tip", "bfoot_tip"), clearance=0.02),
    "walker": Expected(extra=lambda d: [], shared=lambda d: 1.0 + 0.5 * d.qpos[1],
                       fell=lambda d: d.site("head").xpos[2] < 0.1 or d.site("butt").xpos[2] < 0.1,
                       fallen_pose=_flat, start_sites=("rfoot", "lfoot"), clearance=0.1),
    # the torso at 0 to 0.4 m, on its side or pitched past 270 degrees (5 rad)
    "hopper": Expected(extra=lambda d: [], shared=lambda d: 1.0,
                       fell=lambda d: d.site("torso").xpos[2] < 0.2 or abs(d.qpos[2]) > np.deg2rad(270),
                       fallen_pose=lambda q, rng: _flat(q, rng, 0.0, 0.4, (np.pi / 2, 5.0)),
                       start_sites=("sole",), clearance=0.02),
}


def expected_rewards(name: str, before: np.ndarray, after: mujoco.MjData, dt: float) -> np.ndarray:
    """The objectives, each with its shared terms, from C MuJoCo's data."""
    run = (after.qpos[0] - before[0]) / dt
    energy = -3e-5 * np.sum(after.qfrc_actuator[3:] ** 2)
    e = EXPECTED[name]
    return np.array([run, energy, *e.extra(after)]) + e.shared(after)


def twins(name: str):
    robot = converged(get_robot(name))
    designs = DESIGNS[:, : robot.design_dim]
    env = MochaEnv(robot, N, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.as_tensor(designs))
    env.reset()
    models = [mujoco.MjModel.from_xml_string(design_mjcf(robot, d.astype(np.float64))) for d in designs]
    return robot, env, models


def states(env, models, rng, steps: int):
    """`steps` random states per world (the env's own trajectory under random actions, with a
    fallen pose mixed in), each followed by one control step of env and C MuJoCo from it."""
    for t in range(steps):
        qpos, qvel = env.qpos.double().numpy().copy(), env.qvel.double().numpy().copy()
        if t % 3 == 2:  # a pose near the fall threshold
            EXPECTED[env.robot.name].fallen_pose(qpos, rng)
            env.qpos.copy_(torch.as_tensor(qpos))
        actions = rng.uniform(-1, 1, (N, env.action_dim)).astype(np.float32)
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
            env.step(torch.as_tensor(rng.uniform(-1, 1, (N, env.action_dim)).astype(np.float32)))


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_rewards_and_terminations_follow_c_mujocos_data(name):
    robot, env, models = twins(name)
    rng = np.random.default_rng(0)
    falls = stands = 0
    for qpos, datas, rewards, terminated in states(env, models, rng, steps=12):
        for i, data in enumerate(datas):
            expected = expected_rewards(name, qpos[i], data, env.sim.control_dt)
            np.testing.assert_allclose(rewards[i], expected, rtol=2e-4, atol=2e-3, err_msg=f"{name} world {i}")
            fell = bool(EXPECTED[name].fell(data))
            assert terminated[i] == fell, f"{name} world {i}: terminated {terminated[i]}, C MuJoCo's data say {fell}"
            falls, stands = falls + fell, stands + (not fell)
    assert falls >= 3 and stands >= 3  # both outcomes were checked


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_design_starts_with_its_lowest_start_site_at_the_clearance(name):
    """The original and the corner designs: joints at 0, at rest, the lowest of the start sites
    (cheetah: foot tips at 0.02 m; walker: foot sites at 0.1 m; hopper: the sole at 0.02 m), and
    the same start every episode."""
    robot, env, models = twins(name)
    first = env.qpos.clone()
    env.step(torch.zeros(N, env.action_dim))
    env.reset()
    torch.testing.assert_close(env.qpos, first, rtol=0, atol=0)
    assert not env.qvel.any() and not env.qpos[:, 3:].any() and not env.qpos[:, [0, 2]].any()
    expected = EXPECTED[name]
    assert robot.start_sites == expected.start_sites
    for i, model in enumerate(models):
        data = mujoco.MjData(model)
        data.qpos[:] = env.qpos[i].double().numpy()
        mujoco.mj_kinematics(model, data)
        lowest = min(data.site(s).xpos[2] for s in expected.start_sites)
        assert lowest == pytest.approx(expected.clearance, abs=1e-6), f"{name} design {DESIGNS[i, :robot.design_dim]}"
