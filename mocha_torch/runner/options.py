"""A config dataclass read from text by tyro: command-line options (`parse_options`: one `--name V`
per field, the field's docstring as its help, a `Literal` field's values as its choices, the
preset or a saved run's config as the defaults), and fields given as values (`build_config`: a
JSON config file's, a saved run's, a preset's), each read by tyro's constructor for its type.

Two readings are added to tyro's own: an integer may be written `3e8` (a whole number in exponent
form, as step budgets are), and a boolean is `true` / `false` in any case (or 1, 0, yes, no). Layer
widths are tyro's: `--network.base-hidden 64 64`, `[64, 64]` in a JSON file.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

from mocha_torch.files import read_text
from mocha_torch.runner.config import TrainConfig, flat_fields, flatten, groups

Config = TypeVar("Config")
TRUE_WORDS, FALSE_WORDS = ("true", "1", "yes"), ("false", "0", "no")


def read_bool(text: str) -> bool:
    """`true` / `false` in any case, or 1, 0, yes, no; a ValueError for anything else."""
    if text.lower() not in TRUE_WORDS + FALSE_WORDS:
        raise ValueError(f"{text!r} is not true or false")
    return text.lower() in TRUE_WORDS


def read_int(text: str) -> int:
    """A whole number: `12`, `-3` or `3e8`; a ValueError for `2.5`, `1e-3`, inf or text."""
    try:
        value = float(text) if "e" in text.lower() else int(text)
        if isinstance(value, float) and not value.is_integer():  # inf and nan too
            raise ValueError
    except ValueError:
        raise ValueError(f"{text!r} is not a whole number (like 8 or 3e8)") from None
    return int(value)


@functools.cache
def _registry():
    from tyro.constructors import ConstructorRegistry, PrimitiveConstructorSpec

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

    return registry


def parse_options(cls: type[Config], default: Config, args: list[str], prog: str, description: str = "",
                  hidden: tuple[str, ...] = ()) -> Config:
    """`default` with the options in `args` applied; the fields in `hidden` get no option (the
    command takes them otherwise). On a malformed option or `--help`, tyro prints the error or the
    help and exits; a ValueError of the config's own checks reaches the caller (tyro would box
    it), since tyro fills an unchecked twin of `cls` that is checked afterwards."""
    import tyro

    fields = {f.name: f for f in dataclasses.fields(cls)}
    twin = type(cls.__name__, (cls,), {
        "__post_init__": lambda self: None, "__doc__": cls.__doc__, "__module__": cls.__module__,
        "__annotations__": {name: Annotated[fields[name].type, tyro.conf.Suppress] for name in hidden},
        **{name: dataclasses.field(default=getattr(default, name)) for name in hidden}})
    parsed = tyro.cli(dataclasses.dataclass(twin), default=default, args=args, prog=prog, description=description,
                      registry=_registry(), config=(tyro.conf.FlagConversionOff,))
    return cls(**{name: getattr(parsed, name) for name in fields})


def _words(value: Any) -> list[str]:
    """A field's value as the words of its option (a JSON number 1e9 is the whole number 1000000000)."""
    if isinstance(value, (list, tuple)):
        return [word for v in value for word in _words(v)]
    if isinstance(value, bool):
        return [str(value).lower()]
    if isinstance(value, float) and value.is_integer():
        return [str(int(value))]
    return [str(value)]


def to_options(overrides: dict[str, Any]) -> list[str]:
    """Flat config overrides `{name or group.name: value}` as the options `parse_options` reads."""
    return [word for name, value in overrides.items() for word in (f"--{name.replace('_', '-')}", *_words(value))]


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    """`{name or group.name: its type}` of `cls`'s leaf fields."""
    owners = {None: cls, **groups(cls)}
    return {name: typing.get_type_hints(owners[name.rpartition(".")[0] or None])[f.name]
            for name, f in flat_fields(cls).items()}


def _read(name: str, kind: Any, value: Any) -> Any:
    """`value` of field `name` (of type `kind`), read by tyro's constructor for `kind`."""
    from tyro.constructors import ConstructorRegistry, PrimitiveTypeInfo

    words = _words(value)
    with _registry():
        spec = ConstructorRegistry.get_primitive_spec(PrimitiveTypeInfo.make(kind, set()))
    if spec.choices is not None and (len(words) != 1 or words[0] not in spec.choices):
        return value  # the config's checks name the valid ones
    if spec.nargs == 1 and len(words) != 1:
        raise ValueError(f"config field {name!r} takes one value, got {value!r}")
    try:
        return spec.instance_from_str(words)
    except ValueError as e:
        raise ValueError(f"config field {name!r}: {e}") from None


def build_config(fields: dict[str, Any], cls: type = TrainConfig):
    """`cls` (a TrainConfig) from flat `{name or group.name: value}` fields over its defaults."""
    known, nested = _field_types(cls), groups(cls)
    unknown = sorted(set(fields) - set(known))
    for name in unknown:
        if name in nested:
            example = next(f for f in known if f.startswith(name + "."))
            raise ValueError(f"config field {name!r} is a group of fields, not a value; set its fields, e.g. "
                             f"{{\"{name}\": {{\"{example.split('.', 1)[1]}\": ...}}}} or \"{example}\"")
    if unknown:
        hints = [f"{n} (did you mean {close[0]}?)" if (close := difflib.get_close_matches(n, known, 1)) else n
                 for n in unknown]
        raise ValueError(f"unknown config field(s) {', '.join(hints)}; known: {', '.join(known)}")
    values = {name: _read(name, known[name], value) for name, value in fields.items()}
    top = {name: value for name, value in values.items() if "." not in name}
    for group, group_cls in nested.items():
        top[group] = group_cls(**{n.split(".", 1)[1]: v for n, v in values.items() if n.startswith(group + ".")})
    return cls(**top)


_JSON_KINDS = {"list": "array", "str": "string", "int": "number", "float": "number", "bool": "boolean",
               "NoneType": "null"}


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Flat fields from a JSON config file (nested groups or dotted keys)."""
    path = Path(path)
    try:
        data = json.loads(read_text(path))
    except FileNotFoundError:
        raise ValueError(f"config file {path} does not exist; check the path given to --config") from None
    except IsADirectoryError:
        raise ValueError(f"config file {path} is a directory; pass a JSON file, e.g. RUN_DIR/config.json") from None
    except OSError as e:
        raise ValueError(f"config file {path} cannot be read ({e.strerror}); check its permissions") from None
    except UnicodeDecodeError:
        raise ValueError(f"config file {path} is not valid JSON (not UTF-8 text); pass a JSON object of "
                         f"config fields, e.g. {{\"designs\": 16}}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"config file {path} is not valid JSON: {e}; fix the file "
                         f"(e.g. {{\"designs\": 16}})") from None
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must hold a JSON object of config fields, e.g. {{\"designs\": 16}}; "
                         f"got a JSON {_JSON_KINDS.get(type(data).__name__, type(data).__name__)}")
    return flatten(data)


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
