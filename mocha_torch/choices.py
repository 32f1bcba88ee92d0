"""Fields typed `Literal[...]` hold one of their values: one check for every config dataclass."""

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
