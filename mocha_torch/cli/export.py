"""The commands that take a design out of mocha-torch: `export` (the robot with its controller, a
bundle) and `export-design` (the robot's MJCF)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mocha_torch.cli.inputs import check_writable, parse_vector, robot_argument, robot_help
from mocha_torch.cli.rollouts import add_pair_options, add_rollout_options, check_rollout_options, run_and_pair
from mocha_torch.files import write_text, writing


def add_export_parsers(sub) -> None:
    bundle = sub.add_parser("export", help="the robot and its controller for use outside mocha-torch: robot.xml, "
                                           "policy.onnx, bundle.json",
                            description="Write one design's MJCF (robot.xml), the deterministic policy H(w~, d) "
                                        "as ONNX with the observation normaliser inside (policy.onnx: raw "
                                        "observation in, control out) and bundle.json (design, trade-off, "
                                        "observation layout, timestep, evaluate's returns) into a folder "
                                        "(docs/export.md). Needs pip install 'mocha-torch[export]'.")
    bundle.add_argument("run_dir", help="the trained run")
    add_pair_options(bundle)
    bundle.add_argument("-o", "--output", required=True, metavar="DIR", help="the bundle's folder (created)")
    add_rollout_options(bundle)

    export = sub.add_parser("export-design", help="write the MJCF of one design")
    export.add_argument("robot", type=robot_argument, help=robot_help())
    export.add_argument("--design", required=True, help="comma-separated design in [0,1]^design_dim (1/3 is the original)")
    export.add_argument("-o", "--output", default="-", help="output file (default: stdout)")


def cmd_export(args) -> None:
    """A bundle of one (trade-off, design): robot.xml, policy.onnx, bundle.json (docs/export.md)."""
    from mocha_torch.extras import MissingExtraError, require

    try:
        require("export", "mocha-torch export")
    except MissingExtraError as e:
        raise SystemExit(f"error: {e}") from None
    from mocha_torch.export import export_bundle
    from mocha_torch.export.bundle import check_folder

    check_rollout_options(args)
    check_writable(check_folder(args.output), "-o")  # before the rollouts and the ONNX check
    run, tradeoff, design = run_and_pair(args)
    source = {"set": str(Path(args.from_set).absolute()), "index": args.index} if args.from_set else {}
    try:
        bundle = export_bundle(run, tradeoff, design, args.output, args.trials, args.seed, args.steps, source)
    except RuntimeError as e:
        raise SystemExit(f"error: {e}") from None
    policy = bundle["policy"]
    returns = ", ".join(f"{n} {m:.1f} +- {bundle['returns']['standard_error'][n]:.1f}"
                        for n, m in bundle["returns"]["mean"].items())
    print(f"wrote {args.output}: robot.xml, policy.onnx ({policy['parameters']:,} parameters; ONNX Runtime's "
          f"actions within {policy['onnx_check']['max_abs_difference']:.1e} of mocha-torch's), bundle.json; "
          f"return over {args.trials} rollouts: {returns}")


def cmd_export_design(args: argparse.Namespace) -> None:
    import mocha_torch as mt

    xml = mt.design_mjcf(args.robot, parse_vector(args.design, "design"))
    if args.output == "-":
        with writing(getattr(sys.stdout, "name", "stdout")):  # "<stdout>", redirected to a full disk too
            sys.stdout.write(xml)
            sys.stdout.flush()
    else:
        try:
            write_text(args.output, xml)
        except OSError as e:
            raise SystemExit(f"error: cannot write -o {args.output} ({e.strerror or e}); "
                             f"check that its folder exists and is writable") from None
        print(f"wrote {args.output}")
