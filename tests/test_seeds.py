"""Several seeds in one process (`train --seeds`): each run is the lone run of its seed, resumes
as one, and bad combinations of options are refused."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

from mocha_torch.cli import main  # noqa: E402
from mocha_torch.runner import Trainer  # noqa: E402
from mocha_torch.runner.seeds import resume_seeds, start_seeds, train_seeds  # noqa: E402
from mocha_torch.runner.checkpoint import load_checkpoint  # noqa: E402
from test_reliability import TINY_OPTIONS, TINY_STEPS, _train_command, _wait_for_iteration  # noqa: E402
from test_training import toy_config  # noqa: E402
from toy_env import ToyEnv  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py

TIMINGS = ("charts/env_steps_per_s", "charts/collect_s", "charts/learn_s", "charts/wall_s")
MEMORY = "health/host_rss_gib"  # the process's, shared by runs side by side


def toy_env(cfg):
    return ToyEnv(cfg.num_worlds, seed=cfg.seed)


def history(run_dir: Path) -> list[dict]:
    rows = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines()]
    return [{k: v for k, v in row.items() if k not in TIMINGS and k != MEMORY} for row in rows]


def assert_same_networks(a: Trainer, b: Trainer) -> None:
    for x, y in zip(a.ppo.params, b.ppo.params):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    torch.testing.assert_close(a.policy.normalizer.mean, b.policy.normalizer.mean, rtol=0, atol=0)


def test_a_seed_trained_beside_another_is_its_lone_run(tmp_path):
    cfg = toy_config(steps=2560 * 4)
    group = start_seeds(cfg, [0, 1], tmp_path / "group", make_env=toy_env)
    train_seeds(group)
    alone = Trainer(toy_config(steps=cfg.steps, seed=1), tmp_path / "alone", env=toy_env(toy_config(seed=1)))
    alone.run()
    assert history(tmp_path / "group" / "seed1") == history(tmp_path / "alone")
    assert_same_networks(group[1], alone)
    assert history(tmp_path / "group" / "seed0") != history(tmp_path / "alone")  # seeds differ, so this can fail
    assert json.loads((tmp_path / "group" / "seed1" / "config.json").read_text())["seed"] == 1


def test_resumed_seeds_continue_as_lone_runs(tmp_path):
    first = start_seeds(toy_config(steps=2560 * 4), [0, 1], tmp_path / "group", make_env=toy_env)
    train_seeds(first)  # stops mid-epoch (3 iterations per epoch)
    resumed = resume_seeds(tmp_path / "group", {"steps": 2560 * 7}, make_env=toy_env)
    assert [t.iteration for t in resumed] == [4, 4]
    train_seeds(resumed)
    for seed, trainer in zip((0, 1), resumed):
        cfg = toy_config(steps=2560 * 7, seed=seed)
        alone = Trainer(cfg, tmp_path / f"alone{seed}", env=toy_env(cfg))
        alone.run()
        assert_same_networks(trainer, alone)
        assert history(tmp_path / "group" / f"seed{seed}") == history(tmp_path / f"alone{seed}")


def test_the_cli_trains_resumes_and_evaluates_seeds_as_lone_runs(tmp_path, capsys):
    """The real cheetah with its quick evaluation: seed 1 of `--seeds 0 1` is `--seed 1` alone,
    evaluations included, and `--resume RUN` continues every seed."""
    options = [*TINY_OPTIONS, "--eval-every", "1", "--eval-steps", "10", "--steps", str(2 * TINY_STEPS)]
    main(["train", "cheetah", *options, "--seeds", "0", "1", "--run-dir", str(tmp_path / "group")])
    main(["train", "cheetah", *options, "--seed", "1", "--run-dir", str(tmp_path / "alone")])
    rows = history(tmp_path / "group" / "seed1")
    assert rows == history(tmp_path / "alone")
    assert any("eval/hypervolume" in row for row in rows)
    main(["train", "cheetah", "--resume", str(tmp_path / "group"), "--steps", str(3 * TINY_STEPS)])
    out = capsys.readouterr().out
    for seed in (0, 1):
        assert f"resuming {tmp_path / 'group' / f'seed{seed}'} at iteration 2" in out
        assert history(tmp_path / "group" / f"seed{seed}")[-1]["iteration"] == 3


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


def test_kill_9_then_resume_continues_every_seed_from_its_last_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    process = start_training(run, "--seeds", "0", "1")
    _wait_for_iteration(process, run / "seed1" / "checkpoint.pt", at_least=2)
    process.send_signal(signal.SIGKILL)
    assert process.wait(timeout=30) == -signal.SIGKILL
    process.stdout.close()
    killed_at = {seed: load_checkpoint(run / f"seed{seed}" / "checkpoint.pt")["iteration"] for seed in (0, 1)}
    target = max(killed_at.values()) + 2
    main(["train", "cheetah", "--resume", str(run), "--steps", str(target * TINY_STEPS), "--progress", "false"])
    printed = capsys.readouterr().out
    for seed, at in killed_at.items():  # each from its own checkpoint (the kill may fall between them)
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
    assert output.count("received SIGTERM") == 1  # one request for both runs
    iterations = {load_checkpoint(run / f"seed{seed}" / "checkpoint.pt")["iteration"] for seed in (3, 5)}
    assert len(iterations) == 1 and iterations.pop() < 1000


def test_several_seeds_refuse_both_cuda_graphs_before_building_anything(tmp_path):
    """Two seeds with both CUDA graphs failed on the GPU with an illegal memory access: refused
    with the fix before any run is built; one seed, or either graph alone, is accepted."""
    from mocha_torch.runner.seeds import check_graphs

    both = toy_config(device="cuda", **{"speed.collect_cuda_graph": True, "speed.update_cuda_graph": True})
    with pytest.raises(ValueError, match="cannot use both speed.collect_cuda_graph and speed.update_cuda_graph"):
        start_seeds(both, [0, 1], tmp_path / "runs")
    assert not (tmp_path / "runs").exists()
    check_graphs(both, 1)
    check_graphs(toy_config(device="cuda", **{"speed.collect_cuda_graph": True}), 2)
