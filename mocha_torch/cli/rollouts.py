"""What the commands that roll out one (trade-off, design) of a run share (`evaluate`, `render`,
`export`): their options, the checks of those options, and the run and pair they name."""

from __future__ import annotations

import argparse

from mocha_torch.checks import check_count
from mocha_torch.cli.inputs import DEVICE_HELP, check_device, device_note, parse_vector


def add_pair_options(parser: argparse.ArgumentParser) -> None:
    """The (trade-off, design) options of `render` and `export` (`run_and_pair` reads them)."""
    parser.add_argument("--design", help="comma-separated design in [0,1]^design_dim")
    parser.add_argument("--tradeoff", help="comma-separated trade-off on the simplex (with --from-set: instead of "
                                           "the entry's w~)")
    parser.add_argument("--from-set", metavar="FILE", help="design and w~ of an entry of RUN_DIR/pareto/front.json, "
                                                           "or a design of RUN_DIR/generalist/generalist.json (then "
                                                           "give --tradeoff)")
    parser.add_argument("--index", type=int, help="which entry of --from-set (from 0)")


def add_rollout_options(parser: argparse.ArgumentParser) -> None:
    """The rollout options of `evaluate` and `export`'s returns."""
    parser.add_argument("--trials", type=int, default=16, help="rollouts (default 16)")
    parser.add_argument("--steps", type=int, default=500, help="episode length (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="reset-noise seed (default 0)")
    parser.add_argument("--device", help=DEVICE_HELP)


def check_rollout_options(args) -> None:
    """Refuse `--trials`, `--steps` or `--seed` out of range (`evaluate`'s and `export`'s), before any work."""
    for name, low in (("trials", 1), ("steps", 1), ("seed", 0)):
        check_count(f"--{name}", getattr(args, name), low)


def run_and_pair(args):
    """The run and the (trade-off, design) that `render` and `export` take: --design and --tradeoff,
    or an entry of --from-set (its w~, unless --tradeoff is given). Names the run's device."""
    from mocha_torch.render.design_sets import set_entry
    from mocha_torch.runner.run import load_run

    if (args.from_set is None) != (args.index is None):
        raise SystemExit("error: --from-set FILE and --index I go together")
    if args.from_set and args.design:
        raise SystemExit("error: --from-set gives the design; leave out --design")
    if not args.from_set and (args.design is None or args.tradeoff is None):
        raise SystemExit("error: give --design and --tradeoff, or --from-set FILE --index I")
    design = parse_vector(args.design, "design") if args.design is not None else None
    tradeoff = parse_vector(args.tradeoff, "tradeoff") if args.tradeoff is not None else None
    check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    print(device_note(run.policy.device), flush=True)
    if args.from_set:
        design, w_tilde = set_entry(args.from_set, args.index, run.robot)
        tradeoff = w_tilde if tradeoff is None else tradeoff
        if tradeoff is None:
            raise SystemExit(f"error: the entries of {args.from_set} are designs without a trade-off; "
                             f"give one with --tradeoff")
    return run, tradeoff, design
