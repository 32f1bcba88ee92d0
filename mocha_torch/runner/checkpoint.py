"""Checkpoint files: written atomically, versioned, loaded with `weights_only=True` (the config of an
earlier format version migrated, `migrations.py`), and refused with an explanation when they are
truncated, foreign, newer, or of another robot or network."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

import torch

from mocha_torch.files import writing
from mocha_torch.runner.migrations import FORMAT_VERSION, saved_config

FORMAT = "mocha-torch-checkpoint"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used, with what it is and what to do."""


def save_checkpoints(paths: Sequence[str | Path], payloads: Sequence[dict[str, Any]]) -> None:
    """Write each payload to its path via a temporary file and a rename, so a kill never leaves half
    a file: every temporary file first, then every rename. The checkpoints of seeds trained together
    (one per seed's run directory) so stay at one iteration: a kill between two renames leaves the
    rest complete beside their checkpoints, and `load_checkpoints` finishes them."""
    temporary = [_temporary(Path(path)) for path in paths]
    for tmp, payload in zip(temporary, payloads, strict=True):
        with writing(tmp), open(tmp, "wb") as f:  # a file object: a failed write is an OSError, not torch's RuntimeError
            torch.save({"format": FORMAT, "format_version": FORMAT_VERSION, **payload}, f)
    for tmp, path in zip(temporary, paths):
        os.replace(tmp, path)


def load_checkpoints(paths: Sequence[Path]) -> list[dict[str, Any]]:
    """The checkpoints of seeds trained together (`load_checkpoint` each), at one iteration. Where a
    save was killed between its renames (`save_checkpoints`), the seeds left behind take their
    complete temporary files, at the others' iteration; seeds at other iterations otherwise are refused."""
    states = [load_checkpoint(path) for path in paths]
    latest = max(state["iteration"] for state in states)
    for i, path in enumerate(paths):
        tmp = _temporary(path)
        if states[i]["iteration"] < latest and tmp.is_file():
            try:
                pending = load_checkpoint(tmp)
            except CheckpointError:
                continue  # half written: this seed stays behind, refused below
            if pending["iteration"] == latest:
                os.replace(tmp, path)
                states[i] = pending
    iterations = {str(path): state["iteration"] for path, state in zip(paths, states)}
    if len(set(iterations.values())) > 1:
        raise CheckpointError(f"the seeds trained together are at different iterations ({iterations}): they "
                              f"continue together only from one iteration; resume each seed's run directory on "
                              f"its own (mocha-torch train ROBOT --resume RUN_DIR/seedN)")
    return states


def _temporary(path: Path) -> Path:
    return path.with_name(path.name + ".tmp")


def load_checkpoint(path: str | Path, robot: str | None = None, arch: str | None = None) -> dict[str, Any]:
    """Load and check a checkpoint, its config (nested) as `FORMAT_VERSION` holds it; `robot`/`arch`,
    if given, must match the one it was made with."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}: train first (mocha-torch train ROBOT --run-dir ...) "
                              f"or point at a run directory that has checkpoint.pt")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001: on an empty or random file torch.load raises IndexError, KeyError, ...
        reason = (str(e).splitlines() or [""])[0].split(". ")[0][:120]
        raise CheckpointError(
            f"{path} is truncated or is not a torch checkpoint ({type(e).__name__}: {reason}); "
            f"resume from an earlier checkpoint_<iteration>.pt of the run, or start a new run"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is a torch file but not a mocha-torch checkpoint; "
                              f"pass the checkpoint.pt of a mocha-torch run directory")
    version = payload.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise CheckpointError(f"{path} has checkpoint format version {version!r}, this mocha-torch reads versions "
                              f"1 to {FORMAT_VERSION}; use the mocha-torch version that wrote it")
    config = payload.get("config")
    if not isinstance(config, dict) or not {"robot", "arch"} <= set(config):
        raise CheckpointError(f"{path} is a mocha-torch checkpoint without its training config (damaged or "
                              f"hand-edited); resume from an earlier checkpoint_<iteration>.pt of the run, "
                              f"or start a new run")
    _check_entries(payload, path)
    try:
        payload["config"] = saved_config(config, version).to_dict()
    except (ValueError, TypeError) as e:
        raise CheckpointError(f"{path} holds a training config that is not valid ({e}); {DAMAGED}") from None
    payload["format_version"] = FORMAT_VERSION
    for key, expected in (("robot", robot), ("arch", arch)):
        if expected is not None and config[key] != expected:
            raise CheckpointError(f"{path} was trained with {key}={config[key]!r}, not {expected!r}; "
                                  f"use a checkpoint trained with {key}={expected!r}, "
                                  f"or load this one with {key}={config[key]!r}")
    return payload


DAMAGED = "resume from an earlier checkpoint_<iteration>.pt of the run, or start a new run"


def damaged(path: Path, error: Exception) -> CheckpointError:
    """The error for a checkpoint whose entries do not fit the networks, env or optimiser built
    from its config: `error` in one line, and what to do."""
    return CheckpointError(f"{path} is damaged ({type(error).__name__}: {' '.join(str(error).split())[:200]}); "
                           f"{DAMAGED}")
ENTRIES = {"dims": dict, "iteration": int, "env_steps": int, "ppo": dict, "normalizer": dict}
"""Entries every checkpoint has, and their types (a run's `load_run` reads them all)."""


def _check_entries(payload: dict[str, Any], path: Path) -> None:
    """Refuse a checkpoint that lacks an entry or holds NaN or inf."""
    for key, kind in ENTRIES.items():
        if not isinstance(payload.get(key), kind) or isinstance(payload.get(key), bool):
            raise CheckpointError(f"{path} is damaged: its {key!r} is {type(payload.get(key)).__name__}, "
                                  f"not {kind.__name__}; {DAMAGED}")
    bad = next(_non_finite(payload), None)
    if bad is not None:
        raise CheckpointError(f"{path} is damaged: {bad} holds NaN or inf; {DAMAGED}")


def _non_finite(tree, where: str = ""):
    """The entries of `tree` (nested dicts and lists) that are floats or float tensors with NaN or inf."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _non_finite(value, f"{where}{key}.")
    elif isinstance(tree, (list, tuple)):
        for i, value in enumerate(tree):
            yield from _non_finite(value, f"{where}{i}.")
    elif isinstance(tree, torch.Tensor) and tree.is_floating_point() and not bool(torch.isfinite(tree).all()):
        yield where.rstrip(".")
    elif isinstance(tree, float) and not math.isfinite(tree):
        yield where.rstrip(".")
