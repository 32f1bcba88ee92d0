"""`mocha-torch train`: a new run, several seeds trained as one batch, or a resumed one; its config
options parsed by tyro (`runner/options.py`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mocha_torch.cli.inputs import check_device, check_writable, robot_argument, robot_help

RESUME_OPTIONS = ("steps", "progress")
"""Config fields that `train --resume` may change; every other field is the run's own."""


def add_train_parsers(sub) -> None:
    from mocha_torch.runner.presets import PRESETS

    # no abbreviations: `--seed` is a config option, not short for `--seeds`
    train = sub.add_parser("train", help="train the MDH (or MDMLP) with MO-PPO", add_help=False, allow_abbrev=False,
                           usage="mocha-torch train ROBOT [--preset P] [--config FILE] [--run-dir DIR] [--resume DIR] "
                                 "[--seeds N ...] [config options]",
                           description="Train a Multi-Objective Design Hypernetwork with MO-PPO. Later sources "
                                       "override earlier ones: defaults < preset < --config file < options. "
                                       "The config options follow this list.")
    train.add_argument("robot", type=robot_argument, nargs="?", help=robot_help())
    train.add_argument("-h", "--help", action="store_true", help="show this help, then the config options")
    train.add_argument("--preset", choices=list(PRESETS), help="paper: MOCHA's training recipe (docs/fidelity.md); "
                       "paper-fast: the same, captured and compiled (docs/performance.md); cpu: small sizes "
                       "(default: paper if torch sees a GPU, else cpu)")
    train.add_argument("--config", help="JSON file of config fields (nested groups or dotted keys)")
    train.add_argument("--run-dir", help="where checkpoints, config.json and TensorBoard logs go "
                                         "(default runs/ROBOT-ARCH-seedSEED)")
    train.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its checkpoint, or "
                                                          "every seed run of a --seeds RUN_DIR (--steps may raise "
                                                          "the budget)")
    train.add_argument("--seeds", type=int, nargs="+", metavar="N",
                       help="train these seeds as one batch, each into RUN_DIR/seedN as --seed N alone "
                            "would (default RUN_DIR runs/ROBOT-ARCH-seedsN1-N2-...)")


def parse_train_options(default, options: list[str], prog: str):
    """`default` (a TrainConfig) with train's config options in `options` applied; an option under
    a field's old name (`--tf32`, `--ppo.cuda-graph`: `migrations.MIGRATIONS`) is refused with its new one."""
    from mocha_torch.runner.config import TrainConfig
    from mocha_torch.runner.migrations import renamed_fields
    from mocha_torch.runner.options import parse_options

    renamed = renamed_fields()
    for option in options:
        old = option.split("=", 1)[0].removeprefix("--").replace("-", "_")
        if option.startswith("--") and old in renamed:
            raise SystemExit(f"error: {option.split('=', 1)[0]} is now --{renamed[old].replace('_', '-')} (the speed "
                             f"switches are one group, speed; docs/performance.md)")
    return parse_options(TrainConfig, default, options, prog=prog, hidden=("robot",),
                         description="Configuration (any field; defaults from the preset and the --config file).")


def train_config(robot: str, preset: str | None, config_file: str | None, options: list[str],
                 prog: str = "mocha-torch train"):
    """The training config of `robot`: defaults < `preset` < `config_file` < the config options in
    `options` (`--name V`, parsed by tyro; `train`'s and the benchmarks'), and the fields the file or
    the options set."""
    import torch

    from mocha_torch.runner.options import given_fields, load_config_file
    from mocha_torch.runner.presets import resolve

    file_overrides = load_config_file(config_file) if config_file else {}
    base = resolve(robot, preset, file_overrides, {}, torch.cuda.is_available())
    cfg = parse_train_options(base, options, prog=f"{prog} {robot}")
    return cfg, {*file_overrides, *given_fields(cfg, base)}


def cmd_train(args: argparse.Namespace, options: list[str]) -> None:
    """Train on this process, or as one rank of `torchrun`'s processes (docs/distributed.md)."""
    from mocha_torch.runner import distributed

    if args.help:  # tyro prints the config options and exits
        train_config(args.robot or "cheetah", args.preset, args.config, options)

    dist = distributed.setup()  # under torchrun: join its process group; a plain command: world size 1
    try:
        _train(args, options, dist)
    finally:
        distributed.teardown()


def _train(args: argparse.Namespace, options: list[str], dist) -> None:
    from envs.loader import run_label
    from mocha_torch.run_dir import RunDir
    from mocha_torch.runner.seeds import check_seeds
    from mocha_torch.runner.trainer import Trainer

    if args.seeds is not None:
        if any(o == "--seed" or o.startswith("--seed=") for o in options):
            raise SystemExit("error: give either --seed N (one run) or --seeds N1 N2 ... (several runs), not both")
        try:
            check_seeds(args.seeds)
        except ValueError as e:
            raise SystemExit(f"error: {e}") from None
    if args.resume:
        ignored = [f"--{k.replace('_', '-')}" for k in ("config", "preset", "run_dir", "seeds") if getattr(args, k)]
        if ignored:
            raise SystemExit(f"error: --resume continues {args.resume} with its own config; {', '.join(ignored)} "
                             f"cannot be given with it (start a new run with --run-dir instead)")
        resumed = RunDir(args.resume)
        for run in resumed.runs() or [resumed]:
            kept = _check_resumable(run, args, options)
            if dist.is_main:  # rank 0 alone writes the run directory
                check_writable(run.path, "--resume")
        trainer = Trainer.resume(args.resume, kept, dist=dist)
        if dist.is_main:
            for run in trainer.runs:
                print(f"resuming {run.dir.path} at iteration {trainer.iteration} ({trainer.env_steps:,} env steps)")
    else:
        cfg, given = train_config(args.robot, args.preset, args.config, options)
        from_preset = "device" not in given  # a GPU device that no file or option asked for came from the preset
        check_device(cfg.device, f"--preset {args.preset} is for a GPU: use --preset cpu" if from_preset
                      else "use --device cpu")
        seeds = f"seeds{'-'.join(map(str, args.seeds))}" if args.seeds else f"seed{cfg.seed}"
        run_dir = Path(args.run_dir or f"runs/{run_label(cfg.robot)}-{cfg.arch}-{seeds}")
        if RunDir(run_dir).runs():
            raise SystemExit(f"error: {run_dir} already holds a run; continue it with --resume {run_dir} "
                             f"or choose another --run-dir")
        if dist.is_main:
            check_writable(run_dir, "--run-dir")
            print(_preset_note(args.preset), flush=True)
        trainer = Trainer(cfg, run_dir, dist=dist, seeds=args.seeds)
    trainer.run()


def _preset_note(preset: str | None) -> str:
    """`preset cpu (the default where torch sees no GPU)`: the preset a new run trains with (the
    logger names its device)."""
    import torch

    from mocha_torch.runner.presets import default_preset

    if preset is not None:
        return f"preset {preset}"
    gpu = torch.cuda.is_available()
    return f"preset {default_preset(gpu)} (the default where torch sees {'a' if gpu else 'no'} GPU)"


def _check_resumable(run, args: argparse.Namespace, options: list[str]) -> dict:
    """Refuse, before anything is built, a checkpoint that cannot be read, another robot's run,
    a changed option or a GPU run on a machine without one; return the `RESUME_OPTIONS` given."""
    import torch

    from mocha_torch.runner.checkpoint import load_checkpoint
    from mocha_torch.runner.migrations import saved_config
    from mocha_torch.runner.options import given_fields

    config = load_checkpoint(run.checkpoint)["config"]
    saved = saved_config(config)
    given = given_fields(parse_train_options(saved, options, prog=f"mocha-torch train {args.robot} --resume"), saved)
    changed = [f"--{name.replace('_', '-')} {value} (the run has {was})"
               for name, (value, was) in given.items() if name not in RESUME_OPTIONS]
    if changed:
        raise SystemExit(f"error: --resume continues {run.path} with its own config; only "
                         f"{', '.join('--' + k for k in RESUME_OPTIONS)} may change, not {'; '.join(changed)} "
                         f"(leave them out, give the run's own values, or start a new run with --run-dir)")
    if config["robot"] != args.robot:
        raise SystemExit(f"error: {run.path} is a {config['robot']} run, not {args.robot}; "
                         f"resume it with mocha-torch train {config['robot']} --resume {args.resume}")
    if config["device"].startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"error: {run.path} was trained on {config['device']} and torch sees no GPU here; "
                         f"resume it on a machine with a GPU (its random-generator states are CUDA ones)")
    return {name: value for name, (value, _) in given.items()}
