"""The robots: design spaces, MJCF generation with MjSpec, rewards and termination.

`get_robot` takes a built-in name (`ROBOTS`) or a robot file of the user's,
`path/to/robot.py:NAME` (envs/loader.py, docs/robots.md).
"""

from envs.ant import ANT
from envs.cheetah import CHEETAH
from envs.hopper import HOPPER
from envs.loader import SPEC_FORMAT, is_robot_file, load_robot_file
from envs.parametric import FREE, PLANAR, ParametricRobot, RobotDefinitionError, Root, StepContext, design_to_scales
from envs.walker import WALKER

ROBOTS: dict[str, ParametricRobot] = {robot.name: robot for robot in (ANT, CHEETAH, HOPPER, WALKER)}


def get_robot(name: str) -> ParametricRobot:
    """The built-in robot called `name`, or the robot that the file spec `path/to/robot.py:NAME`
    defines (imported and checked once per process); anything else is an error that lists the
    built-in robots and says how to load a file."""
    if not isinstance(name, str):
        raise TypeError(f"robot must be a str (a built-in robot's name or {SPEC_FORMAT}), got {type(name).__name__}")
    if is_robot_file(name):
        return load_robot_file(name)
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose one of: {', '.join(sorted(ROBOTS))}, or load your own "
                         f"robot file as {SPEC_FORMAT} (docs/robots.md)") from None


__all__ = ["FREE", "PLANAR", "ROBOTS", "SPEC_FORMAT", "ParametricRobot", "Root", "RobotDefinitionError", "StepContext",
           "design_to_scales", "get_robot"]
