"""Checks shared by the config dataclasses and the commands: a `Literal` field holds one of its
values, a count is positive, every count and tuple of a search config is valid; and the checks of a
user's numbers: trade-offs on the simplex, designs in [0, 1], anything given as a tensor."""

from __future__ import annotations

import dataclasses
import functools
import typing

import torch
from torch import Tensor

SIMPLEX_ATOL = 1e-5
"""How far a trade-off's sum may stray from 1 and still count as on the simplex."""


@functools.lru_cache(maxsize=None)
def field_choices(cls: type) -> dict[str, tuple]:
    """`{field: its Literal values}` for the fields of dataclass `cls` typed `Literal[...]`."""
    hints = typing.get_type_hints(cls)
    return {f.name: typing.get_args(hints[f.name]) for f in dataclasses.fields(cls)
            if typing.get_origin(hints[f.name]) is typing.Literal}


def check_choices(config) -> None:
    """A ValueError naming the field, the value and the valid ones, for the first `Literal` field
    of dataclass instance `config` that holds none of its values."""
    for name, valid in field_choices(type(config)).items():
        value = getattr(config, name)
        if value not in valid:
            raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")


def check_count(name: str, value: int, low: int = 1) -> None:
    """Refuse a count (`low` 1) or a seed (`low` 0) outside `low..MAX_COUNT`, before any work."""
    from mocha_torch.sim import MAX_COUNT

    if value < low:
        raise ValueError(f"{name} must be a {'positive' if low else 'non-negative'} integer, got {value}")
    if value > MAX_COUNT:
        raise ValueError(f"{name} {value} is too large: at most {MAX_COUNT}")


def check_search_fields(config) -> None:
    """Every integer of search config `config` a count (a seed may be 0), and every tuple but
    `constraints` non-empty."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if value == () and f.name != "constraints":
            raise ValueError(f"{f.name} needs at least one value")
        for number in (v for v in (value if isinstance(value, tuple) else (value,)) if type(v) is int):
            check_count(f.name, number, 0 if f.name in ("seed", "seeds") else 1)


def as_float_tensor(value, name: str, device) -> Tensor:
    """`value` (a tensor, array or nested list of numbers) as a float32 tensor on `device`; a
    TypeError naming `name` for anything else (text, None, ragged lists, a tensor without data)."""
    try:
        tensor = torch.as_tensor(value, device=device)
    except (TypeError, ValueError, RuntimeError, NotImplementedError, OverflowError) as e:
        raise TypeError(f"{name} must be numbers (a tensor, array or list of one shape); got "
                        f"{type(value).__name__} ({str(e)[:100]})") from None
    if tensor.is_complex():  # a cast would drop the imaginary part without a word
        raise TypeError(f"{name} must be real numbers; got {tensor.dtype}")
    return tensor.to(torch.float32)


def _check_rows(x: Tensor, width: int | None, what: str, width_name: str, entry: str, allowed: str) -> None:
    """Raise ``ValueError`` unless ``x [..., width]`` has the width and only finite entries."""
    if x.dim() == 0 or (width is not None and x.shape[-1] != width):
        raise ValueError(f"{what} have wrong width: expected shape [..., {width or width_name}], got "
                         f"{tuple(x.shape)}; pass one {entry} in the last axis")
    if not bool(torch.isfinite(x).all()):
        raise ValueError(f"{what} contain NaN or inf; pass {allowed}")


def check_tradeoffs(w: Tensor, n_obj: int | None = None) -> None:
    """Raise ``ValueError`` unless ``w [..., n_obj]`` is finite and on the simplex.

    Validates user input (it reads values back to the host); keep it out of hot paths.
    """
    _check_rows(w, n_obj, "trade-offs", "n_obj", "weight per objective", "finite weights on the simplex")
    if bool((w < 0).any()):
        raise ValueError(
            f"trade-offs are off the simplex: negative entries (min {float(w.min()):.3g}); "
            "clip at 0 and renormalise: w = w.clamp_min(0); w = w / w.sum(-1, keepdim=True)"
        )
    err = (w.double().sum(-1) - 1).abs()
    if bool((err > SIMPLEX_ATOL).any()):
        raise ValueError(
            f"trade-offs are off the simplex: rows must sum to 1 within {SIMPLEX_ATOL:g}, "
            f"worst is off by {float(err.max()):.3g}; renormalise: w = w / w.sum(-1, keepdim=True)"
        )


def check_designs(d: Tensor, design_dim: int | None = None) -> None:
    """Raise ``ValueError`` unless ``d [..., design_dim]`` is finite and inside ``[0, 1]``.

    Validates user input (it reads values back to the host); keep it out of hot paths.
    """
    _check_rows(d, design_dim, "designs", "design_dim", "coordinate per design dimension", "finite designs in [0, 1]")
    if bool(((d < 0) | (d > 1)).any()):
        raise ValueError(
            f"designs lie outside [0, 1] (range {float(d.min()):.3g}..{float(d.max()):.3g}); "
            "designs are normalised coordinates: rescale them to the unit box or d.clamp(0, 1)"
        )


def check_tensor(value, name: str, expected: tuple[int, ...], dims: str, device: torch.device, fix: str) -> None:
    """Raise unless `value` is a finite real tensor of shape `expected` on `device`; `fix` says what to do."""
    if not isinstance(value, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor of shape {expected}; got {type(value).__name__}.")
    if tuple(value.shape) != expected:
        raise ValueError(f"{name} must have shape {expected} {dims}; got {tuple(value.shape)}.")
    if value.device != device:
        raise ValueError(f"{name} are on {value.device} but the env is on {device}; move them with .to('{device}').")
    if value.is_complex():
        raise TypeError(f"{name} must be real numbers; got {value.dtype}.")
    if not bool(torch.isfinite(value).all()):
        raise ValueError(f"{name} contain NaN or inf; {fix}.")
