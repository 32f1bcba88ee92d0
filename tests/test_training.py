"""Training end to end: learning on a tiny pure-torch env, exact resume, checkpoints, the MDMLP."""

import dataclasses
import json

import pytest
import torch

from mocha_torch.runner import Trainer, load_run
from mocha_torch.runner.checkpoint import CheckpointError, load_checkpoint
from mocha_torch.runner.options import build_config
from mocha_torch.runner.presets import resolve
from mocha_torch.runner.rollout import RolloutCollector
from toy_env import SMALL_RECIPE, ToyEnv


def toy_config(**overrides):
    base = {
        **SMALL_RECIPE,
        "robot": "walker",  # two objectives, like the toy env; the toy env replaces its simulation
        "device": "cpu", "designs": 4, "tradeoffs": 4, "trials": 8, "unroll": 20, "epoch_iterations": 3,
        "steps": 2560 * 60, "eval_every": 0, "progress": False, "checkpoint_every": 1000,
        "network.encoder_hidden": (64, 64), "network.embedding_dim": 16, "network.base_hidden": (32, 32),
        "network.mlp_widths": (),
        "ppo.gamma": 0.9, "ppo.learning_rate": 3e-3, "ppo.entropy_coef": 0.001, "ppo.minibatches": 4,
    }
    return build_config({**base, **overrides})


def toy_trainer(tmp_path, **overrides):
    cfg = toy_config(**overrides)
    return Trainer(cfg, tmp_path / "run", env=ToyEnv(cfg.num_worlds, seed=cfg.seed))


pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py


def policy_speed(run, tradeoff, design):
    """Deterministic toy-env distance per step of the policy H(w, d) over an episode."""
    policy = run.policy(tradeoff, design)
    env = ToyEnv(1)
    env.set_designs(torch.tensor([design]))
    obs = env.reset()
    for _ in range(env.episode_length - 1):
        obs, *_ = env.step(policy(obs))
    return env.x[0].item() / (env.episode_length - 1)


BF16_FUSED_ADAM = {"speed.bf16": True, "speed.fused_adam": True, "network.embedding_dim": 32}
LEARNING_ITERATIONS, CHECK_EVERY = 120, 20
"""At most 120 iterations, the policy checked every 20 (training resumed in between, which is
exact: test_resumed_run_equals_uninterrupted_run); the test ends at the first check it passes.
The authors' LeCun-initialised encoders start the task embedding 2.4x smaller than He's did (rms
0.15 against 0.37 at these sizes), so the context-dependent part ``W f`` of the generated weights
grows about 5x slower at first; at 60 iterations, enough under He, the MDH learned at 4 of seeds
0 to 5, at 120 at all six (docs/training.md). The checks passed first at 40 iterations (MDH, seed 0),
20 (MDMLP, seed 0) and 20 (bf16, seed 1)."""


def learned(run) -> tuple[bool, dict[str, float]]:
    """Whether `run`'s policy learned the trade-off and the design on the toy env, and its numbers."""
    design = [1 / 3, 0.5]  # top speed 0.5
    run_corner, energy_corner = policy_speed(run, [1, 0], design), policy_speed(run, [0, 1], design)
    # Same observation, two designs: the run-corner policy heads for each design's top speed.
    obs = torch.tensor([[0.0, 0.5]])
    slow, fast = (run.policy([1, 0], [d0, 0.5])(obs).item() for d0 in (0.0, 1.0))  # best 0.3 and 0.9
    numbers = {"iteration": run.iteration, "run_corner": run_corner, "energy_corner": energy_corner,
               "slow": slow, "fast": fast}
    return run_corner > 0.35 and abs(energy_corner) < 0.1 and fast - slow > 0.2, numbers


@pytest.mark.parametrize("arch, fast", [("mdh", {}), ("mlp", {}), ("mdh", {**BF16_FUSED_ADAM, "seed": 1})],
                         ids=["mdh", "mlp", "mdh-bf16-fused-adam"])
def test_training_learns_the_tradeoff_and_the_design(tmp_path, arch, fast):
    # bf16 with a 32-unit embedding: with this toy's 16 units it learned at 1 of seeds 0 to 3
    # (at seed 0 every unit died), with 32 at all four, and with the encoder and head as batched
    # products (stacked seeds) at seeds 1 to 3: at seed 0 it learned both corners but not the
    # design's top speed at d = 1 (docs/performance.md).
    trainer = toy_trainer(tmp_path, arch=arch, steps=2560 * CHECK_EVERY, **fast)
    assert trainer.policy.actor.hidden_dtype == (torch.bfloat16 if fast else torch.float32)
    trainer.run()
    while not (result := learned(load_run(tmp_path / "run")))[0] and trainer.iteration < LEARNING_ITERATIONS:
        cfg = trainer.cfg
        trainer = Trainer.resume(tmp_path / "run", {"steps": cfg.steps + 2560 * CHECK_EVERY},
                                 env=ToyEnv(cfg.num_worlds, seed=cfg.seed))
        trainer.run()
    assert result[0], result[1]


def test_resumed_run_equals_uninterrupted_run(tmp_path):
    full = toy_trainer(tmp_path / "a", steps=2560 * 7)
    full.run()
    first = toy_trainer(tmp_path / "b", steps=2560 * 4)  # stops mid-epoch (3 iterations per epoch)
    first.run()
    cfg = toy_config(steps=2560 * 7)
    resumed = Trainer.resume(tmp_path / "b" / "run", overrides={"steps": cfg.steps}, env=ToyEnv(cfg.num_worlds))
    assert resumed.iteration == 4
    resumed.run()
    for a, b in zip(full.ppo.params, resumed.ppo.params):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    torch.testing.assert_close(full.policy.normalizer.mean, resumed.policy.normalizer.mean, rtol=0, atol=0)
    # each start records where it ran, so a run resumed on another machine names both
    starts = [json.loads(line) for line in (tmp_path / "b" / "run" / "system.jsonl").read_text().splitlines()]
    assert [row["iteration"] for row in starts] == [0, 4]
    assert starts[0]["device"] and starts[0]["torch"] == torch.__version__ and starts[0]["processes"] == 1


def test_checkpoint_contents_and_config_file(tmp_path):
    trainer = toy_trainer(tmp_path, steps=2560 * 2)
    trainer.run()
    state = load_checkpoint(tmp_path / "run" / "checkpoint.pt", robot="walker", arch="mdh")
    assert state["iteration"] == 2 and state["env_steps"] == 2 * 2560
    assert {"actor", "critic", "optimizer", "generator"} <= set(state["ppo"])
    assert state["ppo"]["optimizer"]["param_groups"][0]["lr"] == pytest.approx(3e-3)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["ppo"]["learning_rate"] == 3e-3 and saved["designs"] == 4
    assert (tmp_path / "run" / "tensorboard").is_dir()
    rows = (tmp_path / "run" / "history.jsonl").read_text().splitlines()
    assert len(rows) == 2 and json.loads(rows[-1])["iteration"] == 2
    rss = [json.loads(row)["health/host_rss_gib"] for row in rows]  # each iteration's memory, to see it stay flat
    assert all(0.01 < gib < 64 for gib in rss), rss
    assert (tmp_path / "run" / "curves.png").stat().st_size > 1000
    with pytest.raises(CheckpointError, match="arch='mdh', not 'mlp'"):
        load_checkpoint(tmp_path / "run" / "checkpoint.pt", arch="mlp")


def test_the_defaults_are_mochas_recipe_and_presets_sit_below_files_and_options():
    """The paper preset (the defaults, with TF32 products) holds the authors' training configs (docs/fidelity.md)."""
    for robot in ("cheetah", "walker"):
        cfg = resolve(robot, None, {}, {}, cuda_available=True)
        ppo = cfg.ppo
        assert cfg.device == "cuda" and cfg.num_worlds == 4096 and (cfg.designs, cfg.tradeoffs, cfg.trials) == (8, 16, 32)
        assert (cfg.unroll, cfg.unrolls, cfg.steps_per_iteration) == (20, 2, 163_840)
        assert (cfg.epoch_iterations, cfg.warmup_epochs) == (69, 28)  # 4 redraws per 276-iteration epoch, 7 epochs
        assert (ppo.learning_rate, ppo.clip, ppo.gamma, ppo.gae_lambda, ppo.entropy_coef) == (5e-6, 0.2, 0.98, 0.95, 0.01)
        assert (ppo.epochs, ppo.minibatches, ppo.minibatch_mode, ppo.value_coef) == (4, 8, "stratified", 0.25)
        assert (cfg.mocha_eval_designs, cfg.mocha_eval_tradeoffs, cfg.mocha_eval_trials) == (16, 16, 4)
        assert dataclasses.asdict(cfg.speed) == {f.name: f.name == "tf32" for f in dataclasses.fields(cfg.speed)}
    fast = resolve("walker", "paper-fast", {"ppo.minibatches": 4}, {}, cuda_available=False)
    assert dataclasses.asdict(fast.speed) == {"tf32": True, "bf16": False, "collect_cuda_graph": True,  # JAX's DEFAULT
                                              "collect_compile": True, "update_cuda_graph": True,
                                              "update_compile": True, "fused_adam": True}
    assert fast.device == "cuda"  # a preset named decides, not the machine
    assert fast.ppo.minibatches == 4 and fast.ppo.learning_rate == 5e-6  # the file's field over the recipe
    assert not resolve("walker", "paper-fast", {}, {"speed.update_compile": False},
                       cuda_available=False).speed.update_compile  # options win
    plain = resolve("walker", None, {}, {}, cuda_available=False)
    assert plain.device == "cpu" and plain.num_worlds == 64 and not any(dataclasses.astuple(plain.speed))


def test_weights_are_generated_once_per_rollout(tmp_path, monkeypatch):
    trainer = toy_trainer(tmp_path, steps=2560)
    calls = []
    original = trainer.policy.actor.make_params
    monkeypatch.setattr(trainer.policy.actor, "make_params", lambda ctx: calls.append(ctx.shape[0]) or original(ctx))
    trainer.train_iteration()
    cfg = trainer.cfg
    G = cfg.designs * cfg.tradeoffs
    # one rollout over all G contexts, then one per minibatch of the update, never per step
    assert calls == [G] + [G // cfg.ppo.minibatches] * (cfg.ppo.epochs * cfg.ppo.minibatches)


@pytest.mark.parametrize("recompute", ["minibatch", "update"])
def test_compiled_collection_matches_plain(tmp_path, recompute):
    """`speed.collect_compile`: the rollout's acting, its storage and tally writes (and, where the
    update takes the rollout's values, their one pass) through torch.compile give the plain
    rollout's storage and statistics, iteration after iteration. Each iteration starts both
    trainers from the plain one's state: updates turn float reordering of 1e-6 into differences
    of order 1 within three iterations (Adam's steps on gradients near zero follow the sign of
    the noise: with adam_eps 1e-4 instead of 1e-8 the difference stayed at 4e-3), which says
    nothing about the compiled rollout."""
    from torch._dynamo.eval_frame import _debug_get_cache_entry_list

    torch._dynamo.reset()  # so that the compiled code checked below is this test's
    one_layer = {"network.encoder_hidden": (16,), "network.base_hidden": (16,)}  # fewer kernels to compile
    trainers = [toy_trainer(tmp_path / str(c), **{"speed.collect_compile": c, "ppo.recompute": recompute}, **one_layer)
                for c in (False, True)]
    steps = [RolloutCollector._act_step, RolloutCollector._record_step]
    if recompute == "update":
        steps.append(RolloutCollector._values_step)
    for _ in range(3):
        stats = [trainer.train_iteration() for trainer in trainers]
        (plain, compiled) = (trainer.collector.storage for trainer in trainers)
        for name in ("obs", "raw_obs", "final_obs", "u", "log_prob", "values", "rewards", "next_values"):
            torch.testing.assert_close(getattr(plain, name), getattr(compiled, name), rtol=1e-4, atol=1e-4)  # float reordering
        for name in ("terminated", "truncated", "valid"):
            assert torch.equal(getattr(plain, name), getattr(compiled, name))
        for key in ("episode_return", "reward_per_step", "episodes"):
            torch.testing.assert_close(stats[0][key], stats[1][key], rtol=1e-4, atol=1e-4, equal_nan=True)
        trainers[1].load_state_dicts(trainers[0].state_dicts())
    assert stats[0]["episodes"] > 0  # episodes ended, so the tallies were exercised
    for step in steps:  # each one compiled
        assert _debug_get_cache_entry_list(step.__code__), step.__name__
