"""Throughput of the stack, stage by stage, at several world counts, in one process.

  (a) physics: graph-captured MuJoCo Warp steps with random controls (the ceiling)
  (b) env: rewards, observations, automatic resets on top of (a)
  (c) rollout: the training loop's collection with the MDH acting (normaliser, sampling, storage)
  (d) training: collection plus the MO-PPO update, for the MDH and for the MDMLP
  seeds: (d) for S seeds trained as one batch (`train --seeds`): aggregate env steps/s, against one
         seed and against (a) at S times the worlds; the largest S that fits the device
  set_designs: compiling M distinct designs on the host and writing them into the batch

  python benchmarks/throughput.py [--robot cheetah|walker|ant|all] [--worlds 4096 16384] [--json FILE]
                                  [--stages env,train] [--preset paper|paper-fast|cpu]
                                  [--variants fp32,tf32,graphs,compiled,fused,fast,fast_tf32,fast_tf32_bf16]
                                  [--archs mdh,mlp] [--stages seeds --seeds 1 2 4 8] [TRAIN OPTIONS]

Training stages use the preset's configuration (MOCHA's recipe for paper), with any of
`mocha-torch train`'s config options given after the benchmark's own (`--ppo.epochs 2`), and
the number of trials per context C chosen to give the world count: worlds = M * K * C.
`--variants` times the training stages in several configurations in one process, so their ratios
are between runs on the same card. Each variant is a set of train options (`VARIANTS`, the
speed switches of `TrainConfig.speed`, docs/performance.md): `fp32` (float32 products), `tf32` (TF32
matmuls), `graphs` (TF32 with the captured rollout and PPO update; GPU only), `compiled` (`graphs`
with the update's loss through torch.compile), `fused` (`compiled` with the fused Adam), `fast`
(the `paper-fast` preset's switches: the captured, compiled rollout and update with the fused
Adam, in float32), `fast_tf32` (the `paper-fast` preset as it is: `fast` in TF32) and
`fast_tf32_bf16` (`fast_tf32` with the networks' hidden layers in bf16). The JSON records each variant's options. Keys of a variant other than fp32
end in `_VARIANT`. The table's ratios c/a, d/a and MDH/MDMLP are those of the last variant given.

Every figure is a median over repeats, timed with device synchronisation after a warm-up.
Steps are control steps of every world: one physics step each for the cheetah and the walker (`all`
is these two), five RK4 steps of four stages each for the ant.
"""

from __future__ import annotations

import argparse
import gc
import json
import shlex
import statistics
import time

import torch

import mocha_torch as mt
from mocha_torch.env import SimConfig
from mocha_torch.networks import ARCHITECTURES
from mocha_torch.cli import train_config
from mocha_torch.runner.presets import PRESETS
from mocha_torch.runner.options import to_options
from mocha_torch.system import device_name, versions


def synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn, device: torch.device, steps: int, repeats: int) -> float:
    """Median seconds per call of `fn` over `repeats` runs of `steps` calls, after a warm-up."""
    for _ in range(max(2, steps // 4)):
        fn()
    synchronize(device)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            fn()
        synchronize(device)
        times.append((time.perf_counter() - start) / steps)
    return statistics.median(times)


def measure(robot: str, worlds: int, device: torch.device, steps: int, repeats: int, designs: int,
            sim: SimConfig) -> dict:
    env = mt.make_env(robot, worlds, device=device, sim=sim)
    generator = torch.Generator(device=device).manual_seed(0)
    grid = torch.rand(designs, env.design_dim, generator=generator, device=device)
    world_designs = grid.repeat_interleave(worlds // designs + 1, dim=0)[:worlds]
    start = time.perf_counter()
    env.set_designs(world_designs)
    synchronize(device)
    set_designs_s = time.perf_counter() - start
    env.reset()
    actions = torch.empty(worlds, env.action_dim, device=device)

    def physics():
        env.sim.ctrl.uniform_(-1, 1, generator=generator)
        env.sim.step()

    def env_step():
        env.step(actions.uniform_(-1, 1, generator=generator))

    physics_s = timed(physics, device, steps, repeats)
    env_s = timed(env_step, device, steps, repeats)
    env.sim.check_overflow()
    row = {
        "designs": designs,
        "physics_steps_per_s": worlds / physics_s, "env_steps_per_s": worlds / env_s,
        "set_designs_s": set_designs_s,
        "nconmax": env.sim.capacity.nconmax, "njmax": env.sim.capacity.njmax,
    }
    row["env_memory_gib"] = peak_memory_gib(device)
    del env
    return row


def peak_memory_gib(device: torch.device) -> float:
    """Peak device memory of torch and Warp's allocator together, GiB."""
    if device.type != "cuda":
        return float("nan")
    import warp as wp

    return (torch.cuda.max_memory_allocated(device) + wp.get_mempool_used_mem_high(f"cuda:{device.index or 0}")) / 2**30


_GRAPHS = "--speed.tf32 true --speed.collect-cuda-graph true --speed.update-cuda-graph true"
_COMPILED = f"{_GRAPHS} --speed.update-compile true"
_FAST = shlex.join(to_options(PRESETS["paper-fast"]))
VARIANTS = {"fp32": "--speed.tf32 false", "tf32": "--speed.tf32 true", "graphs": _GRAPHS, "compiled": _COMPILED,
            "fused": f"{_COMPILED} --speed.fused-adam true", "fast": f"{_FAST} --speed.tf32 false",
            "fast_tf32": f"{_FAST} --speed.tf32 true", "fast_tf32_bf16": f"{_FAST} --speed.tf32 true --speed.bf16 true"}
"""The training configurations `--variants` picks from: `mocha-torch train` options over the preset."""


def training_config(robot: str, preset: str, device: torch.device, variant: str, options: list[str],
                    worlds: int | None = None, arch: str = "mdh"):
    """The training stages' config: the preset with the variant's and the command line's train
    options, with C trials per context chosen to give `worlds` worlds (the preset's if None)."""
    base = ["--device", str(device), "--arch", arch, "--progress", "false", "--eval-every", "0",
            "--mocha-eval-every", "0", *shlex.split(VARIANTS[variant]), *options]
    cfg, _ = train_config(robot, preset, None, base, prog="benchmarks/throughput.py")
    if worlds is None:
        return cfg
    trials = max(1, worlds // (cfg.designs * cfg.tradeoffs))
    return train_config(robot, preset, None, [*base, "--trials", str(trials)], prog="benchmarks/throughput.py")[0]


def suffix(variant: str) -> str:
    """The end of a variant's result keys: none for fp32, `_VARIANT` otherwise."""
    return "" if variant == "fp32" else f"_{variant}"


def measure_training(robot: str, worlds: int, device: torch.device, repeats: int, preset: str,
                     variant: str = "fp32", archs: tuple[str, ...] = ARCHITECTURES, options: list[str] = ()) -> dict:
    """(c) rollout (with the MDH) and (d) full-iteration env steps/s for each of `archs`; keys
    end in `suffix(variant)`."""
    import tempfile

    from mocha_torch.runner.trainer import Trainer

    row = {}
    for arch in archs:
        cfg = training_config(robot, preset, device, variant, list(options), worlds, arch)
        if device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(device)
        with tempfile.TemporaryDirectory() as run_dir:
            trainer = Trainer(cfg, run_dir)
            for _ in range(2):
                trainer.train_iteration()  # warm-up: first epoch, kernel loads, allocator
            times_c, times_d, collect_s, learn_s = [], [], [], []
            for _ in range(repeats):
                synchronize(device)
                start = time.perf_counter()
                trainer.collect()
                synchronize(device)
                times_c.append(time.perf_counter() - start)
                out = trainer.train_iteration()
                times_d.append(out["collect_s"] + out["learn_s"])
                collect_s.append(out["collect_s"])
                learn_s.append(out["learn_s"])
            n, tag = cfg.steps_per_iteration, suffix(variant)
            row[f"{arch}_worlds"] = cfg.num_worlds
            if arch == "mdh":
                row[f"rollout_steps_per_s{tag}"] = n / statistics.median(times_c)
            row[f"train_{arch}_steps_per_s{tag}"] = n / statistics.median(times_d)
            c_s, l_s = statistics.median(collect_s), statistics.median(learn_s)
            row[f"train_{arch}_collect_s{tag}"], row[f"train_{arch}_learn_s{tag}"] = c_s, l_s
            row[f"train_{arch}_memory_gib{tag}"] = peak_memory_gib(device)
            row[f"{arch}_params"] = sum(trainer.param_counts.values())
            print(f"{robot} {cfg.num_worlds} worlds {arch} {variant}: rollout {n / statistics.median(times_c):.3e} "
                  f"steps/s, training {row[f'train_{arch}_steps_per_s{tag}']:.3e} steps/s (collect "
                  f"{c_s:.3f} s, learn {l_s:.3f} s per iteration), memory "
                  f"{row[f'train_{arch}_memory_gib{tag}']:.1f} GiB", flush=True)
            del trainer
    return row


def measure_seeds(robot: str, worlds: int, device: torch.device, repeats: int, preset: str, variant: str,
                  arch: str, counts: list[int], options: list[str], physics: dict) -> dict:
    """Full iterations of S seeds trained as one batch (`train --seeds`), each seed of `worlds`
    worlds, for each S of `counts` (1 first): the aggregate env steps/s, its ratio to S = 1 in this
    process, the physics alone at S x `worlds` worlds (each S's ceiling; `physics`: `measure`'s
    arguments but the world count) and the ratio to it, and peak memory. Out of GPU memory ends the
    counts: `seeds_ARCH[_VARIANT]_largest` is the largest S that fit."""
    import tempfile

    from mocha_torch.runner.trainer import Trainer

    cfg = training_config(robot, preset, device, variant, list(options), worlds, arch)
    row, tag = {f"seeds_{arch}{suffix(variant)}_largest": 0}, f"{arch}{suffix(variant)}"
    for count in sorted({1, *counts}):
        if device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(device)
        try:
            with tempfile.TemporaryDirectory() as run_dir:
                trainer = Trainer(cfg, run_dir, seeds=range(count))
                for _ in range(2):
                    trainer.train_iteration()  # warm-up: first epoch, kernel loads, graph captures
                times = []
                for _ in range(repeats):
                    out = trainer.train_iteration()
                    times.append(out["collect_s"] + out["learn_s"])
                memory = peak_memory_gib(device)
                del trainer, out
            release(device)
            ceiling = measure(robot, count * cfg.num_worlds, device, **physics)["physics_steps_per_s"]
        except RuntimeError as e:  # torch.cuda.OutOfMemoryError is one; Warp's allocator raises RuntimeError
            if "out of memory" not in str(e).lower():
                raise
            print(f"{robot} {count} seeds x {cfg.num_worlds} worlds {arch} {variant}: out of memory; "
                  f"{row[f'seeds_{tag}_largest']} seed(s) fit", flush=True)
            break
        finally:
            release(device)
        rate = count * cfg.steps_per_iteration / statistics.median(times)
        key = f"seeds{count}_{tag}"
        row |= {f"{key}_steps_per_s": rate, f"{key}_ratio": rate / row.get(f"seeds1_{tag}_steps_per_s", rate),
                f"{key}_physics_steps_per_s": ceiling, f"{key}_physics_ratio": rate / ceiling,
                f"{key}_memory_gib": memory, f"seeds_{tag}_largest": count}
        print(f"{robot} {count} seed(s) x {cfg.num_worlds} worlds {arch} {variant}: {rate:.3e} env steps/s in "
              f"all, {row[f'{key}_ratio']:.2f}x one seed, {rate / ceiling:.3f} of the physics alone at "
              f"{count * cfg.num_worlds} worlds ({ceiling:.3e}/s), memory {memory:.1f} GiB", flush=True)
    return row


def release(device: torch.device) -> None:
    """Free what a measurement left: Python's reference cycles, then torch's cached GPU blocks."""
    gc.collect()
    if device.type == "cuda":
        torch.cuda.empty_cache()


def describe(device: torch.device) -> dict:
    """The versions, the device, and its name as `card` (GPU) or `cpu`."""
    return {**versions(), "device": str(device), "card" if device.type == "cuda" else "cpu": device_name(device)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="all", choices=["cheetah", "walker", "ant", "all"])
    parser.add_argument("--worlds", type=int, nargs="+", help="world counts (default: GPU 4096..65536, CPU 64 256)")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--steps", type=int, default=None, help="control steps per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--designs", type=int, default=64, help="distinct designs across the worlds")
    parser.add_argument("--nconmax", type=int, help="contacts per world (default: the worst case)")
    parser.add_argument("--njmax", type=int, help="constraint rows per world (default: the worst case)")
    parser.add_argument("--stages", default="env,train", help="comma-separated: env (a, b), train (c, d), "
                        "seeds (several seeds trained as one batch)")
    parser.add_argument("--preset", default=None, help="training preset (default: paper on a GPU, else cpu)")
    parser.add_argument("--variants", default="fp32", help="comma-separated training configurations: "
                        f"{', '.join(VARIANTS)} (see above; from graphs on, a GPU only)")
    parser.add_argument("--archs", default="mdh,mlp", help="comma-separated architectures of the training "
                        "stages: mdh, mlp (the MDMLP's iterations take seconds each)")
    parser.add_argument("--seeds", type=int, nargs="+", metavar="S",
                        help="stage seeds: S seeds trained as one batch (train --seeds), for each S given, with "
                             "each variant and arch; e.g. --stages seeds --seeds 1 2 4 8")
    parser.add_argument("--json", help="write the results here")
    args, options = parser.parse_known_args()  # the rest are train's config options
    device = torch.device(args.device)
    gpu = device.type == "cuda"
    worlds = args.worlds or ([4096, 16384, 65536] if gpu else [64, 256])
    steps = args.steps or (100 if gpu else 10)
    robots = ["cheetah", "walker"] if args.robot == "all" else [args.robot]
    sim = SimConfig(nconmax=args.nconmax, njmax=args.njmax, check_inputs=False)
    stages = set(args.stages.split(","))
    variants = args.variants.split(",")
    if set(variants) - set(VARIANTS):
        parser.error(f"--variants takes {', '.join(VARIANTS)}, got {args.variants!r}")
    archs = tuple(args.archs.split(","))
    if set(archs) - set(ARCHITECTURES):
        parser.error(f"--archs takes {', '.join(ARCHITECTURES)}, got {args.archs!r}")
    preset = args.preset or ("paper" if gpu else "cpu")
    for variant in variants:  # refused by the config's own checks (graphs on the CPU) before anything runs
        try:
            training_config(robots[0], preset, device, variant, options)
        except ValueError as e:
            parser.error(f"--variants {variant}: {e}")
    rows = []
    for r in robots:
        for n in worlds:
            row = {"robot": r, "worlds": n}
            physics = {"steps": steps, "repeats": args.repeats, "designs": min(args.designs, n), "sim": sim}
            if "env" in stages:
                row |= measure(r, n, device, **physics)
            if "train" in stages:
                for variant in variants:
                    row |= measure_training(r, n, device, args.repeats, preset, variant, archs, options)
            if "seeds" in stages:
                for variant in variants:
                    for arch in archs:
                        row |= measure_seeds(r, n, device, args.repeats, preset, variant, arch, args.seeds or [1, 2, 4, 8],
                                             options, physics)
            rows.append(row)
    result = {"system": describe(device), "steps": steps, "repeats": args.repeats, "preset": preset,
              "variants": {v: shlex.join([*shlex.split(VARIANTS[v]), *options]) for v in variants}, "rows": rows}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    print(json.dumps(result["system"]))
    if stages & {"env", "train"}:  # the seeds stage printed its own lines
        print_table(rows, variants)


def print_table(rows: list[dict], variants: list[str]) -> None:
    """The env and training stages' figures, a line per robot and world count."""
    columns = [("(a) physics/s", "physics_steps_per_s"), ("(b) env/s", "env_steps_per_s"),
               ("(c) rollout/s", "rollout_steps_per_s"), ("(d) MDH/s", "train_mdh_steps_per_s"),
               ("(d) MDMLP/s", "train_mlp_steps_per_s")]
    for variant in (v for v in variants if v != "fp32"):
        columns += [(f"(d) MDH {variant}", f"train_mdh_steps_per_s{suffix(variant)}"),
                    (f"(d) MLP {variant}", f"train_mlp_steps_per_s{suffix(variant)}")]
    tag = suffix(variants[-1])  # the ratios are the last variant's
    print(f"ratios c/a, d/a, MDH/MLP and memory: {variants[-1]}")
    print(f"{'robot':8} {'worlds':>7} " + " ".join(f"{c:>13}" for c, _ in columns)
          + f" {'b/a':>5} {'c/a':>5} {'d/a':>5} {'MDH/MLP':>7} {'mem MDH':>8}")
    for r in rows:
        get = lambda k: r.get(k, float("nan"))  # noqa: E731
        a, mdh = get("physics_steps_per_s"), get(f"train_mdh_steps_per_s{tag}")
        print(f"{r['robot']:8} {r['worlds']:7d} " + " ".join(f"{get(k):13.3e}" for _, k in columns)
              + f" {get('env_steps_per_s') / a:5.2f} {get(f'rollout_steps_per_s{tag}') / a:5.2f}"
              f" {mdh / a:5.2f} {mdh / get(f'train_mlp_steps_per_s{tag}'):7.2f}"
              f" {get(f'train_mdh_memory_gib{tag}'):8.2f}")


if __name__ == "__main__":
    main()
