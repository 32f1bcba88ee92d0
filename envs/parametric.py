"""One description of a design-parameterised planar robot, shared by every robot in `envs/`.

A robot is a fixed base (world, floor, torso, root joints, options) plus a chain of scalable
links. Design `d in [0, 1]^n` maps to per-link length scales `s = 0.5 + 1.5 d`; `d = 1/3` is
the original robot. Scaling a link by `s` multiplies its capsule's position and half-length
and the positions of its child bodies (the next joint anchors, or a tip body) by `s`; its own
body position and its sites stay as they are (MOCHA's `change_link_length`, docs/fidelity.md).
Masses follow the geometry at one density for every design.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np
import torch

SCALE_MIN, SCALE_MAX = 0.5, 2.0
ORIGINAL_DESIGN_VALUE = 1.0 / 3.0


def design_to_scales(design: np.ndarray | torch.Tensor):
    """Per-link length scales `0.5 + 1.5 d` of designs in [0, 1]."""
    return SCALE_MIN + (SCALE_MAX - SCALE_MIN) * design


@dataclass(frozen=True)
class Joint:
    """A hinge joint at its body's origin; axis, damping and the rest come from the robot's defaults."""

    name: str
    range_deg: tuple[float, float]


@dataclass(frozen=True)
class Capsule:
    """A capsule geom: centre `pos`, orientation by `euler_deg` or `zaxis`, in its body's frame."""

    radius: float
    half_length: float
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler_deg: tuple[float, float, float] | None = None
    zaxis: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Site:
    """A named point of a body's frame (a foot sole, a head tip); not scaled with its body."""

    name: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Link:
    """A scalable body: one capsule, one actuated hinge, placed at `pos` in its parent's frame."""

    name: str
    parent: str
    pos: tuple[float, float, float]
    joint: Joint
    geom: Capsule
    gear: float
    sites: tuple[Site, ...] = ()


@dataclass(frozen=True)
class Tip:
    """A massless body at the end of a link, holding one site (a toe); its position scales with the link."""

    name: str
    parent: str
    pos: tuple[float, float, float]
    site: str


@dataclass(frozen=True)
class StepContext:
    """What reward and termination functions see after one control step (torch, [N, ...])."""

    qpos_before: torch.Tensor  # [N, nq]
    qpos: torch.Tensor  # [N, nq]
    action: torch.Tensor  # [N, nu], as applied to the motors
    qfrc_actuator: torch.Tensor  # [N, nv], the actuators' joint forces during the step
    site_z: torch.Tensor  # [N, len(robot.sites)]: heights from the step's forward pass (its start state)
    dt: float  # control step in seconds


@dataclass(frozen=True)
class ParametricRobot:
    """Everything that defines a robot family; see `envs/cheetah.py` for an example."""

    name: str
    links: tuple[Link, ...]  # the design dimensions, in order
    build_base: Callable[[], mujoco.MjSpec]  # world, floor, torso body named "torso", root joints
    objective_names: tuple[str, ...]
    rewards: Callable[[StepContext], torch.Tensor]  # -> [N, n_obj], shared terms included
    terminated: Callable[[StepContext], torch.Tensor]  # -> [N] bool
    action_transform: Callable[[torch.Tensor], torch.Tensor]  # policy action -> ctrl
    start_sites: tuple[str, ...]  # the lowest of these starts `start_clearance` above the floor
    start_clearance: float
    sites: tuple[str, ...] = ()  # sites whose heights `StepContext.site_z` carries, in this order
    tips: tuple[Tip, ...] = ()
    control_substeps: int = 1  # physics steps per control step
    link_class: str | None = None  # default class of the base (`build_base`) that link geoms and joints take
    add_contacts: Callable[[mujoco.MjSpec], None] | None = None  # explicit contact pairs
    total_mass: float | None = None  # original robot's mass, if it sets the density (else MuJoCo's default)
    joint_noise: float = 0.0  # uniform reset noise on actuated joint angles, radians
    episode_length: int = 500
    design_names: tuple[str, ...] = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "design_names", tuple(link.name for link in self.links))

    @property
    def design_dim(self) -> int:
        return len(self.links)

    @property
    def n_obj(self) -> int:
        return len(self.objective_names)

    def original_design(self) -> np.ndarray:
        """The design whose scales are all 1: the original robot."""
        return np.full(self.design_dim, ORIGINAL_DESIGN_VALUE)

    def site_index(self, name: str) -> int:
        """Column of site `name` in `StepContext.site_z`."""
        return self.sites.index(name)
