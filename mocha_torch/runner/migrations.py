"""How the config a checkpoint saved reads today, whichever checkpoint format version wrote it.

A checkpoint records its format version (`FORMAT_VERSION` when written). A saved config of
version v holds every `TrainConfig` field of version v, under version v's names. Whatever would
make a saved config read differently raises `FORMAT_VERSION` by one, with the `Migration` from
the version before in `MIGRATIONS`:

- a new field, or a field whose default changes where configs of the version before may lack it:
  `added` gives the value that runs saved before trained with, so that a resumed or searched run
  behaves as it did (not necessarily the field's default);
- a renamed field: `renamed` maps the old name to the new.

A field's value saved by a run is kept: a changed default changes new runs only.
tests/test_migrations.py fails where a field is neither in the saved config of a version kept in
tests/fixtures/ nor added by a migration since, and where `MIGRATIONS` does not lead from every
version to `FORMAT_VERSION`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from mocha_torch.runner.config import TrainConfig, flat_fields, flatten
from mocha_torch.runner.options import build_config

FORMAT_VERSION = 2
"""The version of the checkpoints this mocha-torch writes."""


@dataclass(frozen=True)
class Migration:
    """From the saved config of one version to the next's."""

    renamed: dict[str, str] = field(default_factory=dict)
    """Old name (`name` or `group.name`) -> new name."""
    added: dict[str, Any] = field(default_factory=dict)
    """Field -> the value runs of the version before trained with, where their config lacks it."""
    defaults_for_the_rest: bool = False
    """Fields the config still lacks take today's defaults (version 1, whose configs never said
    which fields they held), rather than being refused."""


MIGRATIONS: dict[int, Migration] = {
    # Version 1: the checkpoints of mocha-torch up to 8d505e9. Their configs may lack fields added
    # while the version stood still, and name the speed switches as before they became a group.
    1: Migration(
        renamed={**{name: f"speed.{name}" for name in ("tf32", "bf16", "collect_cuda_graph", "collect_compile")},
                 "ppo.cuda_graph": "speed.update_cuda_graph", "ppo.compile": "speed.update_compile",
                 "ppo.fused_adam": "speed.fused_adam"},
        added={"ppo.advantage": "gae", "ppo.recompute": "update", "normalizer.clip": 10.0,
               "normalizer.mlp_context": False, "network.init": "he", "network.mlp_widths": ()},
        defaults_for_the_rest=True),
}


def renamed_fields() -> dict[str, str]:
    """Every old name any version used -> today's name."""
    out: dict[str, str] = {}
    for version in sorted(MIGRATIONS, reverse=True):
        out = {old: out.get(new, new) for old, new in MIGRATIONS[version].renamed.items()} | out
    return out


def _rename(fields: dict[str, Any], renames: dict[str, str]) -> dict[str, Any]:
    for old, new in renames.items():
        if old in fields and new in fields:
            raise ValueError(f"config field {old!r} is the old name of {new!r}, and both are given; keep {new!r}")
    return {renames.get(name, name): value for name, value in fields.items()}


def current_names(fields: dict[str, Any]) -> dict[str, Any]:
    """Flat `fields` (a config file's, an earlier run's config.json) under today's names."""
    return _rename(fields, renamed_fields())


def migrate(config: dict[str, Any], version: int) -> dict[str, Any]:
    """The flat fields of `config` (nested or flat), saved at `version`, as `FORMAT_VERSION` holds them."""
    if version not in (*MIGRATIONS, FORMAT_VERSION):
        raise ValueError(f"format version {version!r} is none this mocha-torch reads (1 to {FORMAT_VERSION})")
    fields = flatten(config)
    for step in range(version, FORMAT_VERSION):
        migration = MIGRATIONS[step]
        fields = {**migration.added, **_rename(fields, migration.renamed)}
        if migration.defaults_for_the_rest:
            fields = {**_defaults(), **fields}
    missing = sorted(set(flat_fields()) - set(fields))
    if missing:
        raise ValueError(f"it lacks the field(s) {', '.join(missing)} of format version {FORMAT_VERSION}")
    return fields


def _defaults() -> dict[str, Any]:
    """Today's default of every field but the robot (a saved config always names its robot)."""
    return {name: f.default_factory() if f.default is dataclasses.MISSING else f.default
            for name, f in flat_fields().items() if name != "robot"}


def saved_config(config: dict[str, Any], version: int = FORMAT_VERSION,
                 overrides: dict[str, Any] | None = None) -> TrainConfig:
    """The TrainConfig of a run's saved config (nested or flat) of format `version`, then `overrides`."""
    return build_config({**migrate(config, version), **(overrides or {})})
