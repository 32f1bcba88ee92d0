"""The command line: `mocha-torch train | pareto | generalist | evaluate | render | gallery | explore | export |
export-design`.

One module per command family adds its commands' parsers and holds their bodies, `cmd_NAME` for
command NAME (`main` finds it here, by name). A new family is a module, its parsers and bodies
imported below in one line, and its parsers named in `PARSERS`.
"""

from __future__ import annotations

import argparse
import sys

from mocha_torch.cli.export import add_export_parsers, cmd_export, cmd_export_design
from mocha_torch.cli.search import add_search_parsers, cmd_generalist, cmd_pareto, search_config, search_run
from mocha_torch.cli.train import add_train_parsers, cmd_train, train_config
from mocha_torch.cli.view import add_view_parsers, cmd_evaluate, cmd_explore, cmd_gallery, cmd_render

PARSERS = (add_train_parsers, add_search_parsers, add_view_parsers, add_export_parsers)
"""In the order `mocha-torch --help` lists their commands."""
CONFIG_COMMANDS = {"train": "robot", "pareto": "run_dir", "generalist": "run_dir"}
"""Commands whose config options (every field of their config dataclass) tyro parses, and their
positional argument; their bodies take the options too."""
VECTOR_OPTIONS = ("--design", "--tradeoff")

__all__ = ["build_parser", "cmd_evaluate", "cmd_explore", "cmd_export", "cmd_export_design", "cmd_gallery",
           "cmd_generalist", "cmd_pareto", "cmd_render", "cmd_train", "main", "search_config", "search_run",
           "train_config"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mocha-torch", description="Multi-objective robot co-design with hypernetworks.")
    sub = parser.add_subparsers(dest="command", required=True)
    for add_parsers in PARSERS:
        add_parsers(sub)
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
        first = CONFIG_COMMANDS[args.command]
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
    body = globals()[f"cmd_{args.command.replace('-', '_')}"]
    try:
        body(args, options) if args.command in CONFIG_COMMANDS else body(args)
    except SystemExit as e:
        raise (_one_line(e.code) if isinstance(e.code, str) else e) from None
    except ValueError as e:  # bad input: one clear line, no traceback
        raise _one_line(f"error: {e}") from None
    except OSError as e:  # a file that cannot be read or written (permissions, a full disk): files.writing names it
        where = f": {e.filename}" if e.filename else ""
        raise _one_line(f"error: {e.strerror or e}{where}; check the path, its permissions and the free disk "
                        f"space") from None
    except MemoryError as e:  # sizes this machine cannot hold
        raise _one_line(f"error: out of memory ({e or 'no detail'}); ask for less: fewer worlds, designs, "
                        f"trade-offs, steps or frames") from None


def _one_line(error: str) -> SystemExit:
    """The exit of a refused command: its error on one line, a newline in a value it echoes shown as \\n."""
    return SystemExit(error.replace("\n", "\\n"))
