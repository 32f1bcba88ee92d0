"""Command-line options for a config dataclass, parsed by tyro: one `--name V` per field, the
field's docstring as its help, a `Literal` field's values as its choices, and the preset (or a
saved run's config) as the defaults, as in `tyro.cli(Config, default=preset)`.

Two readings differ from tyro's own: an integer may be written `3e8` (a whole number in
exponent form, as step budgets are), and a boolean is `true` / `false` in any case (or 1, 0,
yes, no), as in the JSON config files. Layer widths are tyro's: `--network.base-hidden 64 64`.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, TypeVar

Config = TypeVar("Config")

def _registry():
    import tyro
    from tyro.constructors import ConstructorRegistry, PrimitiveConstructorSpec

    from mocha_torch.runner.config import read_bool, read_int

    registry = ConstructorRegistry()

    @registry.primitive_rule
    def _numbers_and_switches(info) -> PrimitiveConstructorSpec | None:
        if info.type is int:
            return PrimitiveConstructorSpec(nargs=1, metavar="INT", instance_from_str=lambda a: read_int(a[0]),
                                            is_instance=lambda x: isinstance(x, int) and not isinstance(x, bool),
                                            str_from_instance=lambda x: [str(x)])
        if info.type is bool:
            return PrimitiveConstructorSpec(nargs=1, metavar="{true,false}", instance_from_str=lambda a: read_bool(a[0]),
                                            is_instance=lambda x: isinstance(x, bool),
                                            str_from_instance=lambda x: [str(x).lower()])
        return None

    return tyro, registry


def parse_options(cls: type[Config], default: Config, args: list[str], prog: str, description: str = "",
                  hidden: tuple[str, ...] = ()) -> Config:
    """`default` with the options in `args` applied; the fields in `hidden` get no option (the
    command takes them otherwise). On a malformed option or `--help`, tyro prints the error or the
    help and exits; a ValueError of the config's own checks reaches the caller (tyro would box
    it), since tyro fills an unchecked twin of `cls` that is checked afterwards."""
    tyro, registry = _registry()
    fields = {f.name: f for f in dataclasses.fields(cls)}
    twin = type(cls.__name__, (cls,), {
        "__post_init__": lambda self: None, "__doc__": cls.__doc__, "__module__": cls.__module__,
        "__annotations__": {name: Annotated[fields[name].type, tyro.conf.Suppress] for name in hidden},
        **{name: dataclasses.field(default=getattr(default, name)) for name in hidden}})
    parsed = tyro.cli(dataclasses.dataclass(twin), default=default, args=args, prog=prog, description=description,
                      registry=registry, config=(tyro.conf.FlagConversionOff,))
    return cls(**{name: getattr(parsed, name) for name in fields})


def to_options(overrides: dict[str, Any]) -> list[str]:
    """Flat config overrides `{name or group.name: value}` as the options `parse_options` reads."""
    def words(value: Any) -> list[str]:
        if isinstance(value, tuple):
            return [str(v) for v in value]
        return [str(value).lower() if isinstance(value, bool) else str(value)]

    return [word for name, value in overrides.items() for word in (f"--{name.replace('_', '-')}", *words(value))]


def given_fields(config: Any, default: Any, prefix: str = "") -> dict[str, tuple[Any, Any]]:
    """`{name or group.name: (value, default)}` for the fields where `config` differs from `default`."""
    out = {}
    for f in dataclasses.fields(config):
        value, base = getattr(config, f.name), getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            out.update(given_fields(value, base, f"{prefix}{f.name}."))
        elif value != base:
            out[prefix + f.name] = (value, base)
    return out
