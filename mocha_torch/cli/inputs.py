"""The command-line input checks the commands share (vectors, robots, devices, output paths), and how
they name the device they chose."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import torch

DEVICE_HELP = "torch device for the rollouts (default: the run's, or cpu without a GPU)"


def robot_help() -> str:
    from envs import ROBOTS, SPEC_FORMAT

    return f"a built-in robot ({', '.join(sorted(ROBOTS))}) or a robot file {SPEC_FORMAT} (docs/robots.md)"


def parse_vector(text: str, name: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise SystemExit(f"error: --{name} must be comma-separated numbers, e.g. 0.1,0.2,0.3,0.4,0.5,0.6; got {text!r}")


def robot_argument(text: str) -> str:
    """A `robot` argument: a built-in robot's name, or a robot file `path/to/robot.py:NAME`, loaded
    and checked now; a file is recorded by its absolute path, so that the run finds it again."""
    from envs import RobotDefinitionError, get_robot

    try:
        return get_robot(text).name
    except RobotDefinitionError as e:
        raise argparse.ArgumentTypeError(f"{e} (docs/robots.md)") from None
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def device_note(device: torch.device | str) -> str:
    """`device cpu (torch sees no GPU)`, `device cuda:0`: the device a command chose, for its output."""
    device = torch.device(device)
    return f"device {device}" + ("" if device.type == "cuda" or torch.cuda.is_available() else " (torch sees no GPU)")


def check_device(device: str | None, fix: str = "use --device cpu") -> None:
    """Refuse a `--device` that torch cannot use here, before anything is built."""
    if device is None:
        return
    if device != "cpu" and device != "cuda" and not device.startswith("cuda:"):
        raise SystemExit(f"error: --device {device} is not supported; use --device cpu or --device cuda")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"error: --device {device} was asked for but torch sees no GPU (CPU-only torch build or "
                         f"no driver); {fix}")


def check_writable(directory: Path, option: str) -> None:
    """Create `directory` if needed and make sure files can be written there, before any work."""
    probe = directory / ".mocha-torch-write-test"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as e:
        raise SystemExit(f"error: cannot write to {option} {directory} ({e.strerror or e}); "
                         f"choose a writable directory") from None


def check_output_file(path: str, option: str) -> None:
    """Refuse an output file that is a folder, that exists and cannot be written, or that does not
    exist and whose folder cannot be written, before any work."""
    if Path(path).is_dir():
        raise SystemExit(f"error: {option} {path} is a folder; name a file (in it or elsewhere)")
    if not Path(path).exists():
        check_writable(Path(path).absolute().parent, option)
    elif not os.access(path, os.W_OK):
        raise SystemExit(f"error: cannot write {option} {path} (permission denied); choose a writable file")
