"""Seeds trained as one batch (`train --seeds`): a stacked seed is the run that seed trains alone,
updates included, bitwise on the CPU; it resumes as one, its run directory is a lone run's, and bad
combinations of options are refused."""

import contextlib
import io
import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

from mocha_torch.algorithm.mo_ppo import clip_grad_norms  # noqa: E402
from mocha_torch.cli import main  # noqa: E402
from mocha_torch.runner import Trainer, load_run  # noqa: E402
from mocha_torch.runner.checkpoint import (CheckpointError, load_checkpoint, load_checkpoints,  # noqa: E402
                                           save_checkpoints)
from test_reliability import TINY_OPTIONS, TINY_STEPS, _train_command, _wait_for_iteration  # noqa: E402
from test_training import toy_config  # noqa: E402
from tiny_run import D6, W3, assert_same, checkpoint, history, tiny_config  # noqa: E402
from toy_env import ToyEnv  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py

CASES = {"mdh": {}, "mdh-stratified-update": {"ppo.minibatch_mode": "stratified", "ppo.recompute": "update"},
         "mlp": {"arch": "mlp"}}
"""The MDH with MOCHA's update and minibatches of whole contexts; with stratified minibatches and
advantages once per update; the MDMLP (with its context statistics)."""


@pytest.mark.parametrize("case", CASES)
def test_a_stacked_seed_is_its_lone_run_bit_for_bit(tmp_path, case):
    """Seed 1 of 2 stacked seeds against `--seed 1` alone, iteration by iteration: every parameter,
    Adam's moments, the input statistics, the environment's state and generators, every logged
    metric, and what the run directories hold. On the CPU all of it is bitwise: no arithmetic of one
    seed depends on the other (measured, docs/training.md)."""
    fields = CASES[case]
    cfg = toy_config(steps=2560 * 4, **fields)
    stacked = Trainer(cfg, tmp_path / "group", env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]), seeds=[0, 1])
    alone = Trainer(toy_config(steps=cfg.steps, seed=1, **fields), tmp_path / "alone",
                    env=ToyEnv(cfg.num_worlds, seed=1))
    for _ in range(3):
        together, lone = stacked.train_iteration(), alone.train_iteration()
        for key, value in together.items():
            if isinstance(value, torch.Tensor):
                assert torch.equal(value[1], lone[key][0]), key
        assert_same(stacked.state_dicts()[1], alone.state_dicts()[0])  # networks, Adam, statistics, env, generators
        assert not torch.equal(stacked.policy.normalizer.mean[0], alone.policy.normalizer.mean[0])  # seeds differ
    stacked.run()  # the 4th iteration, logged and checkpointed, as `run` trains
    alone.run()
    assert history(tmp_path / "group" / "seed1") == history(tmp_path / "alone")
    assert history(tmp_path / "group" / "seed0") != history(tmp_path / "alone")
    assert_same(checkpoint(tmp_path / "group" / "seed1"), checkpoint(tmp_path / "alone"))
    assert (json.loads((tmp_path / "group" / "seed1" / "config.json").read_text())
            == json.loads((tmp_path / "alone" / "config.json").read_text()))
    assert not (tmp_path / "group" / "checkpoint.pt").exists()


def test_a_stacked_ant_seed_is_its_lone_run(tmp_path):
    """The ant (a free base, 5 RK4 substeps per control step) in MuJoCo Warp: seed 1 of 2 stacked
    seeds, in one simulation of twice the worlds, is seed 1 alone after 2 iterations, bit for bit."""
    stacked = Trainer(tiny_config("ant"), tmp_path / "group", seeds=[0, 1])
    alone = Trainer(tiny_config("ant", seed=1), tmp_path / "alone")
    assert stacked.env.num_worlds == 2 * alone.env.num_worlds
    for _ in range(2):
        stacked.train_iteration(), alone.train_iteration()
    assert_same(stacked.state_dicts()[1], alone.state_dicts()[0])


def test_resumed_stacked_seeds_continue_as_uninterrupted_ones(tmp_path):
    cfg = toy_config(steps=2560 * 7)
    full = Trainer(cfg, tmp_path / "full", env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]), seeds=[0, 1])
    full.run()
    first = Trainer(toy_config(steps=2560 * 4), tmp_path / "group", env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]),
                    seeds=[0, 1])
    first.run()  # stops mid-epoch (3 iterations per epoch)
    resumed = Trainer.resume(tmp_path / "group", {"steps": cfg.steps}, env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]))
    assert resumed.seeds == [0, 1] and resumed.iteration == 4
    resumed.run()
    for seed in (0, 1):
        assert_same(checkpoint(tmp_path / "group" / f"seed{seed}"), checkpoint(tmp_path / "full" / f"seed{seed}"))
        assert history(tmp_path / "group" / f"seed{seed}") == history(tmp_path / "full" / f"seed{seed}")


def test_stacked_weights_keep_gradients_and_moments_in_their_transposed_layout(tmp_path):
    """A stacked weight `[S, out, in]` is stored transposed: the product's gradient comes out in its
    layout and is kept (the gradient is not a copy), and Adam's moments share the layout, also after a
    resume from checkpoints saved contiguous, which the fused kernel's lists need."""
    cfg = toy_config(steps=2560 * 2)
    first = Trainer(cfg, tmp_path / "group", env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]), seeds=[0, 1])
    first.run()
    resumed = Trainer.resume(tmp_path / "group", {"steps": 2560 * 3}, env=ToyEnv(2 * cfg.num_worlds, seed=[0, 1]))
    resumed.run()
    for trainer in (first, resumed):
        weights = [p for p in trainer.ppo.params if p.dim() == 3]
        assert weights and all(p.mT.is_contiguous() and not p.is_contiguous() for p in weights)
        for p in trainer.ppo.params:
            assert p.grad.stride() == p.stride()
            assert all(v.stride() == p.stride() for k, v in trainer.ppo.optimizer.state[p].items() if k != "step")


def test_the_seed_gradient_clip_is_clip_grad_norm_of_each_seed_alone():
    """Each seed's norm over its own rows of every parameter, against `clip_grad_norm_` on that
    seed's gradients alone. The sums run in another order (a norm per row of `[S, n]` against
    `torch._foreach_norm` of each tensor): to float32 rounding, and on the CPU bit for bit."""
    g = torch.Generator().manual_seed(0)
    shapes = [(2, 7, 5), (2, 7), (2, 1000)]
    params = [torch.zeros(shape, requires_grad=True) for shape in shapes]
    params.append(torch.zeros(2, 5, 7).mT.requires_grad_())  # a stacked weight's layout, and its gradient's
    scales = torch.tensor([0.01, 50.0])  # seed 0 under the limit, seed 1 clipped
    for p in params:
        p.grad = torch.randn(p.mT.shape, generator=g).mT if p.dim() == 3 and not p.is_contiguous() \
            else torch.randn(p.shape, generator=g)
        p.grad *= scales.view(-1, *[1] * (p.dim() - 1))
    alone = [[p.grad[s].clone() for p in params] for s in range(2)]
    norms = clip_grad_norms(params, 0.5, seeds=2)
    for s in range(2):
        ones = [torch.zeros_like(grad, requires_grad=True) for grad in alone[s]]
        for p, grad in zip(ones, alone[s]):
            p.grad = grad
        norm = torch.nn.utils.clip_grad_norm_(ones, 0.5)
        torch.testing.assert_close(norms[s], norm, rtol=1e-6, atol=0)
        for p, q in zip(params, ones):
            torch.testing.assert_close(p.grad[s], q.grad, rtol=1e-6, atol=0)
    assert norms[0] < 0.5 < norms[1]


def test_a_save_killed_between_its_renames_is_finished_on_resume(tmp_path):
    """Seeds' checkpoints are written all, then renamed all: a kill between two renames leaves the
    seeds behind with their complete temporary files, which the resume takes; seeds at other
    iterations without them are refused, with what to do."""
    paths = [tmp_path / f"seed{s}" / "checkpoint.pt" for s in (0, 1)]
    for path in paths:
        path.parent.mkdir()
    state = load_checkpoint(Path(__file__).parent / "fixtures" / "run-v1" / "checkpoint.pt")
    save_checkpoints(paths, [{**state, "iteration": 3}] * 2)
    save_checkpoints(paths[:1], [{**state, "iteration": 4}])
    with pytest.raises(CheckpointError, match=r"different iterations .* resume each seed's run directory on its own"):
        load_checkpoints(paths)
    torch.save({"format": "mocha-torch-checkpoint", "format_version": 2, **state, "iteration": 4},
               paths[1].with_name("checkpoint.pt.tmp"))  # the rename the kill prevented
    assert [s["iteration"] for s in load_checkpoints(paths)] == [4, 4]
    assert load_checkpoint(paths[1])["iteration"] == 4 and not paths[1].with_name("checkpoint.pt.tmp").exists()


def quiet(argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(argv)
    return out.getvalue()


def test_the_cli_trains_resumes_and_evaluates_seeds_as_lone_runs(tmp_path):
    """The real cheetah with its quick evaluation: seed 1 of `--seeds 0 1` is `--seed 1` alone,
    evaluations and checkpoint included; `--resume RUN` continues every seed; a seed's run
    directory loads, searches and exports as a lone run's."""
    options = [*TINY_OPTIONS, "--eval-every", "1", "--eval-steps", "10", "--steps", str(2 * TINY_STEPS)]
    main(["train", "cheetah", *options, "--seeds", "0", "1", "--run-dir", str(tmp_path / "group")])
    alone = quiet(["train", "cheetah", *options, "--seed", "1", "--run-dir", str(tmp_path / "alone")])
    rows = history(tmp_path / "group" / "seed1")
    assert rows == history(tmp_path / "alone")
    assert any("eval/hypervolume" in row for row in rows)
    assert_same(checkpoint(tmp_path / "group" / "seed1"), checkpoint(tmp_path / "alone"))
    out = quiet(["train", "cheetah", "--resume", str(tmp_path / "group"), "--steps", str(3 * TINY_STEPS)])
    for seed in (0, 1):
        assert f"resuming {tmp_path / 'group' / f'seed{seed}'} at iteration 2" in out
        assert history(tmp_path / "group" / f"seed{seed}")[-1]["iteration"] == 3
    startup = [line for printed in (out, alone) for line in printed.splitlines() if line.startswith("mdh on cheetah")]
    assert len(startup) == 2 and "2 seeds (0, 1) as one batch, 2 x 16 worlds" in startup[0], startup
    assert "seeds" not in startup[1] and ": 16 worlds" in startup[1]
    assert all(f"seed {seed} iteration 3: eval hypervolume" in out for seed in (0, 1))
    assert "\niteration 2: eval hypervolume" in alone and "seed 1 iteration" not in alone
    seed1 = tmp_path / "group" / "seed1"
    run = load_run(seed1)
    assert run.iteration == 3 and run.config.seed == 1 and run.policy.seeds is None
    quiet(["pareto", str(seed1), "--pop-size", "3", "--generations", "1", "--eval-points", "3", "--steps", "2"])
    assert (seed1 / "pareto" / "summary.json").is_file()
    printed = quiet(["export", str(seed1), "--design", D6, "--tradeoff", W3, "--trials", "1", "--steps", "5",
                     "-o", str(tmp_path / "bundle")])
    assert "policy.onnx" in printed and json.loads((tmp_path / "bundle" / "bundle.json").read_text())["source"][
        "iteration"] == 3


@pytest.mark.parametrize("extra, message", [
    (["--seeds", "0", "1", "--seed", "2"], "either --seed N (one run) or --seeds"),
    (["--seeds", "1", "1"], "distinct non-negative integers"),
    (["--seeds", "0", "-1"], "distinct non-negative integers"),
], ids=["seed-and-seeds", "repeated", "negative"])
def test_bad_seed_options_are_refused_before_any_work(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "cheetah", *TINY_OPTIONS, *extra, "--run-dir", str(tmp_path / "run")])
    assert message in str(exit_info.value)
    assert not (tmp_path / "run").exists()


def test_resume_with_seeds_or_of_an_empty_folder_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="--seeds cannot be given with it"):
        main(["train", "cheetah", "--resume", str(tmp_path), "--seeds", "0", "1"])
    with pytest.raises(SystemExit, match="checkpoint"):
        main(["train", "cheetah", "--resume", str(tmp_path)])


def start_training(run: Path, *options: str) -> subprocess.Popen:
    """A tiny cheetah training of (nearly) unbounded steps, in a process of its own."""
    return subprocess.Popen(_train_command(run, *TINY_OPTIONS, "--steps", str(1000 * TINY_STEPS), *options),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_kill_9_then_resume_continues_every_seed_from_their_last_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    process = start_training(run, "--seeds", "0", "1")
    _wait_for_iteration(process, run / "seed1" / "checkpoint.pt", at_least=2)
    process.send_signal(signal.SIGKILL)
    assert process.wait(timeout=30) == -signal.SIGKILL
    process.stdout.close()
    at = max(load_checkpoint(run / f"seed{seed}" / "checkpoint.pt")["iteration"] for seed in (0, 1))
    target = at + 2
    main(["train", "cheetah", "--resume", str(run), "--steps", str(target * TINY_STEPS), "--progress", "false"])
    printed = capsys.readouterr().out
    for seed in (0, 1):  # together, from one iteration (a kill between two renames: the save finished)
        assert f"resuming {run / f'seed{seed}'} at iteration {at} " in printed
        assert load_checkpoint(run / f"seed{seed}" / "checkpoint.pt")["iteration"] == target
        rows = [json.loads(line) for line in (run / f"seed{seed}" / "history.jsonl").read_text().splitlines()]
        assert [r["iteration"] for r in rows][-(target - at):] == list(range(at + 1, target + 1))


def test_sigterm_checkpoints_every_seed_after_the_same_iteration(tmp_path):
    run = tmp_path / "run"
    process = start_training(run, "--seeds", "3", "5")
    _wait_for_iteration(process, run / "seed5" / "checkpoint.pt", at_least=1)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 0, output
    assert output.count("received SIGTERM") == 1  # one request for both seeds
    iterations = {load_checkpoint(run / f"seed{seed}" / "checkpoint.pt")["iteration"] for seed in (3, 5)}
    assert len(iterations) == 1 and iterations.pop() < 1000
