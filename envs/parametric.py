"""One description of a design-parameterised robot, shared by every robot in `envs/`.

A robot is a fixed base (world, floor, torso, root joints, options) plus a chain of scalable
links. The torso moves in the x-z plane on three root joints (`PLANAR`: the cheetah, walker and
hopper) or freely in 3-D on one free joint (`FREE`: the ant). Design `d in [0, 1]^n` maps to
per-link length scales `s = 0.5 + 1.5 d`; `d = 1/3` is the original robot. Scaling a link by
`s` multiplies its capsule's position and half-length and the positions of its child bodies (the
next joint anchors, or a tip body) by `s`; its own body position and its sites stay as they are
(MOCHA's `change_link_length`, docs/fidelity.md).
Masses follow the geometry at one density for every design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np
import torch

SCALE_MIN, SCALE_MAX = 0.5, 2.0
ORIGINAL_DESIGN_VALUE = 1.0 / 3.0
ROOT_BODY = "torso"  # the base body that the first links hang from


class RobotDefinitionError(ValueError):
    """A robot description that cannot work, with a message that names the mistake."""


def design_to_scales(design: np.ndarray | torch.Tensor):
    """Per-link length scales `0.5 + 1.5 d` of designs in [0, 1]."""
    return SCALE_MIN + (SCALE_MAX - SCALE_MIN) * design


@dataclass(frozen=True)
class Root:
    """How the torso is joined to the world: its joints' share of `qpos` and `qvel`, where its
    height is, and how many leading `qpos` entries (the position on the floor) observations drop."""

    name: str
    joints: str  # what build_base must give the torso, for error messages
    joint_types: tuple[int, ...]  # mujoco.mjtJoint of each root joint, in order
    nq: int
    nv: int
    height: int  # qpos index of the torso's height
    unobserved: int  # qpos[:unobserved] is not observed


_SLIDE, _HINGE, _FREE = (int(t) for t in (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE,
                                           mujoco.mjtJoint.mjJNT_FREE))
PLANAR = Root("planar", "three root joints (slide x, slide z, hinge y: envs.planar.add_floor_and_torso)",
              (_SLIDE, _SLIDE, _HINGE), nq=3, nv=3, height=1, unobserved=1)
FREE = Root("free", "one free joint (position x, y, z, then the orientation quaternion w, x, y, z)",
            (_FREE,), nq=7, nv=6, height=2, unobserved=2)


@dataclass(frozen=True)
class Joint:
    """A hinge joint at its body's origin, about `axis` in its body's frame (default: the link
    class's axis); damping and the rest come from the robot's defaults. Every episode starts
    with it at `start` radians."""

    name: str
    range_deg: tuple[float, float]
    axis: tuple[float, float, float] | None = None
    start: float = 0.0


@dataclass(frozen=True)
class Capsule:
    """A capsule geom: centre `pos`, orientation by `euler_deg` or `zaxis`, in its body's frame."""

    radius: float
    half_length: float
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler_deg: tuple[float, float, float] | None = None
    zaxis: tuple[float, float, float] | None = None

    @classmethod
    def to(cls, radius: float, end: tuple[float, float, float]) -> Capsule:
        """The capsule from its body's origin to `end` (MJCF's `fromto="0 0 0 x y z"`)."""
        half = tuple(0.5 * e for e in end)
        return cls(radius, float(np.linalg.norm(half)), half, zaxis=tuple(end))


@dataclass(frozen=True)
class Site:
    """A named point of a body's frame (a foot sole, a head tip); not scaled with its body."""

    name: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Placed:
    """A body named `name`, placed at `pos` in the frame of body `parent`."""

    name: str
    parent: str
    pos: tuple[float, float, float]


@dataclass(frozen=True)
class Link(Placed):
    """A scalable body: one capsule, one actuated hinge, placed at `pos` in its parent's frame."""

    joint: Joint
    geom: Capsule
    gear: float
    sites: tuple[Site, ...] = ()


@dataclass(frozen=True)
class Tip(Placed):
    """A massless body at the end of a link, holding one site (a toe); its position scales with the link."""

    site: str


@dataclass(frozen=True)
class StepContext:
    """What reward and termination functions see after one control step (torch, [N, ...])."""

    qpos_before: torch.Tensor  # [N, nq]
    qpos: torch.Tensor  # [N, nq]
    action: torch.Tensor  # [N, nu], as applied to the motors
    qfrc_actuator: torch.Tensor  # [N, nv], the actuators' joint forces during the step
    site_z: torch.Tensor  # [N, len(robot.sites)]: heights from the step's last forward pass
    dt: float  # control step in seconds
    start_qpos: torch.Tensor  # [N, nq]: each world's start state (its design's, before any joint noise)
    # The torso's world position as the physics last computed it: after the previous control step
    # (the start state after a reset), and after this one (see docs/robots.md, StepContext).
    root_xpos_before: torch.Tensor  # [N, 3]
    root_xpos: torch.Tensor  # [N, 3]


@dataclass(frozen=True)
class ParametricRobot:
    """Everything that defines a robot family; see `envs/hopper.py` for an example and
    docs/robots.md for what each field means.

    The static checks run here, at construction; `envs.builder.check_robot` adds those that
    need the compiled model (sites, root joints, the shapes rewards and terminated return).
    """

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
    total_mass: float | None = None  # original robot's mass, if it sets the density (else `density`)
    joint_noise: float = 0.0  # uniform reset noise on actuated joint angles, radians
    episode_length: int = 500
    root: Root = PLANAR  # the torso's root joints
    density: float = 1000.0  # of every geom, kg/m^3 (MuJoCo's default), unless total_mass sets it
    qvel_obs_clip: float | None = 10.0  # observations clip qvel to +-this (None: unclipped)
    design_names: tuple[str, ...] = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "design_names", tuple(link.name for link in self.links))
        self._check()

    def _check(self) -> None:
        """Refuse a description whose mistake can be seen without building it."""
        def fail(message: str):
            raise RobotDefinitionError(f"robot {self.name!r}: {message}")

        if not self.links:
            fail("it has no links, so its design dimension would be zero; give it at least one Link "
                 "(each link is one design dimension)")
        known = [ROOT_BODY]
        for link in self.links:
            if link.name in known:
                fail(f"link name {link.name!r} appears twice (or is the root body's); link names are the "
                     f"design dimensions and must be unique")
            if link.parent not in known:
                fail(f"link {link.name!r} has parent {link.parent!r}, which is not a known parent "
                     f"({', '.join(known)}); a link hangs from {ROOT_BODY!r} or from a link listed before it")
            low, high = link.joint.range_deg
            start = math.degrees(link.joint.start)
            if not low <= start <= high:
                fail(f"link {link.name!r}: joint {link.joint.name!r} has range {link.joint.range_deg} degrees, "
                     f"which does not contain {start:g}, the angle every episode starts at (Joint.start)")
            known.append(link.name)
        for tip in self.tips:
            if tip.parent not in self.design_names:
                fail(f"tip {tip.name!r} has parent {tip.parent!r}, which is not one of the links "
                     f"({', '.join(self.design_names)})")
        if not self.objective_names:
            fail("objective_names is empty; name one objective per column of what rewards() returns")
        if len(set(self.objective_names)) != len(self.objective_names):
            fail(f"objective_names {self.objective_names} repeats a name")
        if not self.start_sites:
            fail("start_sites is empty; name the site(s) whose lowest is lifted to start_clearance above the floor")
        if not self.density > 0 or (self.qvel_obs_clip is not None and not self.qvel_obs_clip > 0):
            fail(f"density ({self.density}) and qvel_obs_clip ({self.qvel_obs_clip}) must be positive "
                 f"(qvel_obs_clip may be None: unclipped)")
        if self.control_substeps < 1 or self.episode_length < 1:
            fail(f"control_substeps ({self.control_substeps}) and episode_length ({self.episode_length}) must be "
                 f"positive integers")
        try:
            hash(self)  # models and checks are cached per robot
        except TypeError as e:
            fail(f"write its parts as tuples, not lists (links, sites, positions, ranges): {e}")

    @property
    def design_dim(self) -> int:
        return len(self.links)

    @property
    def n_obj(self) -> int:
        return len(self.objective_names)

    def original_design(self) -> np.ndarray:
        """The design whose scales are all 1: the original robot."""
        return np.full(self.design_dim, ORIGINAL_DESIGN_VALUE)
