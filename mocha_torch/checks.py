"""Checks shared by the config dataclasses and the commands: a `Literal` field holds one of its
values, a count is positive, and every count and tuple of a search config is valid."""

from __future__ import annotations

import dataclasses
import functools
import typing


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
