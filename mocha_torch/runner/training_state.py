"""A trainer's state as each seed's checkpoint holds it (the lone run's format), and its restore,
with every rank's share of the worlds and random streams."""

from __future__ import annotations

from typing import Any, Sequence

import torch

from mocha_torch.networks.stacked import load_seed_states, seed_state
from mocha_torch.runner.distributed import rank_seed
from mocha_torch.runner.seeds import seed_worlds, stacked_worlds


def seed_states(trainer) -> list[dict[str, Any]]:
    """Each seed's training state of `trainer` as its lone run's checkpoint holds it, in the single-process
    world layout `[N, ...]`, whatever the number of ranks (a collective under several ranks: every
    rank must call it). The generators under `ppo` and `env` are rank 0's; `rank_generators`
    holds every rank's."""
    env, dist, S = trainer.env, trainer.dist, len(trainer.runs)
    ppo_states, env_state = trainer.ppo.state_dicts(), env.state_dict()
    episode_return = trainer.collector.episode_return.unflatten(0, (S, -1))
    states = []
    for s, run in enumerate(trainer.runs):
        env_s = seed_worlds(env_state, s, S)
        state = {"config": run.cfg.to_dict(), "dims": trainer.dims, "iteration": trainer.iteration,
                 "env_steps": trainer.env_steps, "ppo": ppo_states[s],
                 "normalizer": seed_state(trainer.policy.normalizer, s), "env": dist.gather_worlds(env_s),
                 "episode_return": dist.gather_worlds(episode_return[s].clone()),
                 "logger": run.logger.state_dict(), "world_size": dist.world_size}
        if dist.enabled:
            state["rank_generators"] = {"ppo": dist.all_gather(ppo_states[s]["generator"]),
                                        "env": dist.all_gather(env_s["generator"])}
        states.append(state)
    return states


def restore(trainer, states: Sequence[dict[str, Any]]) -> None:
    """Restore `seed_states`, one state per seed; each rank takes its share of the worlds. With
    the number of ranks that wrote them, the resume is exact; with another, every rank's random
    streams are reseeded from (seed, rank, iteration)."""
    dist = trainer.dist
    if len(states) != len(trainer.runs):
        raise ValueError(f"{len(states)} checkpoints for {len(trainer.runs)} seeds")
    trainer.iteration, trainer.env_steps = states[0]["iteration"], states[0]["env_steps"]
    written_by = {_world_size(state) for state in states}
    if len(written_by) > 1:
        raise ValueError(f"the seeds' checkpoints were written by {sorted(written_by)} processes")
    written_by = written_by.pop()
    same_ranks = written_by == dist.world_size
    ppo_states, env_states = [], []
    for state in states:
        ppo_state, env_state = dict(state["ppo"]), dist.slice_worlds(state["env"])
        if same_ranks and dist.enabled:
            ppo_state["generator"] = state["rank_generators"]["ppo"][dist.rank]
            env_state = {**env_state, "generator": state["rank_generators"]["env"][dist.rank]}
        ppo_states.append(_to(ppo_state, trainer.device))
        env_states.append(env_state)
    trainer.ppo.load_state_dicts(ppo_states)
    load_seed_states(trainer.policy.normalizer, [state["normalizer"] for state in states])
    for run, state in zip(trainer.runs, states):
        run.logger.load_state_dict(state["logger"])
    epoch = trainer.iteration // trainer.cfg.epoch_iterations
    trainer.contexts = trainer._epoch_contexts(epoch)  # redrawn anyway at a boundary
    trainer.collector.obs = trainer.env.load_state_dict(_to(stacked_worlds(env_states), trainer.device))
    trainer.collector.episode_return.copy_(torch.cat([dist.slice_worlds(state["episode_return"]) for state in states]))
    if not same_ranks:
        _reseed(trainer, written_by)


def _world_size(state: dict[str, Any]) -> int:
    """The number of processes that wrote a checkpoint (checkpoints of one process may lack it)."""
    written_by = state.get("world_size", 1)
    if isinstance(written_by, bool) or not isinstance(written_by, int) or written_by < 1:
        raise ValueError(f"world_size is {type(written_by).__name__} {written_by!r:.40}, not a number of processes")
    return written_by


def _reseed(trainer, written_by: int) -> None:
    """Every rank's random streams of every seed from (seed, rank, iteration), for a checkpoint of
    another number of ranks."""
    dist = trainer.dist
    for run, ppo_generator, env_generator in zip(trainer.runs, trainer.ppo.generators, trainer.env.generators):
        seed = rank_seed(run.cfg.seed, dist.rank, trainer.iteration)
        ppo_generator.manual_seed(seed)
        env_generator.manual_seed(seed)
    if dist.is_main:
        print(f"the checkpoint was written by {written_by} process(es), this run has {dist.world_size}: "
              f"action-noise and reset-noise streams reseeded from (seed, rank, iteration {trainer.iteration}); "
              f"the run continues, not bit-identically", flush=True)


def _to(tree, device):
    """Move the tensors of a nested dict to `device` (generator states stay on the CPU)."""
    if isinstance(tree, dict):
        return {k: v if k in ("generator", "generators") else _to(v, device) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_to(v, device) for v in tree]
    return tree.to(device) if isinstance(tree, torch.Tensor) else tree
