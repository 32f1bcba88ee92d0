"""Walker: MOCHA's planar walker (the authors' `xmls/walker.xml` and `walker.py`; only the feet touch).

Objectives run `dx/dt` and energy `-3e-5 sum(qfrc_actuator[3:]^2)`, each plus the shared terms:
alive 1 per step and height `0.5 qpos[1]` (the torso's height). Starts with the joints at 0 and
the lower foot site 0.1 m above the floor; terminates when the torso's head or butt site is
below 0.1 m (docs/fidelity.md).
"""

import mujoco
import torch

from envs.parametric import Capsule, Joint, Link, ParametricRobot, Site, StepContext
from envs.planar import add_floor_and_torso, new_spec

ENERGY_WEIGHT = 3e-5
HEIGHT_WEIGHT = 0.5
FALL_HEIGHT = 0.1  # head and butt sites, metres
START_CLEARANCE = 0.1  # lower foot site, metres


def _leg(side: str, y: float) -> tuple[Link, ...]:
    foot_site = Site(f"{side[0]}foot", (0.06, 0, 0))
    return (
        Link(f"{side}_thigh", "torso", (0, y, -0.3), Joint(f"{side}_hip", (-20, 100)),
             Capsule(0.05, 0.225, (0, 0, -0.225)), gear=100),
        Link(f"{side}_leg", f"{side}_thigh", (0, 0, -0.45), Joint(f"{side}_knee", (-150, 0)),
             Capsule(0.04, 0.25, (0, 0, -0.25)), gear=50),
        Link(f"{side}_foot", f"{side}_leg", (0, 0, -0.5), Joint(f"{side}_ankle", (-45, 45)),
             Capsule(0.05, 0.1, (0.06, 0, 0), zaxis=(1, 0, 0)), gear=20, sites=(foot_site,)),
    )


LINKS = _leg("right", -0.05) + _leg("left", 0.05)


def build_base() -> mujoco.MjSpec:
    """World, floor, torso with head and butt sites, root joints, defaults and solver options."""
    spec = new_spec(timestep=0.01, iterations=2, ls_iterations=5)
    joint = spec.default.joint
    joint.type, joint.axis, joint.limited = mujoco.mjtJoint.mjJNT_HINGE, [0, -1, 0], mujoco.mjtLimited.mjLIMITED_TRUE
    joint.damping, joint.armature, joint.solimp_limit = [0.1, 0, 0], 0.01, [0, 0.99, 0.01, 0.5, 2]
    geom = spec.default.geom
    geom.type, geom.contype, geom.conaffinity, geom.friction = mujoco.mjtGeom.mjGEOM_CAPSULE, 0, 0, [0.7, 0.1, 0.1]
    spec.default.actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    torso = add_floor_and_torso(spec, 0.0, floor_pos=(248, 0, 0), floor_size=(250, 0.8, 0.2), conaffinity=1)
    torso.add_geom(name="torso", size=[0.07, 0.3, 0])
    torso.add_site(name="head", pos=[0, 0, 0.3])
    torso.add_site(name="butt", pos=[0, 0, -0.3])
    return spec


def add_foot_contacts(spec: mujoco.MjSpec) -> None:
    """The only contacts: one explicit pair per foot with the floor."""
    for side in ("right", "left"):
        spec.add_pair(name=f"{side}_foot_floor", geomname1=f"{side}_foot", geomname2="floor", condim=3,
                      friction=[0.7, 0.7, 0.005, 0.0001, 0.0001])


def rewards(ctx: StepContext) -> torch.Tensor:
    run = (ctx.qpos[:, 0] - ctx.qpos_before[:, 0]) / ctx.dt
    energy = -ENERGY_WEIGHT * ctx.qfrc_actuator[:, 3:].square().sum(-1)
    shared = 1.0 + HEIGHT_WEIGHT * ctx.qpos[:, 1]
    return torch.stack([run, energy], dim=-1) + shared[:, None]


def terminated(ctx: StepContext) -> torch.Tensor:
    return (ctx.site_z < FALL_HEIGHT).any(-1)


WALKER = ParametricRobot(
    name="walker",
    links=LINKS,
    build_base=build_base,
    objective_names=("run", "energy"),
    rewards=rewards,
    terminated=terminated,
    action_transform=lambda a: a.clamp(-1.0, 1.0),
    sites=("head", "butt"),
    start_sites=("rfoot", "lfoot"),
    start_clearance=START_CLEARANCE,
    add_contacts=add_foot_contacts,
)
