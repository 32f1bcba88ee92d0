"""Robots defined in a Python file of the user's: `path/to/robot.py:NAME` (docs/robots.md).

The file is imported once per process under a module name of its own, and its attribute NAME
must be a `ParametricRobot`. The loaded robot is named by its canonical spec (the file's
absolute path, then `:NAME`), so that a run's config, a saved front or a trajectory file that
records the name finds the same robot again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import sys
import traceback
from pathlib import Path
from types import ModuleType

from envs.builder import check_robot
from envs.parametric import ParametricRobot, RobotDefinitionError

SPEC_FORMAT = "path/to/robot.py:NAME"
_MODULES: dict[Path, ModuleType] = {}
_LOADED: dict[str, ParametricRobot] = {}


def is_robot_file(spec: str) -> bool:
    """Whether `spec` names a robot file (`*.py:NAME`, or a bare `*.py`) rather than a built-in robot."""
    return spec.endswith(".py") or (":" in spec and spec.rpartition(":")[0].endswith(".py"))


def split_spec(spec: str) -> tuple[Path, str]:
    """The absolute file and the attribute name of `path.py:NAME`."""
    path, sep, name = spec.rpartition(":")
    if not sep or not path.endswith(".py"):
        raise RobotDefinitionError(f"robot {spec!r} names a file but not the robot in it; write {SPEC_FORMAT}, "
                                   f"NAME being the ParametricRobot it defines (e.g. {spec}:HOPPER)")
    if not name.isidentifier():
        raise RobotDefinitionError(f"robot {spec!r} is not {SPEC_FORMAT}: NAME ({name!r}) must be the Python "
                                   f"name of a ParametricRobot in the file")
    return Path(path).expanduser().resolve(), name


def run_label(spec: str) -> str:
    """A short name for folders: a built-in robot's name, or `<file stem>-<NAME>` of a robot file."""
    if not is_robot_file(spec):
        return spec
    path, name = split_spec(spec)
    return f"{path.stem}-{name}"


def load_robot_file(spec: str) -> ParametricRobot:
    """The `ParametricRobot` that `path.py:NAME` defines, checked (`check_robot`), loaded once per process."""
    path, name = split_spec(spec)
    key = f"{path}:{name}"
    if key in _LOADED:
        return _LOADED[key]
    module = _import(path)
    robots = [k for k, v in vars(module).items() if isinstance(v, ParametricRobot)]
    if not hasattr(module, name):
        raise RobotDefinitionError(f"robot file {path} has no attribute {name!r}; the ParametricRobots it defines: "
                                   f"{', '.join(robots) or 'none'}")
    robot = getattr(module, name)
    if not isinstance(robot, ParametricRobot):
        raise RobotDefinitionError(f"{key} is a {type(robot).__name__}, not a ParametricRobot; the "
                                   f"ParametricRobots {path.name} defines: {', '.join(robots) or 'none'}")
    robot = dataclasses.replace(robot, name=key)
    check_robot(robot)
    _LOADED[key] = robot
    return robot


def _import(path: Path) -> ModuleType:
    """Import `path` under a module name of its own (one per file), once per process."""
    if path in _MODULES:
        return _MODULES[path]
    if not path.is_file():
        raise RobotDefinitionError(f"robot file {path} does not exist" if not path.exists()
                                   else f"robot file {path} is not a file")
    module_name = f"mocha_user_robot_{hashlib.sha1(str(path).encode()).hexdigest()[:16]}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module  # dataclasses and pickling look modules up by name
    try:
        module_spec.loader.exec_module(module)
    except RobotDefinitionError as e:
        del sys.modules[module_name]
        raise RobotDefinitionError(f"{path}: {e}") from None
    except Exception as e:
        del sys.modules[module_name]
        lines = [f.lineno for f in traceback.extract_tb(e.__traceback__) if Path(f.filename) == path]
        if isinstance(e, SyntaxError) and e.lineno:
            lines.append(e.lineno)
        where = f", line {lines[-1]}" if lines else ""
        raise RobotDefinitionError(f"importing robot file {path} failed{where}: {type(e).__name__}: {e}") from e
    _MODULES[path] = module
    return module
