"""Search budgets chosen by the rollout device: `gpu` and `cpu`.

A search config dataclass (`ParetoConfig`, `GeneralistConfig`) holds the `gpu` budget as its
defaults (the MOCHA authors' settings) and names its presets in `PRESETS: ClassVar[dict[str,
dict]]`, each the fields that preset changes (`"gpu": {}`). Options given on the command line
override the preset's fields.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

import torch

Config = TypeVar("Config")


def preset_name(device: torch.device | str) -> str:
    """The preset for rollouts on `device`: `gpu` for a CUDA device, else `cpu`."""
    return "gpu" if torch.device(device).type == "cuda" else "cpu"


def default_device() -> str:
    """`cuda` where torch sees a GPU, else `cpu`."""
    return "cuda" if torch.cuda.is_available() else "cpu"


def preset_config(cls: type[Config], name: str, **overrides) -> Config:
    """`cls`'s defaults with preset `name`'s fields, then `overrides`."""
    return dataclasses.replace(cls(), **{**cls.PRESETS[name], **overrides})
