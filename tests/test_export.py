"""`mocha-torch export`: the bundle's policy.onnx is the run's policy under ONNX Runtime, its
robot.xml with docs/export.md's script is mocha-torch's simulated robot under C MuJoCo (teacher-
forced, as tests/test_sim_exactness.py), for an MDH and an MDMLP run; the script runs as shown."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import runpy
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime
import pytest
import torch

import mocha_torch as mt
from docs_code import docs_script
from envs import get_robot
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.cli import main
from mocha_torch.env import MochaEnv, SimConfig
from mocha_torch.export.policy import DeployedPolicy, onnx_actions, onnx_bytes, probe_observations
from mocha_torch.networks import NetworkSizes, build_actor_critic
from mocha_torch.networks.functional import layer_shapes, mlp_param_count
from mocha_torch.evaluation import pair_returns
from mocha_torch.policy import ContextPolicy, TrainedPolicy
from mocha_torch.run_dir import RunDir
from test_sim_exactness import converged
from tiny_run import W3, snapshot, tiny_config, train_tiny

DESIGN = [0.2, 0.9, 0.4, 0.6, 0.1, 0.8]
TEACHER_STEPS = 200


def export(*argv: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(["export", *argv, "--trials", "2", "--steps", "20"])
    return out.getvalue()


@pytest.fixture(scope="module")
def cheetah_mdh(tiny_run_dir, tmp_path_factory):
    """A bundle of the tiny cheetah MDH run, from an entry of a saved front (`--from-set`)."""
    from mocha_torch.columns import design_columns

    tmp = tmp_path_factory.mktemp("cheetah-mdh")
    robot = get_robot("cheetah")
    entry = design_columns(robot, np.array(DESIGN)) | dict(zip([f"w_tilde_{n}" for n in robot.objective_names],
                                                               map(float, W3.split(","))))
    (tmp / "front.json").write_text(json.dumps({"robot": "cheetah", "front": [entry]}))
    printed = export(str(tiny_run_dir), "--from-set", str(tmp / "front.json"), "--index", "0", "-o", str(tmp / "b"))
    device, wrote = printed.splitlines()  # the device it chose (as evaluate and render name theirs), the bundle
    assert device.startswith("device ") and wrote.startswith(f"wrote {tmp / 'b'}: robot.xml, policy.onnx"), printed
    return tiny_run_dir, tmp / "b"


@pytest.fixture(scope="module")
def walker_mlp(tmp_path_factory, kept_threads):
    """A bundle of a tiny walker MDMLP run, from --design and --tradeoff."""
    tmp = tmp_path_factory.mktemp("walker-mlp")
    with contextlib.redirect_stdout(io.StringIO()):
        run = train_tiny(tmp / "run", "walker", arch="mlp")
    export(str(run), "--design", ",".join(map(str, DESIGN)), "--tradeoff", "0.3,0.7", "-o", str(tmp / "b"))
    return run, tmp / "b"


@pytest.fixture(params=["cheetah_mdh", "walker_mlp"])
def bundle(request):
    """(run directory, bundle folder, bundle.json, the run)."""
    run_dir, folder = request.getfixturevalue(request.param)
    return run_dir, folder, json.loads((folder / "bundle.json").read_text()), mt.load_run(run_dir)


def pair(meta: dict, robot) -> tuple[list[float], list[float]]:
    """The bundle's (trade-off, design), as lists in the robot's order."""
    return ([meta["tradeoff"][n] for n in robot.objective_names],
            [meta["design"][f"d_{n}"] for n in robot.design_names])


def rollout_observations(robot, policy, design, steps: int = 60) -> np.ndarray:
    """The observations of mocha-torch's own rollout of `policy` on `design`, `[steps, obs_dim]`."""
    env = MochaEnv(robot, 1)
    env.set_designs(torch.tensor([design]))
    obs, seen = env.reset(), []
    for _ in range(steps):
        seen.append(obs[0].numpy().copy())
        obs, *_ = env.step(policy(obs))
    return np.stack(seen)


def test_onnx_actions_equal_the_runs_policy(bundle):
    run_dir, folder, meta, run = bundle
    robot = get_robot(meta["robot"])
    tradeoff, design = pair(meta, robot)
    policy = run.policy(tradeoff, design)
    obs = np.concatenate([rollout_observations(robot, policy, design), probe_observations(run, seed=1)])
    expected = robot.action_transform(policy(obs)).numpy()
    session = onnxruntime.InferenceSession(str(folder / "policy.onnx"), providers=["CPUExecutionProvider"])
    actions = session.run(None, {"obs": obs})[0]
    assert actions.shape == expected.shape
    assert session.run(None, {"obs": obs[:1]})[0].shape == (1, meta["action"]["size"])  # any batch size
    difference = np.abs(actions - expected).max()
    print(f"\n{meta['robot']} {meta['arch']}: ONNX Runtime vs mocha-torch, largest action difference {difference:.2e}")
    assert difference <= 1e-5
    assert meta["policy"]["onnx_check"]["max_abs_difference"] <= 1e-5


@pytest.mark.parametrize("clip", [0.0, 3.0], ids=["no-clip", "clip-3"])
def test_a_paper_sized_base_network_exports_within_1e_5(tmp_path, clip):
    """The MDH at the paper's sizes with a random head (so the base network depends on (w, d)) and
    a normaliser of uneven statistics, without a clip (the authors') and with one that the probe
    observations reach: the 104k-parameter base network as ONNX."""
    torch.manual_seed(0)
    config = dataclasses.replace(tiny_config(), network=NetworkSizes(head_init="random"))
    actor, _ = build_actor_critic("mdh", 17, 6, 3, 6, config.network)
    normalizer = RunningMeanStd(17, clip=clip)
    normalizer.update(torch.randn(1000, 17, dtype=torch.float64) * torch.linspace(0.1, 5, 17) + torch.randn(17))
    run = TrainedPolicy(RunDir(tmp_path, get_robot("cheetah")), ContextPolicy(actor.eval(), 3, normalizer), 0, 0)
    policy = DeployedPolicy(run, [0.2, 0.3, 0.5], DESIGN)
    assert sum(p.numel() for p in policy.net.parameters()) == mlp_param_count(layer_shapes(17, (256, 256, 128), 6))
    obs = probe_observations(run, 512, seed=2)
    expected = run.policy([0.2, 0.3, 0.5], DESIGN)(obs).numpy()
    difference = np.abs(onnx_actions(onnx_bytes(policy, 17), obs) - expected).max()
    print(f"\npaper-sized MDH base network: ONNX Runtime vs mocha-torch, largest action difference {difference:.2e}")
    assert difference <= 1e-5 and np.abs(expected).mean() > 0.05  # actions that are not all zero


def test_the_bundle_records_the_robot_and_evaluates_returns(bundle):
    run_dir, folder, meta, run = bundle
    robot = get_robot(meta["robot"])
    tradeoff, design = pair(meta, robot)
    assert (folder / "robot.xml").read_text() == mt.design_mjcf(robot.name, design)  # export-design's MJCF
    assert meta["arch"] == run.config.arch and meta["objectives"] == list(robot.objective_names)
    assert meta["observation"]["size"] == len(meta["observation"]["layout"]) == 17
    assert meta["observation"]["layout"][0] == "qpos[1] rootz" and meta["action"]["size"] == robot.design_dim
    mean, sem = pair_returns(run, tradeoff, design, 2, 0, 20)
    assert [meta["returns"]["mean"][n] for n in robot.objective_names] == mean.tolist()
    assert [meta["returns"]["standard_error"][n] for n in robot.objective_names] == sem.tolist()
    assert meta["versions"]["onnxruntime"] == onnxruntime.__version__


def test_c_mujoco_with_the_docs_script_gives_mocha_torchs_rewards(bundle, tmp_path, monkeypatch):
    """Teacher-forced, both solvers converged: the bundle's design and the original side by side,
    C MuJoCo on robot.xml stepped by the docs' script (its observation, policy, reward and fall);
    the bundle's differences are held to 20 times the original's, docs/simulation.md's bound."""
    run_dir, folder, meta, run = bundle
    monkeypatch.setattr(sys, "argv", ["run_bundle.py", str(folder)])
    with contextlib.redirect_stdout(io.StringIO()):
        script = runpy.run_path(str(docs_script("export.md", "run_bundle.py", tmp_path)))
    robot = converged(get_robot(meta["robot"]))
    designs = np.stack([robot.original_design(), pair(meta, robot)[1]]).astype(np.float32)
    env = MochaEnv(robot, 2, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.as_tensor(designs))
    models = [mujoco.MjModel.from_xml_string(mt.design_mjcf(robot.name, designs[0].astype(np.float64))),
              mujoco.MjModel.from_xml_path(str(folder / "robot.xml"))]
    datas = [mujoco.MjData(m) for m in models]
    for model, data in zip(models, datas):
        model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance = 100, 50, 1e-12
        mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    reward_errors, qpos_errors, falls = np.zeros(2), np.zeros(2), 0
    for _ in range(TEACHER_STEPS):
        for view, attr in ((env.sim.qpos, "qpos"), (env.sim.qvel, "qvel"), (env.sim.qacc_warmstart, "qacc_warmstart")):
            view.copy_(torch.as_tensor(np.stack([getattr(d, attr) for d in datas])))
        np.testing.assert_array_equal(env.observe().numpy(), np.concatenate([script["observe"](d) for d in datas]))
        stepped = [script["step"](model, data) for model, data in zip(models, datas)]
        _, rewards, terminated, _, _ = env.step(torch.as_tensor(np.stack([d.ctrl for d in datas]), dtype=torch.float32))
        for i, (reward, fell) in enumerate(stepped):
            assert bool(terminated[i]) == fell
            reward_errors[i] = max(reward_errors[i], np.abs(rewards[i].double().numpy() - reward).max())
            if fell:  # the env has restarted the world; so does C MuJoCo
                falls += 1
                mujoco.mj_resetDataKeyframe(models[i], datas[i], models[i].key("start").id)
            else:
                qpos_errors[i] = max(qpos_errors[i], np.abs(env.qpos[i].double().numpy() - datas[i].qpos).max())
    print(f"\n{meta['robot']} {meta['arch']}: largest reward difference {reward_errors[1]:.2e} (original "
          f"{reward_errors[0]:.2e}), qpos {qpos_errors[1]:.2e} (original {qpos_errors[0]:.2e}), {falls} falls")
    assert reward_errors[1] <= 20 * max(reward_errors[0], 1e-7)
    assert qpos_errors[1] <= 20 * max(qpos_errors[0], 1e-7)


def test_the_docs_script_runs_without_torch(bundle, tmp_path):
    run_dir, folder, meta, run = bundle
    script = docs_script("export.md", "run_bundle.py", tmp_path)
    check = (f"import runpy, sys; sys.argv = ['run_bundle.py', {str(folder)!r}]; runpy.run_path({str(script)!r}, "
             f"run_name='__main__'); assert 'torch' not in sys.modules, 'the script imported torch'")
    done = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    steps, returns = done.stdout.strip().split(" steps, return: ")
    assert 1 <= int(steps) <= meta["episode_length"]
    assert [part.split()[0] for part in returns.split(", ")] == meta["objectives"]


def test_export_refuses_a_folder_holding_a_bundle_and_changes_nothing(cheetah_mdh):
    run_dir, folder = cheetah_mdh
    before = snapshot(folder)
    with pytest.raises(SystemExit) as info:
        export(str(run_dir), "--design", ",".join(map(str, DESIGN)), "--tradeoff", W3, "-o", str(folder))
    assert "already holds a bundle (robot.xml, policy.onnx, bundle.json)" in str(info.value.code)
    assert snapshot(folder) == before


def test_a_policy_onnx_that_differs_from_the_run_is_refused_and_nothing_is_written(tiny_run_dir, tmp_path,
                                                                                     monkeypatch):
    """A real ONNX model of the wrong policy (its normaliser's scale doubled) fails the export's
    own check under ONNX Runtime, before any file of the bundle is written."""
    import copy

    import mocha_torch.export.bundle as bundle_module

    def wrong_graph(policy, obs_dim):
        wrong = copy.deepcopy(policy)
        wrong.inv_std *= 2
        return onnx_bytes(wrong, obs_dim)

    monkeypatch.setattr(bundle_module, "onnx_bytes", wrong_graph)
    with pytest.raises(RuntimeError, match=r"policy.onnx's actions differ from mocha-torch's .* nothing was written"):
        bundle_module.export_bundle(mt.load_run(tiny_run_dir), [0.2, 0.3, 0.5], DESIGN, tmp_path / "b", 1, 0, 2)
    assert not (tmp_path / "b").exists() or not any((tmp_path / "b").iterdir())


def test_a_write_that_fails_midway_leaves_no_file_behind(tiny_run_dir, tmp_path, monkeypatch):
    """A full disk on the bundle's second file: the error names that file, and the folder holds
    neither a bundle file nor a temporary one."""
    import errno

    import mocha_torch.export.bundle as bundle_module

    written = []

    def full_disk_after_one(path, data):
        if written:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        written.append(path)
        Path(path).write_bytes(data)

    monkeypatch.setattr(bundle_module, "write_bytes", full_disk_after_one)
    with pytest.raises(OSError, match="No space left on device") as info:
        bundle_module.export_bundle(mt.load_run(tiny_run_dir), [0.2, 0.3, 0.5], DESIGN, tmp_path / "b", 1, 0, 2)
    assert info.value.filename == str(tmp_path / "b" / ".policy.onnx.partial")
    assert written and not any((tmp_path / "b").iterdir())
