"""mocha_torch.gym against the real consumers: gymnasium's check_env, make and make_vec, MO-Gymnasium's
LinearReward; both forms step as mocha-torch's own worlds; docs/gym.md's examples run as shown."""

from __future__ import annotations

import ast
import contextlib
import io
import runpy
import subprocess
import sys
import warnings

import gymnasium
import mo_gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import mocha_torch as mt
import mocha_torch.gym as mg
from docs_code import docs_script
from envs import get_robot

DESIGN = [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]
SMALLEST = [0.0] * 6  # the walker that falls soonest under FALLING: at its 45th step
FALLING = np.array([1, 1, 1, -1, -1, -1], dtype=np.float32)
EXPECTED_WARNINGS = ("A Box observation space minimum value is -infinity",  # qpos is unbounded
                     "A Box observation space maximum value is infinity",
                     "The reward returned by `step()` must be a float")  # MO-Gymnasium's vector reward


@pytest.mark.parametrize("env_id, design", [("mocha/Cheetah-v0", DESIGN), ("mocha/Walker-v0", DESIGN),
                                            ("mocha/Ant-v0", [*DESIGN, 0.7, 0.3])])
def test_check_env_passes_on_the_registered_ids(env_id, design):
    env = gymnasium.make(env_id, design=design, render_mode="rgb_array", width=64, height=48).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)  # also makes the env again from its spec for each render mode, and renders
    unexpected = [str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED_WARNINGS)]
    assert not unexpected, unexpected
    robot = get_robot(env.spec.kwargs["robot"])
    assert env.metadata["objectives"] == list(robot.objective_names) and env.reward_space.shape == (robot.n_obj,)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 1  # a picture, not a blank


def reference(robot: str, designs) -> tuple[mt.env.MochaEnv, torch.Tensor]:
    env = mt.make_env(robot, len(designs))
    env.set_designs(torch.tensor(designs))
    return env, env.reset()


def test_the_env_steps_as_mocha_torchs_world_and_ends_on_a_fall():
    env = mg.make("walker", design=SMALLEST)
    ref, ref_obs = reference("walker", [SMALLEST])
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, ref_obs[0].numpy())
    assert obs.dtype == np.float32 and env.observation_space.contains(obs) and info == {}
    for step in range(1, 61):
        obs, reward, terminated, truncated, info = env.step(FALLING)
        ref_obs, ref_rewards, ref_terminated, ref_truncated, ref_info = ref.step(torch.as_tensor(FALLING[None]))
        np.testing.assert_array_equal(reward, ref_rewards[0].numpy())
        assert (terminated, truncated) == (bool(ref_terminated[0]), bool(ref_truncated[0]))
        if terminated:  # the step that ended returns the episode's last observation
            np.testing.assert_array_equal(obs, ref_info["final_obs"][0].numpy())
            break
        np.testing.assert_array_equal(obs, ref_obs[0].numpy())
    assert terminated and step == 45, f"the walker should fall at step 45, got {step} (terminated {terminated})"
    np.testing.assert_array_equal(env.reset()[0], ref.reset()[0].numpy())


def test_mo_gymnasiums_linear_reward_scalarises_the_vector_reward():
    weight = np.array([0.2, 0.3, 0.5], dtype=np.float32)
    scalarised = mo_gymnasium.wrappers.LinearReward(mo_gymnasium.make("mocha/Cheetah-v0", design=DESIGN), weight)
    plain = gymnasium.make("mocha/Cheetah-v0", design=DESIGN, disable_env_checker=True)
    scalarised.reset(seed=0), plain.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        _, scalar, *_, info = scalarised.step(action)
        _, vector, *_ = plain.step(action)
        np.testing.assert_array_equal(info["vector_reward"], vector)
        assert np.isscalar(scalar) and scalar == pytest.approx(float(vector @ weight), rel=1e-6)


def noisy_cheetah(tmp_path) -> str:
    """A robot file: the cheetah with uniform joint noise at the start (the built-in robots have none)."""
    (tmp_path / "noisy.py").write_text("import dataclasses\nfrom envs.cheetah import CHEETAH\n\n"
                                       "NOISY = dataclasses.replace(CHEETAH, joint_noise=0.1)\n")
    return f"{tmp_path / 'noisy.py'}:NOISY"


def short_cheetah(tmp_path) -> str:
    """A robot file: the cheetah with episodes of 10 control steps."""
    (tmp_path / "short.py").write_text("import dataclasses\nfrom envs.cheetah import CHEETAH\n\n"
                                       "SHORT = dataclasses.replace(CHEETAH, episode_length=10)\n")
    return f"{tmp_path / 'short.py'}:SHORT"


def steps_to_truncation(env, most: int) -> int:
    """The step at which `env`'s episode from reset(seed=0) truncates (none terminate: zero action), else 0."""
    env.reset(seed=0)
    for step in range(1, most + 1):
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not terminated
        if truncated:
            return step
    return 0


def test_the_ids_are_registered_with_the_episode_length_and_timelimit_alone_truncates(tmp_path):
    for robot, env_id in mg.registration.IDS.items():
        env = gymnasium.make(env_id)
        assert env.spec.max_episode_steps == get_robot(robot).episode_length == 500
        assert isinstance(env, gymnasium.wrappers.TimeLimit) and env.unwrapped.metadata["episode_length"] == 500
    robot = short_cheetah(tmp_path)
    assert steps_to_truncation(mg.make(robot), 12) == 10  # mocha_torch.gym.make: the robot's own length
    # a longer limit: the env does not end the episode at its robot's 10 steps itself, TimeLimit ends it at 15
    longer = gymnasium.make("mocha/Cheetah-v0", robot=robot, max_episode_steps=15, disable_env_checker=True)
    assert longer.unwrapped.metadata["episode_length"] == 10 and steps_to_truncation(longer, 20) == 15


def test_the_vector_env_renders_its_chosen_world_as_the_single_env_renders_that_design():
    designs = [SMALLEST, DESIGN, [0.5] * 6]
    envs = gymnasium.make_vec("mocha/Cheetah-v0", num_envs=3, designs=designs, render_mode="rgb_array",
                              render_world=1, width=64, height=48)
    single = mg.make("cheetah", design=DESIGN, render_mode="rgb_array", width=64, height=48)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before render\(\)"):
        envs.render()
    envs.reset(seed=0), single.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 3, 6)).astype(np.float32)
    for action in actions:
        envs.step(action)
        single.step(action[1])
    frame = envs.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 1
    np.testing.assert_array_equal(frame, single.render())
    envs.render_world = 0  # another design, another picture
    assert not np.array_equal(envs.render(), frame)
    assert mg.make_vec("cheetah", num_envs=1).render() is None  # no render_mode: nothing drawn


def test_seeding_follows_gymnasium(tmp_path):
    robot = noisy_cheetah(tmp_path)
    env = mg.make(robot)
    first, again, other, unseeded = (env.reset(seed=s)[0] for s in (5, 5, 6, None))
    np.testing.assert_array_equal(first, again)  # a seed restarts the randomness
    assert not np.array_equal(first, other) and not np.array_equal(other, unseeded)  # None continues it
    assert env.np_random_seed == 6
    envs = mg.make_vec(robot, num_envs=3)
    first, again, other = (envs.reset(seed=s)[0] for s in (5, 5, 6))
    torch.testing.assert_close(first, again, rtol=0, atol=0)
    assert not torch.equal(first, other) and not torch.equal(first[0], first[1])  # every world its own draw


def test_gymnasiums_make_vec_gives_the_batched_worlds_with_same_step_autoreset():
    designs = torch.tensor([SMALLEST, DESIGN, [0.5] * 6])
    envs = gymnasium.make_vec("mocha/Walker-v0", num_envs=3, designs=designs, max_episode_steps=50)
    assert isinstance(envs, mg.vector.MochaVectorEnv) and envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    ref, ref_obs = reference("walker", designs.tolist())
    obs, _ = envs.reset(seed=0)
    start = obs.clone()
    torch.testing.assert_close(obs, ref_obs, rtol=0, atol=0)
    actions = torch.as_tensor(FALLING).expand(3, -1).contiguous()
    for step in range(1, 51):
        obs, rewards, terminated, truncated, info = envs.step(actions)
        ref_obs, ref_rewards, ref_terminated, *_, ref_info = ref.step(actions)
        assert isinstance(obs, torch.Tensor) and rewards.shape == (3, 2) and rewards.device == envs.device
        torch.testing.assert_close(rewards, ref_rewards, rtol=0, atol=0)
        torch.testing.assert_close(info["final_obs"], ref_info["final_obs"], rtol=0, atol=0)
        assert torch.equal(info["_final_obs"], terminated | truncated) and torch.equal(terminated, ref_terminated)
        if step == 45:  # the smallest design falls and restarts within the step
            assert terminated.tolist() == [True, False, False] and torch.equal(obs[0], start[0])
    assert truncated.tolist() == [False, True, True] and torch.equal(obs[1:], start[1:])  # 50 steps: cut, restarted


def test_to_numpy_hands_numpy_arrays():
    envs = mg.make_vec("cheetah", num_envs=2, design=DESIGN, to_numpy=True)
    obs, _ = envs.reset(seed=0)
    obs, rewards, terminated, truncated, info = envs.step(np.zeros((2, 6), dtype=np.float32))
    assert all(isinstance(x, np.ndarray) for x in (obs, rewards, terminated, truncated, info["final_obs"]))
    assert envs.observation_space.contains(obs) and rewards.shape == (2, 3)


@pytest.mark.parametrize("name", ["morl_on_a_fixed_design.py", "many_designs.py"])
def test_the_docs_examples_run(name, tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gym.make's checker warns once about the vector reward, as documented
        runpy.run_path(str(docs_script("gym.md", name, tmp_path)), run_name="__main__")
    printed = out.getvalue().strip()
    if name == "many_designs.py":
        assert printed.startswith("tensor([") and printed.count(",") == 2  # the mean return of 3 objectives
    else:
        front = ast.literal_eval(printed)
        assert set(front) == {(1, 0, 0), (0.4, 0.3, 0.3), (0, 0, 1)} and all(len(r) == 3 for r in front.values())


def test_mocha_torch_imports_without_the_extras():
    """As on a machine without gymnasium and onnx: mocha_torch and its command line import, and the
    gym API says which extra to install."""
    code = ("import sys\n"
            "for m in ('gymnasium', 'mo_gymnasium', 'onnx', 'onnxscript', 'onnxruntime'): sys.modules[m] = None\n"
            "import mocha_torch, mocha_torch.cli\n"
            "mocha_torch.cli.build_parser()\n"
            "assert 'mocha_torch.gym.registration' not in sys.modules\n"
            "try:\n    mocha_torch.gym.make('cheetah')\nexcept ImportError as e:\n    print(e)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "mocha_torch.gym needs gymnasium (not installed here); install the extra with " \
           "pip install 'mocha-torch[gym]'" in done.stdout
