"""The ant against Gymnasium's own: its model against `ant.xml` (gymnasium 1.4.0), and its
objectives, termination and observations against Ant-v5's terms on the same states.

Ant-v5 runs its own file with one change, elliptic friction cones (the ant's, docs/robots.md).
Each control step starts the batched env from Ant-v5's state (teacher forcing: free-running, the
float32 and float64 trajectories part chaotically), with Ant-v5's actuator order mapped.
"""

from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest
import torch
from gymnasium.envs.mujoco.ant_v5 import AntEnv

from envs import get_robot
from envs.builder import compile_design, start_qpos
from envs.parametric import StepContext
from mocha_torch.export.bundle import observation_layout
from mocha_torch.env import MochaEnv, SimConfig

ANT_XML = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets" / "ant.xml"
TO_GYMNASIUM = [6, 7, 0, 1, 2, 3, 4, 5]
"""Ant-v5's motors (hip_4, ankle_4, hip_1, ...) as indices into ours (hip_1, ankle_1, ..., ankle_4)."""
OURS_GEOM = {"left_leg_geom": "leg_1", "right_leg_geom": "leg_2", "back_leg_geom": "leg_3",
             "rightback_leg_geom": "leg_4", "left_ankle_geom": "ankle_1", "right_ankle_geom": "ankle_2",
             "third_ankle_geom": "ankle_3", "fourth_ankle_geom": "ankle_4"}
"""Our name of each of the file's link geoms (the others: the file's name without `_geom`)."""


@pytest.fixture(scope="module")
def ant():
    return get_robot("ant")


def gymnasium_ant() -> AntEnv:
    env = AntEnv(reset_noise_scale=0.0, include_cfrc_ext_in_observation=False)
    env.model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    return env


def test_the_original_is_gymnasiums_ant_xml(ant):
    """The same joints, motors, options and contact settings, and the same dynamics: mass matrix,
    bias and passive forces and geom poses at random states (the file's hip connector bodies are
    merged into the torso: one rigid body either way)."""
    ours, theirs = compile_design(ant, ant.original_design()), mujoco.MjModel.from_xml_path(str(ANT_XML))
    assert (ours.nq, ours.nv, ours.nu) == (theirs.nq, theirs.nv, theirs.nu) == (15, 14, 8)
    names = [ours.joint(j).name for j in range(ours.njnt)]
    assert names == [theirs.joint(j).name for j in range(theirs.njnt)]  # root, hip_1, ankle_1, ..., ankle_4
    for field in ("jnt_type", "jnt_limited", "dof_armature", "dof_damping", "jnt_margin", "actuator_ctrlrange"):
        np.testing.assert_array_equal(getattr(ours, field), getattr(theirs, field), err_msg=field)
    np.testing.assert_allclose(ours.jnt_range, theirs.jnt_range, rtol=1e-5)  # MJCF keeps 6 digits
    np.testing.assert_allclose(ours.jnt_axis, theirs.jnt_axis, atol=1e-7)
    theirs_motor = {theirs.actuator_trnid[i, 0]: i for i in range(theirs.nu)}
    assert [theirs_motor[ours.actuator_trnid[i, 0]] for i in range(ours.nu)] == [2, 3, 4, 5, 6, 7, 0, 1]
    assert [TO_GYMNASIUM.index(i) for i in range(8)] == [2, 3, 4, 5, 6, 7, 0, 1]
    np.testing.assert_array_equal(ours.actuator_gear, theirs.actuator_gear)
    for option in ("timestep", "integrator", "iterations", "ls_iterations", "tolerance", "solver", "disableflags"):
        assert getattr(ours.opt, option) == getattr(theirs.opt, option), option
    assert ours.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and theirs.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    for field in ("geom_friction", "geom_margin", "geom_condim", "geom_contype", "geom_conaffinity"):
        np.testing.assert_array_equal(np.unique(getattr(ours, field), axis=0), np.unique(getattr(theirs, field), axis=0))
    assert ours.body_mass.sum() == pytest.approx(theirs.body_mass.sum(), rel=1e-6)

    rng = np.random.default_rng(0)
    low, high = theirs.jnt_range[1:].T
    for _ in range(5):
        quat = rng.normal(size=4)
        qpos = np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat), rng.uniform(low, high)])
        qvel = rng.normal(size=14)
        data = [mujoco.MjData(m) for m in (ours, theirs)]
        for model, d in zip((ours, theirs), data):
            d.qpos[:], d.qvel[:] = qpos, qvel
            mujoco.mj_forward(model, d)
        mass = [np.zeros((14, 14)) for _ in data]
        for model, d, m in zip((ours, theirs), data, mass):
            mujoco.mj_fullM(model, d, m)
        np.testing.assert_allclose(mass[0], mass[1], rtol=2e-5, atol=1e-7)
        for field in ("qfrc_bias", "qfrc_passive"):
            np.testing.assert_allclose(getattr(data[0], field), getattr(data[1], field), rtol=2e-5, atol=1e-6)
        for g in range(theirs.ngeom):  # every geom where the file puts it, its size and axis
            ours_g = ours.geom(OURS_GEOM.get(theirs.geom(g).name, theirs.geom(g).name.removesuffix("_geom"))).id
            np.testing.assert_allclose(data[0].geom_xpos[ours_g], data[1].geom_xpos[g], atol=2e-6)
            np.testing.assert_allclose(ours.geom_size[ours_g], theirs.geom_size[g], rtol=5e-6)  # 6 digits
            axes = data[0].geom_xmat[ours_g, 2::3], data[1].geom_xmat[g, 2::3]  # capsule axes, up to sign
            assert abs(abs(axes[0] @ axes[1]) - 1) < 1e-6


def test_objectives_termination_and_observations_are_ant_v5s_terms(ant):
    """For the original design, on Ant-v5's own states: run is Ant-v5's `forward_reward`, energy its
    `-ctrl_cost`, lateral its `y_velocity`, each plus its `healthy_reward`; termination is its
    `not is_healthy`; observations are its `_get_obs()` with `include_cfrc_ext_in_observation=False`."""
    worlds = 3
    env = MochaEnv(ant, worlds, sim=SimConfig(check_inputs=False))
    env.reset()
    theirs = [gymnasium_ant() for _ in range(worlds)]
    for gym_env in theirs:
        gym_env.reset(seed=0)
        gym_env.set_state(env.qpos[0].double().numpy(), np.zeros(14))  # Ant-v5 starts at qpos0; ours at init_qpos
    rng = np.random.default_rng(1)
    healthy = unhealthy = 0
    for t in range(40):
        for view, name in ((env.sim.qpos, "qpos"), (env.sim.qvel, "qvel"), (env.sim.qacc_warmstart, "qacc_warmstart")):
            view.copy_(torch.as_tensor(np.stack([getattr(g.data, name) for g in theirs])))
        env.root_xpos.copy_(torch.as_tensor(np.stack([g.data.body("torso").xpos for g in theirs])))
        actions = rng.uniform(-1, 1, (worlds, 8)).astype(np.float32)
        _, rewards, terminated, _, info = env.step(torch.as_tensor(actions))
        for i, gym_env in enumerate(theirs):
            obs, _, gym_terminated, _, terms = gym_env.step(actions[i, TO_GYMNASIUM].astype(np.float64))
            h = terms["reward_survive"]
            expected = [terms["reward_forward"] + h, terms["reward_ctrl"] + h, terms["y_velocity"] + h]
            np.testing.assert_allclose(rewards[i].numpy(), expected, rtol=1e-4, atol=1e-4, err_msg=f"step {t} world {i}")
            assert bool(terminated[i]) == gym_terminated, f"step {t} world {i}"
            np.testing.assert_allclose(info["final_obs"][i].numpy(), obs, rtol=1e-4, atol=1e-4)
            healthy, unhealthy = healthy + (h == 1.0), unhealthy + (h == 0.0)
    assert healthy >= 20 and unhealthy >= 2  # both cases were compared


def test_long_legs_stand_healthy_and_the_healthy_range_scales_with_the_start_height(ant):
    """Ant-v5's fixed (0.2, 1.0) m would end every episode of a tall design at once: the range
    scales with the design's start height, and the original's is Ant-v5's."""
    designs = np.stack([ant.original_design(), np.ones(ant.design_dim), np.zeros(ant.design_dim)])
    start = torch.tensor(np.stack([start_qpos(ant, compile_design(ant, d)) for d in designs]))
    assert start[0, 2] == pytest.approx(0.11 + 0.4 * np.sqrt(2) * np.sin(1.0)) and start[1, 2] > 1.0 > start[2, 2]
    env = MochaEnv(ant, 3, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.as_tensor(designs, dtype=torch.float32))
    env.reset()
    _, rewards, terminated, _, _ = env.step(torch.zeros(3, 8))
    assert not terminated.any() and (rewards[:, 2] > 0.5).all()  # standing: healthy, barely moving sideways
    scale = start[:, 2] / start[0, 2]
    for bound, fraction, healthy in ((0.2, 0.999, False), (0.2, 1.001, True), (1.0, 0.999, True), (1.0, 1.001, False)):
        qpos = start.clone()
        qpos[:, 2] = bound * fraction * scale
        ctx = StepContext(qpos_before=start, qpos=qpos, action=torch.zeros(3, 8), qfrc_actuator=torch.zeros(3, 14),
                          site_z=torch.zeros(3, 0), dt=0.05, start_qpos=start, root_xpos_before=start[:, :3],
                          root_xpos=qpos[:, :3])
        assert (ant.terminated(ctx) == (not healthy)).all(), (bound, fraction)
        np.testing.assert_array_equal(ant.rewards(ctx)[:, 1], -0.0 + float(healthy))  # energy 0 + healthy reward


def test_the_bundles_observation_layout_names_each_entry_of_the_ants_observation(ant):
    """bundle.json's layout (docs/export.md): the torso's height and quaternion, the joint angles,
    then every velocity, unclipped; each entry names the qpos or qvel the observation holds there."""
    env = MochaEnv(ant, 1, sim=SimConfig(check_inputs=False))
    env.reset()
    env.step(torch.full((1, 8), 0.5))
    layout = observation_layout(ant, compile_design(ant, ant.original_design()))
    assert len(layout) == env.obs_dim == 27 and not any("clipped" in entry for entry in layout)
    assert layout[:6] == ["qpos[2] root[2]", *(f"qpos[{i}] root[{i}]" for i in range(3, 7)), "qpos[7] hip_1"]
    state = {"qpos": env.qpos[0], "qvel": env.qvel[0]}
    for value, entry in zip(env.observe()[0], layout):
        name, index = entry.split("]")[0].split("[")
        assert value == state[name][int(index)], entry
