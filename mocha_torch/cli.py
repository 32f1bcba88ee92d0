"""The command line: `mocha-torch train | export-design | evaluate | pareto | generalist | render | gallery`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mocha_torch.checks import check_count

RESUME_OPTIONS = ("steps", "progress")
"""Config fields that `train --resume` may change; every other field is the run's own."""
VECTOR_OPTIONS = ("--design", "--tradeoff")
CONFIG_COMMANDS = ("train", "pareto", "generalist")
"""Commands whose config options (every field of their config dataclass) tyro parses."""


def _parse_vector(text: str, name: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise SystemExit(f"error: --{name} must be comma-separated numbers, e.g. 0.1,0.2,0.3,0.4,0.5,0.6; got {text!r}")


def _robot(text: str) -> str:
    """A `robot` argument: a built-in robot's name, or a robot file `path/to/robot.py:NAME`, loaded
    and checked now; a file is recorded by its absolute path, so that the run finds it again."""
    from envs import RobotDefinitionError, get_robot

    try:
        return get_robot(text).name
    except RobotDefinitionError as e:
        raise argparse.ArgumentTypeError(f"{e} (docs/robots.md)") from None
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _check_device(device: str | None, fix: str = "use --device cpu") -> None:
    """Refuse a `--device` that torch cannot use here, before anything is built."""
    import torch

    if device is None:
        return
    if device != "cpu" and device != "cuda" and not device.startswith("cuda:"):
        raise SystemExit(f"error: --device {device} is not supported; use --device cpu or --device cuda")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"error: --device {device} was asked for but torch sees no GPU (CPU-only torch build or "
                         f"no driver); {fix}")


def _check_writable(directory: Path, option: str) -> None:
    """Create `directory` if needed and make sure files can be written there, before any work."""
    probe = directory / ".mocha-torch-write-test"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as e:
        raise SystemExit(f"error: cannot write to {option} {directory} ({e.strerror or e}); "
                         f"choose a writable directory") from None


def _check_output_file(path: str, option: str) -> None:
    """Refuse an output file that is a folder, or whose folder cannot be written, before any work."""
    if Path(path).is_dir():
        raise SystemExit(f"error: {option} {path} is a folder; name a file (in it or elsewhere)")
    _check_writable(Path(path).absolute().parent, option)


def parse_train_options(default, options: list[str], prog: str):
    """`default` (a TrainConfig) with train's config options in `options` applied; an option under
    a field's old name (`--tf32`, `--ppo.cuda-graph`: `config.RENAMED`) is refused with its new one."""
    from mocha_torch.runner.config import RENAMED, TrainConfig
    from mocha_torch.runner.options import parse_options

    for option in options:
        old = option.split("=", 1)[0].removeprefix("--").replace("-", "_")
        if option.startswith("--") and old in RENAMED:
            raise SystemExit(f"error: {option.split('=', 1)[0]} is now --{RENAMED[old].replace('_', '-')} (the speed "
                             f"switches are one group, speed; docs/performance.md)")
    return parse_options(TrainConfig, default, options, prog=prog, hidden=("robot",),
                         description="Configuration (any field; defaults from the preset and the --config file).")


def train_config(robot: str, preset: str | None, config_file: str | None, options: list[str],
                 prog: str = "mocha-torch train"):
    """The training config of `robot`: defaults < `preset` < `config_file` < the config options in
    `options` (`--name V`, parsed by tyro; `train`'s and the benchmarks'), and the fields the file or
    the options set."""
    import torch

    from mocha_torch.runner.config import load_config_file, resolve
    from mocha_torch.runner.options import given_fields

    file_overrides = load_config_file(config_file) if config_file else {}
    base = resolve(robot, preset, file_overrides, {}, torch.cuda.is_available())
    cfg = parse_train_options(base, options, prog=f"{prog} {robot}")
    return cfg, {*file_overrides, *given_fields(cfg, base)}


def cmd_train(args: argparse.Namespace, options: list[str]) -> None:
    """Train on this process, or as one rank of `torchrun`'s processes (docs/distributed.md)."""
    from mocha_torch.runner import distributed

    dist = distributed.setup()  # under torchrun: join its process group; a plain command: world size 1
    try:
        _train(args, options, dist)
    finally:
        distributed.teardown()


def _train(args: argparse.Namespace, options: list[str], dist) -> None:
    from envs.loader import run_label
    from mocha_torch.runner.seeds import check_seeds, resume_seeds, seed_runs, start_seeds, train_seeds
    from mocha_torch.runner.trainer import CHECKPOINT, Trainer

    if args.seeds is not None:
        if dist.enabled:
            raise SystemExit("error: --seeds trains its runs in one process; under torchrun train one seed per "
                             "command (--seed N), or leave out torchrun")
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
        runs = [] if (Path(args.resume) / CHECKPOINT).exists() else seed_runs(args.resume)
        several = bool(runs)
        for run in runs or [Path(args.resume)]:
            kept = _check_resumable(run, args, options)
            if dist.is_main:  # rank 0 alone writes the run directory
                _check_writable(run, "--resume")
        trainers = resume_seeds(args.resume, kept) if several else [Trainer.resume(args.resume, kept, dist=dist)]
        if dist.is_main:
            for trainer in trainers:
                print(f"resuming {trainer.run_dir} at iteration {trainer.iteration} ({trainer.env_steps:,} env steps)")
    else:
        cfg, given = train_config(args.robot, args.preset, args.config, options)
        from_preset = "device" not in given  # a GPU device that no file or option asked for came from the preset
        _check_device(cfg.device, f"--preset {args.preset} is for a GPU: use --preset cpu" if from_preset
                      else "use --device cpu")
        seeds = f"seeds{'-'.join(map(str, args.seeds))}" if args.seeds else f"seed{cfg.seed}"
        run_dir = Path(args.run_dir or f"runs/{run_label(cfg.robot)}-{cfg.arch}-{seeds}")
        if (run_dir / CHECKPOINT).exists() or seed_runs(run_dir):
            raise SystemExit(f"error: {run_dir} already holds a run; continue it with --resume {run_dir} "
                             f"or choose another --run-dir")
        if dist.is_main:
            _check_writable(run_dir, "--run-dir")
        several = args.seeds is not None
        trainers = start_seeds(cfg, args.seeds, run_dir) if several else [Trainer(cfg, run_dir, dist=dist)]
    if several:
        train_seeds(trainers)
    else:
        trainers[0].run()


def _check_resumable(run: Path, args: argparse.Namespace, options: list[str]) -> dict:
    """Refuse, before anything is built, a checkpoint that cannot be read, another robot's run,
    a changed option or a GPU run on a machine without one; return the `RESUME_OPTIONS` given."""
    import torch

    from mocha_torch.runner.checkpoint import load_checkpoint
    from mocha_torch.runner.config import saved_config
    from mocha_torch.runner.options import given_fields
    from mocha_torch.runner.trainer import CHECKPOINT

    config = load_checkpoint(run / CHECKPOINT)["config"]
    saved = saved_config(config)
    given = given_fields(parse_train_options(saved, options, prog=f"mocha-torch train {args.robot} --resume"), saved)
    changed = [f"--{name.replace('_', '-')} {value} (the run has {was})"
               for name, (value, was) in given.items() if name not in RESUME_OPTIONS]
    if changed:
        raise SystemExit(f"error: --resume continues {run} with its own config; only "
                         f"{', '.join('--' + k for k in RESUME_OPTIONS)} may change, not {'; '.join(changed)} "
                         f"(leave them out, give the run's own values, or start a new run with --run-dir)")
    if config["robot"] != args.robot:
        raise SystemExit(f"error: {run} is a {config['robot']} run, not {args.robot}; "
                         f"resume it with mocha-torch train {config['robot']} --resume {args.resume}")
    if config["device"].startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"error: {run} was trained on {config['device']} and torch sees no GPU here; "
                         f"resume it on a machine with a GPU (its random-generator states are CUDA ones)")
    return {name: value for name, (value, _) in given.items()}


def cmd_export_design(args: argparse.Namespace) -> None:
    import mocha_torch as mt

    xml = mt.design_mjcf(args.robot, _parse_vector(args.design, "design"))
    if args.output == "-":
        sys.stdout.write(xml)
    else:
        try:
            Path(args.output).write_text(xml)
        except OSError as e:
            raise SystemExit(f"error: cannot write -o {args.output} ({e.strerror or e}); "
                             f"check that its folder exists and is writable") from None
        print(f"wrote {args.output}")


def search_config(args, cls, options: list[str], preset: str | None = None, prog: str | None = None):
    """The search config dataclass `cls`: preset `preset` (default: the one for `args.device`, or
    for this machine) with `args.constraints`, then the search options in `options` (parsed by tyro;
    `prog` names the command in its messages); the dataclass checks its own fields."""
    import dataclasses

    from mocha_torch.runner.options import parse_options
    from mocha_torch.search.presets import default_device, preset_config, preset_name

    preset = preset or preset_name(getattr(args, "device", None) or default_device())
    presets = {name: preset_config(cls, name) for name in cls.PRESETS}
    differ = "; ".join(f"--{f.name.replace('_', '-')} " + ", ".join(f"{p} {getattr(c, f.name)}" for p, c in presets.items())
                       for f in dataclasses.fields(cls) if len({getattr(c, f.name) for c in presets.values()}) > 1)
    return parse_options(cls, preset_config(cls, preset, constraints=tuple(args.constraints)), options,
                         prog=prog or f"mocha-torch {args.command} {args.run_dir or 'RUN_DIR'}", hidden=("constraints",),
                         description=f"Search options, defaults from the {preset} preset (docs/search.md). The presets "
                                     f"differ in: {differ}.")


def _search_run(args, cls, options: list[str], first_option: str):
    """The run of `pareto` / `generalist` and its search config, with the budget chosen printed."""
    from envs import get_robot
    from mocha_torch.runner.run import load_run
    from mocha_torch.search.constraints import ConstraintSet
    from mocha_torch.search.presets import preset_name

    _check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    preset = preset_name(run.device)
    cfg = search_config(args, cls, options, preset)
    ConstraintSet(get_robot(run.config.robot), cfg.constraints)  # refuses an unreadable one before it is printed
    print(f"budget ({preset}): {cfg.describe()}; pass {first_option} etc. to change it", flush=True)
    return run, cfg


def cmd_pareto(args, options: list[str]) -> None:
    from mocha_torch.search.design_front import ParetoConfig, design_front
    from mocha_torch.search.reports import write_pareto

    run, cfg = _search_run(args, ParetoConfig, options, "--pop-size")
    # Files are rewritten after every seed but the last, so a search stopped later keeps them.
    result = design_front(run, cfg, on_seed=lambda partial: write_pareto(run, partial, tensorboard=False))
    out = write_pareto(run, result)
    front, dps = result["summary"]["archive_front"], result["summary"]["design_pareto_set"]
    print(f"archive front (every evaluation): hypervolume {front['nsga3']['hypervolume']['mean']:.4g} "
          f"(random search {front['random']['hypervolume']['mean']:.4g}), spacing "
          f"{front['nsga3']['spacing']['mean']:.4g}, {front['nsga3']['size']['mean']:.0f} points; "
          f"Design Pareto set (re-evaluated): hypervolume {dps['nsga3']['hypervolume']['mean']:.4g} (random search "
          f"{dps['random']['hypervolume']['mean']:.4g}, tied w~=w* {dps['tied']['hypervolume']['mean']:.4g}), "
          f"spacing {dps['nsga3']['spacing']['mean']:.4g}; files in {out}")


def cmd_generalist(args, options: list[str]) -> None:
    from mocha_torch.search.generalist import GeneralistConfig, generalist
    from mocha_torch.search.reports import write_generalist

    run, cfg = _search_run(args, GeneralistConfig, options, "--batch")
    result = generalist(run, cfg)
    out = write_generalist(run, result)
    hv = ", ".join(f"{k} {v:.4g}" for k, v in result["front_hypervolumes"].items())
    print(f"fixed-design front hypervolumes: {hv}; TuRBO evaluated {len(result['designs'])} designs in "
          f"{result['search_s']:.0f} s ({result['stopped']}); files in {out}")


def cmd_evaluate(args) -> None:
    import numpy as np

    from envs import get_robot
    from mocha_torch.evaluation import RunEvaluator
    from mocha_torch.runner.run import load_run

    design, tradeoff = _parse_vector(args.design, "design"), _parse_vector(args.tradeoff, "tradeoff")
    for name, low in (("trials", 1), ("steps", 1), ("seed", 0)):
        check_count(f"--{name}", getattr(args, name), low)
    _check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    robot = get_robot(run.config.robot)
    returns = RunEvaluator(run, 1, args.trials, seed=args.seed, steps=args.steps).returns([tradeoff], [design])[0]
    mean = returns.mean(0)
    sem = returns.std(0, ddof=1) / np.sqrt(len(returns)) if len(returns) > 1 else np.zeros_like(mean)
    for name, m, e in zip(robot.objective_names, mean, sem):
        print(f"{name:>8}: {m:10.2f} +- {e:.2f} (standard error over {args.trials} rollouts)")


def _render_rollout(args):
    """The rollout `render RUN_DIR` asks for: design and trade-off from the options or a saved set."""
    from envs import get_robot
    from mocha_torch.render.design_sets import set_entry
    from mocha_torch.render.trajectory import rollout_trajectory
    from mocha_torch.runner.run import load_run

    if args.run_dir is None:
        raise SystemExit("error: give RUN_DIR (a trained run) or --trajectory FILE (a saved rollout)")
    if (args.from_set is None) != (args.index is None):
        raise SystemExit("error: --from-set FILE and --index I go together")
    if args.from_set and args.design:
        raise SystemExit("error: --from-set gives the design; leave out --design")
    if not args.from_set and (args.design is None or args.tradeoff is None):
        raise SystemExit("error: give --design and --tradeoff, or --from-set FILE --index I")
    if args.steps is not None:
        check_count("--steps", args.steps)
    check_count("--seed", args.seed, 0)
    design = _parse_vector(args.design, "design") if args.design is not None else None
    tradeoff = _parse_vector(args.tradeoff, "tradeoff") if args.tradeoff is not None else None
    _check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    if args.from_set:
        design, w_tilde = set_entry(args.from_set, args.index, get_robot(run.config.robot))
        tradeoff = w_tilde if tradeoff is None else tradeoff
        if tradeoff is None:
            raise SystemExit(f"error: the entries of {args.from_set} are designs without a trade-off; "
                             f"give one with --tradeoff")
    traj = rollout_trajectory(run, tradeoff, design, args.steps, args.seed)
    returns = ", ".join(f"{n} {r:.1f}" for n, r in zip(get_robot(traj.robot).objective_names, traj.returns))
    print(f"rolled out {len(traj.rewards)} steps of {traj.robot}: return {returns}")
    return traj


def cmd_render(args) -> None:
    from mocha_torch.render import RenderSetupError
    from mocha_torch.render.frames import render_trajectory
    from mocha_torch.render.trajectory import Trajectory
    from mocha_torch.render.video import check_video_options, write_video

    if args.no_video and (args.output or not args.save_trajectory):
        raise SystemExit("error: --no-video only saves the rollout: give --save-trajectory FILE, and no -o")
    if not args.no_video and not args.output:
        raise SystemExit("error: give -o out.mp4 (or .gif), or --no-video with --save-trajectory FILE")
    given = {"RUN_DIR": args.run_dir, "--design": args.design, "--tradeoff": args.tradeoff,
             "--from-set": args.from_set, "--index": args.index, "--save-trajectory": args.save_trajectory}
    if args.trajectory and any(v is not None for v in given.values()):
        raise SystemExit(f"error: --trajectory renders a saved rollout; leave out "
                         f"{', '.join(k for k, v in given.items() if v is not None)}")
    try:
        if args.output:  # checked before the rollout, which may take a while
            check_video_options(args.width, args.height, args.fps, args.output)
            _check_output_file(args.output, "-o")
        if args.save_trajectory:
            _check_output_file(args.save_trajectory, "--save-trajectory")
        traj = Trajectory.load(args.trajectory) if args.trajectory else _render_rollout(args)
        if args.save_trajectory:
            traj.save(args.save_trajectory)
            print(f"wrote {args.save_trajectory}")
        if args.output:
            frames = render_trajectory(traj, args.width, args.height, args.camera, args.fps)
            write_video(frames, args.output, args.fps)
            print(f"wrote {args.output}: {len(frames)} frames, {len(frames) / args.fps:.1f} s")
    except RenderSetupError as e:
        raise SystemExit(f"error: {e}") from None


def cmd_gallery(args) -> None:
    from envs.builder import design_mjcf
    from mocha_torch.plots import plot_gallery
    from mocha_torch.render import RenderSetupError
    from mocha_torch.render.design_sets import gallery_entries
    from mocha_torch.render.frames import design_stills

    for name in ("max", "columns"):
        check_count(f"--{name}", getattr(args, name))
    if Path(args.output).suffix.lower() != ".png":
        raise SystemExit(f"error: the gallery is a picture: name it .png, not -o {args.output!r}")
    _check_output_file(args.output, "-o")
    robot, chosen = gallery_entries(args.set_file, args.max)
    try:
        images = list(design_stills([design_mjcf(robot, d) for d, _ in chosen], args.width, args.height))
    except RenderSetupError as e:
        raise SystemExit(f"error: {e}") from None
    plot_gallery(images, [label for _, label in chosen], args.output, args.columns,
                 title=f"{robot.name}: {len(chosen)} designs of {Path(args.set_file).name}, at one scale")
    print(f"wrote {args.output}: {len(chosen)} designs")


def cmd_explore(args) -> None:
    import time

    from mocha_torch.explorer import NoSearchError, build_page, serve

    if not 0 <= args.port < 65536:
        raise SystemExit(f"error: --port must be in 0..65535 (0: any free port), got {args.port}")
    try:
        if args.serve:
            build_page(args.run_dir, pictures=False)  # refuses an unsearched run before serving anything
            try:
                serve(args.run_dir, args.port, pictures=not args.no_pictures)
            except OSError as e:
                raise SystemExit(f"error: cannot serve on 127.0.0.1:{args.port} ({e.strerror or e}); "
                                 f"choose another --port") from None
            return
        output = Path(args.output or Path(args.run_dir) / "explorer.html")
        start = time.perf_counter()
        page = build_page(args.run_dir, pictures=not args.no_pictures)
    except (NoSearchError, RuntimeError) as e:
        raise SystemExit(f"error: {e}") from None
    _check_output_file(output, "-o")
    output.write_text(page)
    print(f"wrote {output} ({len(page) / 1e6:.1f} MB, {time.perf_counter() - start:.1f} s); open it in a browser")


def build_parser() -> argparse.ArgumentParser:
    from envs import ROBOTS, SPEC_FORMAT
    from mocha_torch.runner.config import PRESETS

    robot_help = f"a built-in robot ({', '.join(sorted(ROBOTS))}) or a robot file {SPEC_FORMAT} (docs/robots.md)"

    parser = argparse.ArgumentParser(prog="mocha-torch", description="Multi-objective robot co-design with hypernetworks.")
    sub = parser.add_subparsers(dest="command", required=True)

    # no abbreviations: `--seed` is a config option, not short for `--seeds`
    train = sub.add_parser("train", help="train the MDH (or MDMLP) with MO-PPO", add_help=False, allow_abbrev=False,
                           usage="mocha-torch train ROBOT [--preset P] [--config FILE] [--run-dir DIR] [--resume DIR] "
                                 "[--seeds N ...] [config options]",
                           description="Train a Multi-Objective Design Hypernetwork with MO-PPO. Later sources "
                                       "override earlier ones: defaults < preset < --config file < options. "
                                       "The config options follow this list.")
    train.add_argument("robot", type=_robot, nargs="?", help=robot_help)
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
                       help="train one run per seed side by side in this process, into RUN_DIR/seedN "
                            "(default RUN_DIR runs/ROBOT-ARCH-seedsN1-N2-...)")

    device_help = "torch device for the rollouts (default: the run's, or cpu without a GPU)"
    budget_help = ("Defaults: the gpu preset on a GPU, the cpu preset on the CPU (docs/search.md); options "
                   "override them.")
    for name, about, description in (
            ("pareto", "Design Pareto front of a trained run (NSGA-III), against random search",
             "NSGA-III over (w~, d), scored by its archive front and its re-evaluated Design Pareto set, "
             "against random search."),
            ("generalist", "the generalist design (TuRBO) and the per-objective specialists",
             "TuRBO over designs, maximising the hypervolume of each design's own front.")):
        search = sub.add_parser(name, help=about, description=f"{description} {budget_help}", add_help=False,
                                allow_abbrev=False, usage=f"mocha-torch {name} RUN_DIR [--device D] "
                                                          f"[--constraint EXPR ...] [search options]")
        search.add_argument("run_dir", nargs="?")
        search.add_argument("-h", "--help", action="store_true", help="show this help, then the search options")
        search.add_argument("--device", help=device_help)
        search.add_argument("--constraint", dest="constraints", action="append", default=[], metavar="EXPR",
                            help="a design constraint, e.g. 'bthigh + bshin <= 2.5' or 'mass < 30' (repeatable; "
                                 "docs/search.md lists the quantities); every chosen design satisfies them all")
    evaluate = sub.add_parser("evaluate", help="vector return of one design and trade-off, with its standard error")
    evaluate.add_argument("run_dir")
    evaluate.add_argument("--design", required=True, help="comma-separated design in [0,1]^design_dim")
    evaluate.add_argument("--tradeoff", required=True, help="comma-separated trade-off on the simplex")
    evaluate.add_argument("--trials", type=int, default=16, help="rollouts (default 16)")
    evaluate.add_argument("--steps", type=int, default=500, help="episode length (default 500)")
    evaluate.add_argument("--seed", type=int, default=0, help="reset-noise seed (default 0)")
    evaluate.add_argument("--device", help=device_help)

    video = sub.add_parser("render", help="video (.mp4 or .gif) of a rollout of one design and trade-off",
                           description="Roll out the deterministic policy H(w, d) of a trained run and render it "
                                       "with MuJoCo's offscreen renderer. The rollout can be saved with "
                                       "--save-trajectory (small) and rendered elsewhere with --trajectory.")
    video.add_argument("run_dir", nargs="?", help="the trained run (not with --trajectory)")
    video.add_argument("--design", help="comma-separated design in [0,1]^design_dim")
    video.add_argument("--tradeoff", help="comma-separated trade-off on the simplex (with --from-set: instead of "
                                          "the entry's w~)")
    video.add_argument("--from-set", metavar="FILE", help="design and w~ of an entry of RUN_DIR/pareto/front.json, "
                                                          "or a design of RUN_DIR/generalist/generalist.json (then "
                                                          "give --tradeoff)")
    video.add_argument("--index", type=int, help="which entry of --from-set (from 0)")
    video.add_argument("--trajectory", metavar="FILE", help="render a rollout saved with --save-trajectory; no run needed")
    video.add_argument("--save-trajectory", metavar="FILE", help="save the rollout (.npz: qpos per step, the MJCF)")
    video.add_argument("--no-video", action="store_true", help="only save the rollout (with --save-trajectory)")
    video.add_argument("-o", "--output", help="video file: .mp4 (needs imageio-ffmpeg) or .gif")
    video.add_argument("--steps", type=int, help="at most this many control steps (default: the whole episode)")
    video.add_argument("--seed", type=int, default=0, help="reset-noise seed, as evaluate's (default 0)")
    video.add_argument("--width", type=int, default=640, help="frame width in pixels (default 640)")
    video.add_argument("--height", type=int, default=480, help="frame height in pixels (default 480)")
    video.add_argument("--fps", type=float, default=30.0, help="frames per second of simulated time (default 30)")
    video.add_argument("--camera", help="a camera of the model (side); default: a camera that tracks the torso")
    video.add_argument("--device", help=device_help)

    gallery = sub.add_parser("gallery", help="picture of the designs of a saved set side by side (.png)",
                             description="Render the distinct designs of a Design Pareto front or of the generalist "
                                         "and specialists at their start pose, all from one distance, in one PNG.")
    gallery.add_argument("set_file", help="RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json")
    gallery.add_argument("-o", "--output", required=True, help="the picture (.png)")
    gallery.add_argument("--max", type=int, default=12, help="at most this many designs, evenly spaced along a "
                                                             "front (default 12)")
    gallery.add_argument("--columns", type=int, default=4, help="pictures per row (default 4)")
    gallery.add_argument("--width", type=int, default=320, help="width of each picture in pixels (default 320)")
    gallery.add_argument("--height", type=int, default=240, help="height of each picture in pixels (default 240)")

    explore = sub.add_parser("explore", help="interactive Pareto front of a searched run (one offline HTML page)",
                             description="Write one self-contained HTML page (plotly.js and the data inlined; it "
                                         "opens offline) of a run's Design Pareto front: linked 3-D/2-D front, "
                                         "parallel coordinates and table, each design's picture and MJCF, the "
                                         "generalist's fronts and the training curves. Needs mocha-torch pareto "
                                         "RUN_DIR first.")
    explore.add_argument("run_dir")
    explore.add_argument("-o", "--output", help="the page (default RUN_DIR/explorer.html)")
    explore.add_argument("--serve", action="store_true", help="serve the page on 127.0.0.1 instead, rebuilt on "
                                                              "each request; Ctrl-C stops")
    explore.add_argument("--port", type=int, default=8000, help="port of --serve (default 8000; 0: any free port)")
    explore.add_argument("--no-pictures", action="store_true", help="leave out the pictures of the designs "
                                                                    "(rendering needs EGL or OSMesa)")

    export = sub.add_parser("export-design", help="write the MJCF of one design")
    export.add_argument("robot", type=_robot, help=robot_help)
    export.add_argument("--design", required=True, help="comma-separated design in [0,1]^design_dim (1/3 is the original)")
    export.add_argument("-o", "--output", default="-", help="output file (default: stdout)")
    parser.commands = sub.choices  # name -> its parser, for errors that name the command's own options
    return parser


def _keep_vector_values(argv: list[str]) -> list[str]:
    """`--tradeoff -0.5,1.5,0` -> `--tradeoff=-0.5,1.5,0`: argparse reads a value starting with '-' as an option."""
    out = list(argv)
    for i in range(len(out) - 2, -1, -1):
        if out[i] in VECTOR_OPTIONS and out[i + 1].startswith("-") and out[i + 1][1:2] in "0123456789.":
            out[i:i + 2] = [f"{out[i]}={out[i + 1]}"]
    return out


def main(argv: list[str] | None = None) -> None:
    if hasattr(sys.stdout, "reconfigure"):  # a file name that is not UTF-8 is printed escaped, not an error
        sys.stdout.reconfigure(errors="backslashreplace")
    parser = build_parser()
    args, unknown = parser.parse_known_args(_keep_vector_values(sys.argv[1:] if argv is None else argv))
    if args.command in CONFIG_COMMANDS:  # what argparse did not take are config options, for tyro
        first = "robot" if args.command == "train" else "run_dir"
        if args.help:
            parser.commands[args.command].print_help()
            print()
        elif getattr(args, first) is None:
            parser.commands[args.command].error(f"the following arguments are required: {first}")
        options, unknown = unknown + ["--help"] * args.help, []
    if unknown:  # argparse alone would print the top-level usage and no hint
        import difflib

        command = parser.commands[args.command]
        close = difflib.get_close_matches(unknown[0].split("=")[0], list(command._option_string_actions), 1)
        hint = f" (did you mean {close[0]}?)" if close else f"; mocha-torch {args.command} --help lists every option"
        command.error(f"unrecognized arguments: {' '.join(unknown)}{hint}")
    try:
        if getattr(args, "help", False):  # tyro prints the config options and exits
            if args.command == "train":
                train_config(args.robot or "cheetah", args.preset, args.config, options)
            from mocha_torch.search.design_front import ParetoConfig
            from mocha_torch.search.generalist import GeneralistConfig

            search_config(args, {"pareto": ParetoConfig, "generalist": GeneralistConfig}[args.command], options)
        if args.command == "train":
            cmd_train(args, options)
        elif args.command in ("pareto", "generalist"):
            {"pareto": cmd_pareto, "generalist": cmd_generalist}[args.command](args, options)
        elif args.command == "export-design":
            cmd_export_design(args)
        else:
            {"evaluate": cmd_evaluate, "render": cmd_render, "gallery": cmd_gallery,
             "explore": cmd_explore}[args.command](args)
    except SystemExit as e:
        raise (_one_line(e.code) if isinstance(e.code, str) else e) from None
    except ValueError as e:  # bad input: one clear line, no traceback
        raise _one_line(f"error: {e}") from None
    except OSError as e:  # a file that cannot be read or written (permissions, a full disk)
        raise _one_line(f"error: {e.strerror or e}: {e.filename or ''}; check the path, its permissions "
                        f"and the free disk space") from None
    except MemoryError as e:  # sizes this machine cannot hold
        raise _one_line(f"error: out of memory ({e or 'no detail'}); ask for less: fewer worlds, designs, "
                        f"trade-offs, steps or frames") from None


def _one_line(error: str) -> SystemExit:
    """The exit of a refused command: its error on one line, a newline in a value it echoes shown as \\n."""
    return SystemExit(error.replace("\n", "\\n"))


if __name__ == "__main__":
    main()
