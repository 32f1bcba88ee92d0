"""Objectives, starts and terminations of the batched env against C MuJoCo's own data.

Each world and its C MuJoCo twin (the design's exported MJCF) start from the same state and
take the same control step; the expected rewards and terminations are computed by hand from
the C data after that step (`qpos`, `qfrc_actuator`, `site_xpos`; the ant's torso `xpos` and
controls), with each robot's formulas (`EXPECTED`: the authors' environments, docs/fidelity.md;
the hopper's and the ant's, docs/robots.md). The solver runs to convergence on both sides so that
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

# fractions of the box, cut to each robot's design dimension (the ant's 8)
DESIGNS = np.array([[1 / 3] * 8, [0.0] * 8, [1.0] * 8, [0.2, 0.9, 0.4, 0.6, 0.1, 0.8, 0.7, 0.3]], dtype=np.float32)
N = len(DESIGNS)


@dataclass(frozen=True)
class Step:
    """One world's control step in C MuJoCo: the state before, and the data after."""

    qpos: np.ndarray  # [nq] before the step
    root_xpos: np.ndarray  # [3] the torso's position as the physics last computed it before the step
    data: mujoco.MjData  # after the step
    model: mujoco.MjModel
    dt: float


def planar_objectives(extra: Callable[[mujoco.MjData], list[float]]) -> Callable[[Step], list[float]]:
    """MOCHA's run `dx/dt` of the root slide and energy `-3e-5 sum(qfrc_actuator[3:]^2)`, then `extra`."""
    def objectives(step: Step) -> list[float]:
        run = (step.data.qpos[0] - step.qpos[0]) / step.dt
        energy = -3e-5 * np.sum(step.data.qfrc_actuator[3:] ** 2)
        return [run, energy, *extra(step.data)]
    return objectives


def ant_objectives(step: Step) -> list[float]:
    """Ant-v5's x and y velocity of the torso body's `xpos` and its control cost 0.5 sum(ctrl^2)."""
    velocity = (step.data.body("torso").xpos[:2] - step.root_xpos[:2]) / step.dt
    return [velocity[0], -0.5 * np.sum(step.data.ctrl ** 2), velocity[1]]


def ant_healthy(step: Step) -> bool:
    """Ant-v5's healthy z range (0.2, 1.0) m, times the design's start height over the original's
    (0.03 + 0.08 + 0.4 sqrt(2) sin(1) m: foot tips 0.11 m up, the lower legs 0.4 sqrt(2) m long at 1 rad)."""
    scale = step.model.key("start").qpos[2] / (0.11 + 0.4 * np.sqrt(2) * np.sin(1.0))
    return 0.2 * scale <= step.data.qpos[2] <= 1.0 * scale


def _jumped(qpos, rng):  # the torso 1.4 to 2 times as high as the design's start
    qpos[:, 2] *= rng.uniform(1.4, 2.0, N)


@dataclass(frozen=True)
class Expected:
    """One robot's formulas, from the authors' environments (docs/fidelity.md) or, for the
    hopper and the ant, docs/robots.md: its objectives, the terms they share, and when it falls."""

    objectives: Callable[[Step], list[float]]
    shared: Callable[[Step], float]  # added to every objective
    fell: Callable[[Step], bool]  # from the step's start-state site heights, or its qpos
    fallen_pose: Callable[[np.ndarray, np.random.Generator], None]  # edits qpos [N, nq] in place
    start_sites: tuple[str, ...]
    clearance: float
    start_joints: tuple[float, ...] = ()  # the link joints' start angles (default: all 0)


def _pitched(qpos, rng):  # pitched forward by a random angle
    qpos[:, 2] += rng.uniform(0.6, 1.6, N)


def _flat(qpos, rng, low=0.0, high=0.3, pitches=(np.pi / 2,)):  # lying at a random height and pitch
    qpos[:, 1], qpos[:, 2] = rng.uniform(low, high, N), rng.choice(pitches, N)


EXPECTED = {
    "cheetah": Expected(objectives=planar_objectives(lambda d: [10.0 * (d.qpos[1] + 0.2)]), shared=lambda s: 1.0,
                        fell=lambda s: s.data.site("head_tip").xpos[2] < 0.1, fallen_pose=_pitched,
                        start_sites=("ffoot_tip", "bfoot_tip"), clearance=0.02),
    "walker": Expected(objectives=planar_objectives(lambda d: []), shared=lambda s: 1.0 + 0.5 * s.data.qpos[1],
                       fell=lambda s: s.data.site("head").xpos[2] < 0.1 or s.data.site("butt").xpos[2] < 0.1,
                       fallen_pose=_flat, start_sites=("rfoot", "lfoot"), clearance=0.1),
    # the torso at 0 to 0.4 m, on its side or pitched past 270 degrees (5 rad)
    "hopper": Expected(objectives=planar_objectives(lambda d: []), shared=lambda s: 1.0,
                       fell=lambda s: s.data.site("torso").xpos[2] < 0.2 or abs(s.data.qpos[2]) > np.deg2rad(270),
                       fallen_pose=lambda q, rng: _flat(q, rng, 0.0, 0.4, (np.pi / 2, 5.0)),
                       start_sites=("sole",), clearance=0.02),
    # the foot tips (the lower capsules' end centres, radius 0.08) 0.11 m up; hips at 0, ankles at
    # ant.xml's init_qpos, +-1 rad
    "ant": Expected(objectives=ant_objectives, shared=lambda s: float(ant_healthy(s)), fell=lambda s: not ant_healthy(s),
                    fallen_pose=_jumped, start_sites=("foot_1", "foot_2", "foot_3", "foot_4"), clearance=0.11,
                    start_joints=(0, 1, 0, -1, 0, -1, 0, 1)),
}


def expected_rewards(name: str, step: Step) -> np.ndarray:
    """The objectives, each with its shared terms, from C MuJoCo's data."""
    e = EXPECTED[name]
    return np.array(e.objectives(step)) + e.shared(step)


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
        root_xpos = env.root_xpos.double().numpy().copy()
        steps_of_worlds = []
        for i, model in enumerate(models):
            data = mujoco.MjData(model)
            data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
            data.qacc_warmstart[:] = env.sim.qacc_warmstart[i].double().numpy()
            data.ctrl[:] = np.clip(actions[i], -1, 1)
            mujoco.mj_step(model, data, nstep=env.robot.control_substeps)
            steps_of_worlds.append(Step(qpos[i], root_xpos[i], data, model, env.sim.control_dt))
        obs, rewards, terminated, truncated, info = env.step(torch.as_tensor(actions))
        yield steps_of_worlds, rewards.double().numpy(), terminated.numpy()
        env.reset()  # every world back at its start, then a few steps of its own to vary the state
        for _ in range(t % 4):
            env.step(torch.as_tensor(rng.uniform(-1, 1, (N, env.action_dim)).astype(np.float32)))


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_rewards_and_terminations_follow_c_mujocos_data(name):
    robot, env, models = twins(name)
    rng = np.random.default_rng(0)
    falls = stands = 0
    for steps, rewards, terminated in states(env, models, rng, steps=12):
        for i, step in enumerate(steps):
            expected = expected_rewards(name, step)
            np.testing.assert_allclose(rewards[i], expected, rtol=2e-4, atol=2e-3, err_msg=f"{name} world {i}")
            fell = bool(EXPECTED[name].fell(step))
            assert terminated[i] == fell, f"{name} world {i}: terminated {terminated[i]}, C MuJoCo's data say {fell}"
            falls, stands = falls + fell, stands + (not fell)
    assert falls >= 3 and stands >= 3  # both outcomes were checked


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_design_starts_with_its_lowest_start_site_at_the_clearance(name):
    """The original and the corner designs: joints at their start (the ant's ankles at +-1 rad, every
    other joint at 0), at rest, the lowest of the start sites (cheetah: foot tips at 0.02 m; walker:
    foot sites at 0.1 m; hopper: the sole at 0.02 m; ant: the foot tips at 0.11 m), and the same
    start every episode."""
    robot, env, models = twins(name)
    first = env.qpos.clone()
    env.step(torch.zeros(N, env.action_dim))
    env.reset()
    torch.testing.assert_close(env.qpos, first, rtol=0, atol=0)
    expected = EXPECTED[name]
    root = robot.root.nq  # x, z, pitch; or x, y, z and the orientation quaternion
    joints = np.broadcast_to(np.array(expected.start_joints or [0.0] * robot.design_dim), (N, robot.design_dim))
    np.testing.assert_array_equal(env.qpos[:, root:].double().numpy(), joints)
    # the root where the model puts it (x and pitch 0; the ant's x, y 0 and upright), but for its height
    others = [i for i in range(root) if i != {3: 1, 7: 2}[root]]
    np.testing.assert_array_equal(env.qpos[:, others].double().numpy(), np.broadcast_to(models[0].qpos0[others],
                                                                                         (N, len(others))))
    assert not env.qvel.any()
    assert robot.start_sites == expected.start_sites
    for i, model in enumerate(models):
        data = mujoco.MjData(model)
        data.qpos[:] = env.qpos[i].double().numpy()
        mujoco.mj_kinematics(model, data)
        lowest = min(data.site(s).xpos[2] for s in expected.start_sites)
        assert lowest == pytest.approx(expected.clearance, abs=1e-6), f"{name} design {DESIGNS[i, :robot.design_dim]}"
