"""`mocha-torch pareto` and `mocha-torch generalist`: a trained run's searches, their budgets from the
device's preset and the search options (parsed by tyro)."""

from __future__ import annotations

from mocha_torch.cli.inputs import DEVICE_HELP, check_device, device_note


def add_search_parsers(sub) -> None:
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
        search.add_argument("--device", help=DEVICE_HELP)
        search.add_argument("--constraint", dest="constraints", action="append", default=[], metavar="EXPR",
                            help="a design constraint, e.g. 'bthigh + bshin <= 2.5' or 'mass < 30' (repeatable; "
                                 "docs/search.md lists the quantities); every chosen design satisfies them all")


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


def search_run(args, cls, options: list[str], first_option: str):
    """The run of `pareto` / `generalist` and its search config, with the device and budget chosen printed."""
    from mocha_torch.runner.run import load_run
    from mocha_torch.search.constraints import ConstraintSet
    from mocha_torch.search.presets import preset_name

    if args.help:  # tyro prints the search options and exits
        search_config(args, cls, options)
    check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    preset = preset_name(run.policy.device)
    cfg = search_config(args, cls, options, preset)
    ConstraintSet(run.robot, cfg.constraints)  # refuses an unreadable one before it is printed
    print(f"{device_note(run.policy.device)}; budget ({preset}): {cfg.describe()}; pass {first_option} etc. to change it",
          flush=True)
    return run, cfg


def cmd_pareto(args, options: list[str]) -> None:
    from mocha_torch.search.design_front import ParetoConfig, design_front
    from mocha_torch.search.reports import write_pareto

    run, cfg = search_run(args, ParetoConfig, options, "--pop-size")
    # Files are rewritten after every seed but the last, so a search stopped later keeps them.
    result = design_front(run, cfg, on_seed=lambda partial: write_pareto(run, partial, tensorboard=False))
    out = write_pareto(run, result)
    summary = result.summary
    front, sets = summary.archive_front, summary.design_pareto_set
    print(f"archive front (every evaluation): hypervolume {front.nsga3.hypervolume.mean:.4g} "
          f"(random search {front.random.hypervolume.mean:.4g}), spacing {front.nsga3.spacing.mean:.4g}, "
          f"{front.nsga3.size.mean:.0f} points; Design Pareto set (re-evaluated): hypervolume "
          f"{sets.nsga3.hypervolume.mean:.4g} (random search {sets.random.hypervolume.mean:.4g}, tied w~=w* "
          f"{sets.tied.hypervolume.mean:.4g}), spacing {sets.nsga3.spacing.mean:.4g}; files in {out}")


def cmd_generalist(args, options: list[str]) -> None:
    from mocha_torch.search.generalist import GeneralistConfig, generalist
    from mocha_torch.search.reports import write_generalist

    run, cfg = search_run(args, GeneralistConfig, options, "--batch")
    result = generalist(run, cfg)
    out = write_generalist(run, result)
    hv = ", ".join(f"{k} {v:.4g}" for k, v in result.front_hypervolumes.items())
    print(f"fixed-design front hypervolumes: {hv}; TuRBO evaluated {len(result.designs)} designs in "
          f"{result.search_s:.0f} s ({result.stopped}); files in {out}")

