"""Data-parallel training over several processes (gloo on the CPU, 2 ranks).

The multi-rank scenarios run in one pair of ranks started once for the module with
torch.multiprocessing on a free port (starting a rank, imports included, costs seconds). The
ranks join the group through `distributed.setup()` (the torchrun path: RANK, WORLD_SIZE,
LOCAL_RANK, MASTER_ADDR, MASTER_PORT), run every scenario in turn, each writing what it found
under its own folder, and each test compares that with one process doing the same work.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import time
from datetime import timedelta
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from mocha_torch.algorithm import MOPPO, PPOConfig, RolloutStorage, context_grid
from mocha_torch.algorithm import sample_designs, sample_tradeoffs
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.networks.stacked import in_memory_order
from mocha_torch.algorithm.sampling import world_contexts
from mocha_torch.networks import NetworkSizes, build_actor_critic
from mocha_torch.policy import ContextPolicy
from mocha_torch.runner import Trainer
from mocha_torch.runner import distributed
from mocha_torch.runner.checkpoint import load_checkpoint
from mocha_torch.runner.options import build_config
from mocha_torch.runner.distributed import Distributed, check_split, rank_seed
from mocha_torch.runner.trainer import epoch_grid
from mocha_torch.networks.stacked import seed_state
from tiny_run import assert_same, checkpoint, history
from toy_env import SMALL_RECIPE, ToyEnv, fake_rollout

RANKS = 2
TIMEOUT_S = 180  # for all scenarios together; a hung collective fails the tests instead of hanging the suite


# --- spawning ranks ----------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank_main(rank: int, fn, world_size: int, port: int, args: tuple) -> None:
    """One rank: torchrun's environment variables, `distributed.setup()`, `fn`, teardown."""
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world_size),
                      LOCAL_RANK=str(rank), LOCAL_WORLD_SIZE=str(world_size))
    torch.set_num_threads(1)
    dist = distributed.setup(timeout=timedelta(seconds=60))
    try:
        assert (dist.rank, dist.world_size, dist.enabled) == (rank, world_size, True)
        fn(dist, *args)
    finally:
        distributed.teardown()


def run_ranks(fn, *args, world_size: int = RANKS) -> None:
    """Run `fn(dist, *args)` on `world_size` spawned ranks; fail (and kill them) on error or timeout."""
    context = mp.start_processes(_rank_main, args=(fn, world_size, _free_port(), args), nprocs=world_size,
                                 join=False, start_method="spawn")
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while not context.join(timeout=1.0):  # raises if a rank failed (and stops the others)
            if time.monotonic() > deadline:
                pytest.fail(f"{world_size} ranks did not finish within {TIMEOUT_S} s (a hung collective?)")
    finally:
        for process in context.processes:
            if process.is_alive():
                process.kill()


def _all_scenarios(dist: Distributed, out: Path) -> None:
    for name, (fn, args) in SCENARIOS.items():
        (out / name).mkdir(parents=True, exist_ok=True)
        fn(dist, *args, out / name)


@pytest.fixture(scope="module")
def ranks_out(tmp_path_factory) -> Path:
    """The folder where the 2-rank scenarios (SCENARIOS, below) wrote their results."""
    out = tmp_path_factory.mktemp("ranks")
    run_ranks(_all_scenarios, out)
    return out


pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py


# --- gradients: two ranks with half the worlds each = one process with all of them ---

OBS, ACT, N_OBJ, DESIGN = 5, 3, 2, 4
M, K, C, T = 4, 3, 2, 6
G, N = M * K, M * K * C
SMALL = NetworkSizes(encoder_hidden=(32, 32), embedding_dim=8, base_hidden=(16, 16), mlp_widths=(), mlp_hidden_layers=2)
# The entropy term is Brax's estimate at a fresh sample, which one process and two ranks draw
# differently; without it the loss is a deterministic function of the data.
NO_ENTROPY = PPOConfig(entropy_coef=0.0, minibatches=1, epochs=2, learning_rate=1e-3, minibatch_mode="contexts")


def make_algo(designs: int, reduce_gradients=None, arch: str = "mdh") -> MOPPO:
    torch.manual_seed(0)
    actor, critic = build_actor_critic(arch, OBS, ACT, N_OBJ, DESIGN, SMALL)
    return MOPPO(ContextPolicy(actor, N_OBJ), critic, NO_ENTROPY, designs, K, C, "cpu",
                 reduce_gradients=reduce_gradients)


def fixed_batch(arch: str) -> tuple[torch.Tensor, RolloutStorage]:
    """The same contexts [G, ctx] and rollout of all N worlds in every process."""
    contexts = context_grid(sample_designs(M, DESIGN, seed=0), sample_tradeoffs(K, N_OBJ, torch.Generator().manual_seed(0)))
    storage = fake_rollout(make_algo(M, arch=arch), contexts, T, OBS, ACT, seed=1)
    return contexts, storage


def worlds_of(storage: RolloutStorage, start: int, stop: int) -> RolloutStorage:
    """A storage holding worlds `start:stop` of `storage`."""
    part = RolloutStorage(T, stop - start, OBS, ACT, N_OBJ, "cpu")
    for name in ("obs", "raw_obs", "final_obs", "u", "log_prob", "values", "rewards", "next_values", "terminated",
                 "truncated", "valid"):
        getattr(part, name).copy_(getattr(storage, name)[:, start:stop])
    return part


def gradient_and_update(algo: MOPPO, contexts: torch.Tensor, storage: RolloutStorage) -> dict[str, list]:
    """The (reduced) loss gradient over all of `algo`'s contexts, then the weights after `update`."""
    batch = algo.prepare(storage, contexts)
    loss, _ = algo.minibatch_loss(algo.layout.select(batch, torch.arange(algo.G)), algo.entropy_noise(batch.u.shape))
    loss.loss.sum().backward()  # [1]: one seed's
    if algo.reduce_gradients is not None:
        algo.reduce_gradients(algo.params)
    grads = [p.grad.clone() for p in algo.params]
    algo.optimizer.zero_grad(set_to_none=True)
    algo.update(storage, contexts)
    return {"grads": grads, "params": [p.detach().clone() for p in algo.params]}


def _gradient_rank(dist: Distributed, arch: str, out: Path) -> None:
    contexts, storage = fixed_batch(arch)
    n, g = N // dist.world_size, G // dist.world_size  # whole design groups: worlds and contexts of this rank
    algo = make_algo(M // dist.world_size, dist.average_gradients, arch)
    mine = gradient_and_update(algo, contexts[dist.rank * g:(dist.rank + 1) * g],
                               worlds_of(storage, dist.rank * n, (dist.rank + 1) * n))
    torch.save(mine, out / f"rank{dist.rank}.pt")


@pytest.mark.parametrize("arch", ["mdh", "mlp"])
def test_two_ranks_average_to_the_single_process_gradient(ranks_out, arch):
    out = ranks_out / f"gradient-{arch}"
    contexts, storage = fixed_batch(arch)
    single = gradient_and_update(make_algo(M, arch=arch), contexts, storage)
    ranks = [torch.load(out / f"rank{r}.pt") for r in range(RANKS)]
    for name in ("grads", "params"):
        for a, b in zip(ranks[0][name], ranks[1][name]):  # the same on every rank, bit for bit
            torch.testing.assert_close(a, b, rtol=0, atol=0)
    for mine, ref in zip(ranks[0]["grads"], single["grads"]):
        torch.testing.assert_close(mine, ref, rtol=1e-5, atol=1e-7)
    for mine, ref in zip(ranks[0]["params"], single["params"]):  # two Adam steps, gradients averaged before the clip
        torch.testing.assert_close(mine, ref, rtol=1e-5, atol=1e-6)


# --- the observation normaliser over every rank's rows ---------------------------------


def normaliser_data() -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Three updates of rows [T, 8, 3] with masks; masked rows hold NaN. In the third, rank 1's
    half (worlds 4:8) is masked out entirely."""
    g = torch.Generator().manual_seed(3)
    updates = []
    for i in range(3):
        x = 2.0 + 3.0 * torch.randn(5, 8, 3, generator=g, dtype=torch.float64) * (i + 1)
        mask = torch.rand(5, 8, generator=g) > 0.3
        if i == 2:
            mask[:, 4:] = False
        x[~mask] = float("nan")
        updates.append((x.float(), mask))
    return updates


def _normaliser_rank(dist: Distributed, out: Path) -> None:
    normalizer = RunningMeanStd(3)
    for x, mask in normaliser_data():
        dist.update_normalizer(normalizer, dist.slice_worlds(x.transpose(0, 1)).transpose(0, 1),
                               dist.slice_worlds(mask.T).T)
    torch.save(normalizer.state_dict(), out / f"rank{dist.rank}.pt")


def test_normaliser_statistics_over_ranks_equal_the_union(ranks_out):
    out = ranks_out / "normaliser"
    single = RunningMeanStd(3)
    for x, mask in normaliser_data():
        single.update(x, mask)
    ranks = [torch.load(out / f"rank{r}.pt") for r in range(RANKS)]
    for name in ("mean", "var", "count"):
        torch.testing.assert_close(ranks[0][name], ranks[1][name], rtol=0, atol=0)
        torch.testing.assert_close(ranks[0][name], single.state_dict()[name], rtol=1e-12, atol=1e-12)


# --- training on the toy env, checkpoints and resume -----------------------------------


def toy_config(**overrides):
    base = {
        **SMALL_RECIPE,
        "robot": "walker", "device": "cpu", "designs": 4, "tradeoffs": 4, "trials": 8, "unroll": 20,
        "epoch_iterations": 3, "steps": 2560 * 15, "eval_every": 0, "progress": False, "checkpoint_every": 10,
        "network.encoder_hidden": (64, 64), "network.embedding_dim": 16, "network.base_hidden": (32, 32),
        "network.mlp_widths": (),
        "ppo.gamma": 0.9, "ppo.learning_rate": 3e-3, "ppo.entropy_coef": 0.001, "ppo.minibatches": 4,
    }
    return build_config({**base, **overrides})


def rank_env(cfg, dist: Distributed, seeds: list[int] | None = None) -> ToyEnv:
    """This rank's ToyEnv: its share of the worlds of each of `seeds` (default: `cfg.seed` alone),
    each seed's with this rank's own reset-noise stream of that seed."""
    seeds = [cfg.seed] if seeds is None else seeds
    return ToyEnv(len(seeds) * cfg.num_worlds // dist.world_size, seed=[rank_seed(s, dist.rank) for s in seeds])


def run_speed(params: dict, cfg) -> float:
    """Deterministic toy-env distance per step at the run corner, design [1/3, 0.5] (best 0.5)."""
    actor, _ = build_actor_critic(cfg.arch, 2, 1, 2, 2, cfg.network)
    actor.load_state_dict(params["actor"])
    normalizer = RunningMeanStd(2)
    normalizer.load_state_dict(params["normalizer"])
    policy = ContextPolicy(actor, 2, normalizer)([1.0, 0.0], [1 / 3, 0.5])
    env = ToyEnv(1)
    env.set_designs(torch.tensor([[1 / 3, 0.5]]))
    obs = env.reset()
    for _ in range(env.episode_length - 1):
        obs, *_ = env.step(policy(obs))
    return env.x[0].item() / (env.episode_length - 1)


def trainer_state(trainer: Trainer, s: int = 0) -> dict:
    """Seed `s`'s networks and statistics, as its lone run holds them."""
    return {"actor": seed_state(trainer.policy.actor, s), "critic": seed_state(trainer.critic, s),
            "normalizer": seed_state(trainer.policy.normalizer, s), "iteration": trainer.iteration}


def _training_rank(dist: Distributed, out: Path) -> None:
    cfg = toy_config()
    initial = Trainer(cfg, out / "unused", env=rank_env(cfg, dist), dist=dist)
    torch.save(trainer_state(initial), out / f"initial{dist.rank}.pt")
    trainer = Trainer(cfg, out / "run", env=rank_env(cfg, dist), dist=dist)
    assert trainer.ppo.M == cfg.designs // dist.world_size and trainer.env.num_worlds == cfg.num_worlds // 2
    trainer.run()
    torch.save(trainer_state(trainer), out / f"final{dist.rank}.pt")


def test_two_rank_training_learns_and_one_rank_resumes_it(ranks_out):
    out = ranks_out / "training"
    cfg = toy_config()
    initial = [torch.load(out / f"initial{r}.pt") for r in range(RANKS)]
    final = [torch.load(out / f"final{r}.pt") for r in range(RANKS)]
    for states in (initial, final):  # every rank holds the same networks and normaliser
        for group in ("actor", "critic", "normalizer"):
            for name, value in states[0][group].items():
                torch.testing.assert_close(value, states[1][group][name], rtol=0, atol=0, msg=f"{group}.{name}")
    assert final[0]["iteration"] == cfg.iterations == 15
    speed_before, speed_after = run_speed(initial[0], cfg), run_speed(final[0], cfg)
    assert speed_after > 0.25 and speed_after > speed_before + 0.2, (speed_before, speed_after)
    returns = [json.loads(row)["charts/scalarised_return"] for row in (out / "run" / "history.jsonl").open()]
    assert sum(returns[-3:]) > sum(returns[:3]) + 6, returns  # averaged over both ranks' episodes

    # Rank 0 alone wrote: one checkpoint, one TensorBoard event file, one history row per iteration.
    run_dir = out / "run"
    assert sorted(p.name for p in run_dir.glob("checkpoint*")) == ["checkpoint.pt"]
    assert len(list((run_dir / "tensorboard").glob("events.*"))) == 1
    assert len((run_dir / "history.jsonl").read_text().splitlines()) == cfg.iterations
    assert not (out / "unused").exists()

    # The checkpoint is in the single-process layout: all N worlds in [M, K, C] order.
    state = load_checkpoint(run_dir / "checkpoint.pt")
    assert state["world_size"] == RANKS and len(state["rank_generators"]["ppo"]) == RANKS
    designs, tradeoffs = epoch_grid(cfg, 2, 2, (cfg.iterations - 1) // cfg.epoch_iterations, "cpu")
    expected = world_contexts(context_grid(designs, tradeoffs)[:, 2:], cfg.trials)
    torch.testing.assert_close(state["env"]["designs"], expected, rtol=0, atol=0)
    assert state["episode_return"].shape == (cfg.num_worlds, 2)

    # One process continues it (its random streams reseeded: another number of ranks).
    resumed = Trainer.resume(run_dir, overrides={"steps": 2560 * 18}, env=ToyEnv(cfg.num_worlds))
    assert resumed.dist.world_size == 1 and resumed.iteration == 15
    assert_same(trainer_state(resumed)["actor"], final[0]["actor"])
    assert_same(trainer_state(resumed)["normalizer"], final[0]["normalizer"])
    resumed.run()
    assert resumed.iteration == 18
    assert run_speed(trainer_state(resumed), cfg) > 0.25


def _resume_rank(dist: Distributed, out: Path) -> None:
    cfg = toy_config(steps=2560 * 7, checkpoint_every=1000)
    full = Trainer(cfg, out / "a", env=rank_env(cfg, dist), dist=dist)
    full.run()
    first = Trainer(toy_config(steps=2560 * 4, checkpoint_every=1000), out / "b", env=rank_env(cfg, dist), dist=dist)
    first.run()  # stops mid-epoch (3 iterations per epoch)
    resumed = Trainer.resume(out / "b", overrides={"steps": cfg.steps}, env=ToyEnv(cfg.num_worlds // 2), dist=dist)
    assert resumed.iteration == 4
    resumed.run()
    torch.save({"full": trainer_state(full), "resumed": trainer_state(resumed)}, out / f"rank{dist.rank}.pt")


def test_same_rank_count_resumes_exactly(ranks_out):
    out = ranks_out / "resume"
    for r in range(RANKS):
        states = torch.load(out / f"rank{r}.pt")
        for group in ("actor", "critic", "normalizer"):
            for name, value in states["full"][group].items():
                torch.testing.assert_close(states["resumed"][group][name], value, rtol=0, atol=0)


def _seeds_rank(dist: Distributed, out: Path) -> None:
    """Seeds 0 and 1 stacked, and seed 1 alone, each over 2 ranks; the stacked run stopped after 3
    iterations and resumed."""
    cfg = toy_config(steps=2560 * 5)
    first = Trainer(toy_config(steps=2560 * 3), out / "group", env=rank_env(cfg, dist, seeds=[0, 1]), dist=dist,
                    seeds=[0, 1])
    first.run()
    stacked = Trainer.resume(out / "group", {"steps": cfg.steps}, env=rank_env(cfg, dist, seeds=[0, 1]), dist=dist)
    stacked.run()
    alone = Trainer(toy_config(steps=cfg.steps, seed=1), out / "alone", env=rank_env(toy_config(seed=1), dist),
                    dist=dist)
    alone.run()
    torch.save({"stacked": trainer_state(stacked, 1), "alone": trainer_state(alone)}, out / f"rank{dist.rank}.pt")


def test_a_stacked_seed_over_two_ranks_is_its_lone_run_over_two_ranks(ranks_out):
    """`torchrun` with several seeds: each rank holds its share of every seed's worlds, and seed 1
    of two stacked seeds (resumed once) is the lone run of seed 1 over the same ranks, bit for bit:
    weights, statistics, checkpoint (in the single-process layout) and history."""
    out = ranks_out / "seeds"
    states = [torch.load(out / f"rank{r}.pt") for r in range(RANKS)]
    for state in states:
        assert_same(state["stacked"], state["alone"])
    assert_same(states[0], states[1])  # every rank the same
    stacked, alone = checkpoint(out / "group" / "seed1"), checkpoint(out / "alone")
    assert_same(stacked, alone)
    assert stacked["env"]["designs"].shape[0] == toy_config().num_worlds  # all of the seed's worlds, both ranks'
    assert history(out / "group" / "seed1") == history(out / "alone") and len(history(out / "alone")) == 5


def _signal_rank(dist: Distributed, out: Path) -> None:
    cfg = toy_config(steps=2560 * 20)
    trainer = Trainer(cfg, out / "run", env=rank_env(cfg, dist), dist=dist)
    learn = trainer.learn

    def learn_then_signal():
        result = learn()
        if dist.rank == 1 and trainer.iteration == 1:  # SIGTERM reaches rank 1 only, twice (SLURM + torchrun)
            os.kill(os.getpid(), signal.SIGTERM)  # in the second iteration, after its update
            os.kill(os.getpid(), signal.SIGTERM)
        return result

    trainer.learn = learn_then_signal
    trainer.run()
    torch.save({"iteration": trainer.iteration, "stopped": trainer.stop.requested}, out / f"rank{dist.rank}.pt")


def test_a_signal_on_one_rank_stops_every_rank_after_the_same_iteration(ranks_out):
    out = ranks_out / "signal"
    for r in range(RANKS):
        assert torch.load(out / f"rank{r}.pt") == {"iteration": 2, "stopped": True}
    assert load_checkpoint(out / "run" / "checkpoint.pt")["iteration"] == 2


SCENARIOS = {
    "gradient-mdh": (_gradient_rank, ("mdh",)), "gradient-mlp": (_gradient_rank, ("mlp",)),
    "normaliser": (_normaliser_rank, ()), "training": (_training_rank, ()), "resume": (_resume_rank, ()),
    "signal": (_signal_rank, ()), "seeds": (_seeds_rank, ()),
}
"""Scenario folder name -> (function run on every rank as fn(dist, *args, folder), args)."""


# --- in-process checks -------------------------------------------------------------------


def test_world_size_one_is_the_plain_trainer(tmp_path):
    assert distributed.current() == Distributed(0, 1, 0) and not torch.distributed.is_initialized()
    cfg = toy_config(steps=2560)
    trainer = Trainer(cfg, tmp_path / "run", env=ToyEnv(cfg.num_worlds))
    assert not trainer.dist.enabled and trainer.ppo.reduce_gradients is None and trainer.ppo.M == cfg.designs
    x = torch.randn(3, 4)
    assert trainer.dist.sum(x)[0] is x and trainer.dist.gather_worlds(x) is x and trainer.dist.slice_worlds(x) is x
    assert rank_seed(7, 0) == 7 and len({rank_seed(7, r) for r in range(4)} | {rank_seed(7, 1, 10)}) == 5


def test_designs_must_split_into_whole_groups():
    check_split(8, 4, 4, 2)
    with pytest.raises(ValueError, match="designs M=6 must be divisible by the 4 processes.*e.g. --designs 8"):
        check_split(6, 4, 2, 4)
    with pytest.raises(ValueError, match="ppo.minibatches=4 must divide each process's M/R\\*K = 1\\*2 = 2"):
        check_split(4, 2, 4, 4)
    with pytest.raises(ValueError, match="divisible by the 3 processes"):
        Trainer(toy_config(), "unused", env=ToyEnv(64), dist=Distributed(0, 3, 0))


@pytest.mark.parametrize("shape, transposed", [((2, 5, 3), True), ((1, 5, 3), True), ((2, 4, 1), True), ((3, 4), False),
                                               ((), False)])
def test_gradients_flatten_in_their_memory_order_without_a_copy(shape, transposed):
    """A stacked weight's gradient is stored transposed (`StackedLinear`): the all-reduce's buffer
    takes it in its memory order, as a view, and writes the average back through the same view."""
    x = torch.arange(float(torch.Size(shape).numel())).reshape(shape)
    x = x.mT.contiguous().mT if transposed else x
    flat = in_memory_order(x).view(-1)
    assert flat.data_ptr() == x.data_ptr() and flat.numel() == x.numel()
    flat.copy_(flat * 2)  # the write-back of an average
    assert torch.equal(x, 2 * torch.arange(float(x.numel())).reshape(shape))
