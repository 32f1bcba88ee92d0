"""The torch environment: sizes, rewards and terminations by hand, resets, bad input, overflow."""

import math

import numpy as np
import pytest
import torch

import mocha_torch as mt
from envs.builder import compile_design, start_qpos
from mocha_torch.env import SimConfig

N = 4


@pytest.fixture(scope="module", params=["cheetah", "walker"])
def env(request):
    env = mt.make_env(request.param, num_worlds=N, device="cpu", seed=0)
    env.set_designs(torch.tensor([[1 / 3] * 6, [0.0] * 6, [1.0] * 6, [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]]))
    return env


def test_sizes_and_names(env):
    assert (env.design_dim, env.obs_dim, env.action_dim) == (6, 17, 6)
    expected = {"cheetah": ("run", "energy", "height"), "walker": ("run", "energy")}[env.robot.name]
    assert env.objective_names == expected and env.n_obj == len(expected)
    obs = env.reset()
    assert obs.shape == (N, 17) and env.qpos.shape == (N, 9) and env.qvel.shape == (N, 9)
    torch.testing.assert_close(obs, torch.cat([env.qpos[:, 1:], env.qvel.clamp(-10, 10)], -1))


def test_control_step_length(env):
    assert env.sim.control_dt == pytest.approx(0.01) and env.robot.control_substeps == 1


def fall(env, world: int) -> None:
    """Put `world` in a fallen pose: the cheetah's torso at 0.05 m pitched nose down, the walker
    lying flat (head and butt sites at 0.05 m). A step's sites are those of its start state."""
    qpos = env.qpos
    if env.robot.name == "cheetah":
        qpos[world, 1], qpos[world, 2] = 0.05 - 0.65, 0.5
    else:
        qpos[world, 1], qpos[world, 2] = 0.05, math.pi / 2


def test_a_fallen_world_resets_with_its_own_design(env):
    env.reset()
    fall(env, 2)  # world 2: all scales 2.0
    obs, rewards, terminated, truncated, info = env.step(torch.zeros(N, 6))
    assert terminated.tolist() == [False, False, True, False] and not truncated.any()
    start = start_qpos(env.robot, compile_design(env.robot, np.ones(6)))
    assert env.qpos[2, 1].item() == pytest.approx(start[1], abs=1e-6)
    assert env.qpos[2, 2].item() == 0.0 and env.episode_step[2].item() == 0
    torch.testing.assert_close(obs[2], torch.cat([env.qpos[2, 1:], env.qvel[2]]))


def test_time_limit_truncates_without_terminating(env):
    env.reset()
    env.episode_step[1] = env.robot.episode_length - 1
    _, _, terminated, truncated, info = env.step(torch.zeros(N, 6))
    assert truncated.tolist() == [False, True, False, False] and not terminated.any()
    assert env.episode_step.tolist() == [1, 0, 1, 1]


def test_designs_change_the_dynamics_and_survive_resets(env):
    env.reset()
    for _ in range(20):
        env.step(torch.ones(N, 6))
    x = env.qpos[:, 1]
    assert len(set(np.round(x.numpy(), 4))) == N
    env.reset()
    starts = [start_qpos(env.robot, compile_design(env.robot, d.double().numpy()))[1] for d in env.designs]
    np.testing.assert_allclose(env.qpos[:, 1].numpy(), starts, atol=1e-6)


def test_a_diverged_world_is_reset_and_reported():
    env = mt.make_env("cheetah", num_worlds=2)
    env.reset()
    qvel = env.qvel.clone()
    qvel[1, 3] = float("nan")
    env.qvel.copy_(qvel)
    obs, rewards, terminated, _, info = env.step(torch.zeros(2, 6))
    assert info["diverged"].tolist() == [False, True] and terminated[1]
    assert torch.isfinite(obs).all() and torch.isfinite(rewards).all() and rewards[1].abs().sum() == 0
    assert torch.isfinite(info["final_obs"]).all()


def test_dropped_contacts_raise_instead_of_simulating_wrongly():
    env = mt.make_env("cheetah", num_worlds=2, sim=SimConfig(nconmax=1, njmax=4))
    env.reset()
    with pytest.raises(RuntimeError, match="overflowed.*nconmax=1"):
        for _ in range(100):
            env.step(torch.zeros(2, 6))
            env.sim.check_overflow()


def test_default_buffers_never_overflow_at_the_corners():
    env = mt.make_env("cheetah", num_worlds=4, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.tensor([[0.0] * 6, [1.0] * 6, [0.0, 1.0] * 3, [1.0, 0.0] * 3]))
    env.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(150):
        env.step(torch.rand(4, 6, generator=g) * 2 - 1)
    env.sim.check_overflow()


@pytest.mark.parametrize("bad, error, message", [
    (lambda e: e.set_designs(torch.full((N, 6), 1.5)), ValueError, r"\[0, 1\]"),
    (lambda e: e.set_designs(torch.full((N, 5), 0.5)), ValueError, r"shape \(4, 6\)"),
    (lambda e: e.set_designs(torch.full((N, 6), float("nan"))), ValueError, r"\[0, 1\]"),
    (lambda e: e.step(torch.zeros(N, 5)), ValueError, r"shape \(4, 6\)"),
    (lambda e: e.step(torch.zeros(N, 6, device="meta")), ValueError, "move them with"),
    (lambda e: e.step(torch.full((N, 6), float("nan"))), ValueError, "NaN"),
    (lambda e: e.step(np.zeros((N, 6))), TypeError, "torch.Tensor"),
])
def test_bad_input_gets_a_clear_error(env, bad, error, message):
    with pytest.raises(error, match=message):
        bad(env)


def test_unknown_robot_and_device():
    with pytest.raises(ValueError, match="unknown robot 'spider'"):
        mt.make_env("spider", num_worlds=2)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="torch sees no GPU"):
            mt.make_env("cheetah", num_worlds=2, device="cuda")
    with pytest.raises(ValueError, match="num_worlds"):
        mt.make_env("cheetah", num_worlds=0)


def test_design_mjcf_public_api():
    import mujoco

    model = mujoco.MjModel.from_xml_string(mt.design_mjcf("walker", [0.5] * 6))
    assert model.nu == 6 and model.key("start").qpos[1] > 1.5


def test_reset_noise_drawn_ahead_steps_exactly_like_the_env_drawing_it(env):
    """A rollout draws each step's reset noise before its first step; the steps must not change."""
    runs = []
    for ahead in (False, True):
        env.generators[0].manual_seed(7)
        env.reset()
        actions = torch.linspace(-1, 1, N * 6).reshape(N, 6)
        noise = [env.reset_noise() for _ in range(3)] if ahead else [None] * 3
        outs = []
        for t in range(3):
            fall(env, t)  # world t falls at step t: every step resets a world
            outs.append(env.step(actions, noise[t])[0])
        runs.append((torch.stack(outs), env.qpos.clone(), env.generators[0].get_state()))
    (obs_a, qpos_a, rng_a), (obs_b, qpos_b, rng_b) = runs
    assert torch.equal(obs_a, obs_b) and torch.equal(qpos_a, qpos_b) and torch.equal(rng_a, rng_b)


@pytest.mark.parametrize("robot", ["cheetah", "walker"])
def test_compiled_step_matches_the_plain_one(robot):
    """`SimConfig.compile_step`: the step's torch work after the physics through torch.compile.
    Each step starts both envs from the same state, with a world tipping over (a reset) and one
    diverging along the way; every output matches the plain step within float tolerance."""
    from torch._dynamo.utils import counters

    plain, compiled = (mt.make_env(robot, num_worlds=N, sim=SimConfig(compile_step=c)) for c in (False, True))
    graphs_before = counters["stats"]["unique_graphs"]
    designs = torch.tensor([[1 / 3] * 6, [0.0] * 6, [1.0] * 6, [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]])
    for env in (plain, compiled):
        env.set_designs(designs)
        env.reset()
    g = torch.Generator().manual_seed(0)
    terminated = diverged = 0
    for t in range(12):
        if t == 3:
            fall(plain, 0)  # terminated and reset
        if t == 6:
            plain.qvel[1, 3] = float("nan")  # diverges: reported and reset
        for name in ("qpos", "qvel", "qacc_warmstart", "time"):
            getattr(compiled.sim, name).copy_(getattr(plain.sim, name))
        compiled.episode_step.copy_(plain.episode_step)
        actions, noise = torch.rand(N, 6, generator=g) * 2 - 1, plain.reset_noise()
        a, b = plain.step(actions, noise), compiled.step(actions, noise)
        for x, y in zip((*a[:4], *a[4].values()), (*b[:4], *b[4].values())):
            torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(plain.qpos, compiled.qpos, rtol=1e-5, atol=1e-5)
        terminated, diverged = terminated + int(b[2].sum()), diverged + int(b[4]["diverged"].sum())
    assert terminated >= 2 and diverged == 1  # the resets were exercised
    assert counters["stats"]["unique_graphs"] > graphs_before  # the compiled path did compile
