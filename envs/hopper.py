"""Hopper: a planar one-legged hopper after dm_control's and MO-Playground's `hopper.xml`.

This file is also the worked example of docs/robots.md: a robot file of the user's looks like
it, and loads with `mocha-torch train path/to/hopper.py:HOPPER`.

The torso capsule (with its nose and the pelvis capsule fixed to it) hangs three scaled links:
thigh (hip), leg (knee; dm_control's calf) and foot (ankle). Only the foot touches the floor,
through one foot-floor contact pair. Objectives, each plus the alive term of 1 per step:
run `dx/dt` of the root and energy `-3e-5 sum(qfrc_actuator[3:]^2)`. Every episode starts with
the joints at 0 and the `sole` site (the foot capsule's underside) 0.02 m above the floor; it
terminates when the `torso` site is below 0.2 m or the torso's pitch exceeds 270 degrees.
"""

import math

import mujoco
import torch

from envs.parametric import Capsule, Joint, Link, ParametricRobot, Site, StepContext
from envs.planar import add_floor_and_torso, add_hinge_class, limit_controls, new_spec

ENERGY_WEIGHT = 3e-5
FALL_HEIGHT = 0.2  # torso site, metres
FALL_PITCH = math.radians(270)  # |rooty|
START_CLEARANCE = 0.02  # sole site, metres
FOOT_RADIUS = 0.04

# dm_control's pelvis (its own body at (0, 0, -0.05) on a waist joint) is fixed to the torso
# here, so the thigh hangs 0.05 + 0.2 below the torso's origin.
LINKS = (
    Link("thigh", "torso", (0, 0, -0.25), Joint("hip", (-170, 10)),
         Capsule(0.04, 0.165, (0, 0, -0.165)), gear=40),
    Link("leg", "thigh", (0, 0, -0.33), Joint("knee", (-5, 150)),
         Capsule(0.03, 0.16, (0, 0, -0.16)), gear=30),
    Link("foot", "leg", (0, 0, -0.32), Joint("ankle", (-45, 45)),
         Capsule(FOOT_RADIUS, 0.125, (0.045, 0, 0), zaxis=(1, 0, 0)), gear=10,
         sites=(Site("sole", (0, 0, -FOOT_RADIUS)),)),
)


def build_base() -> mujoco.MjSpec:
    """World, floor, torso with nose, pelvis and the `torso` site, root joints, the `hopper`
    class and solver options."""
    spec = new_spec(timestep=0.01, iterations=4, ls_iterations=10)
    limit_controls(spec)
    hopper = add_hinge_class(spec, "hopper", damping=0.05, armature=0.2)
    geom = hopper.geom
    geom.type, geom.contype, geom.conaffinity = mujoco.mjtGeom.mjGEOM_CAPSULE, 0, 0
    torso = add_floor_and_torso(spec, 0.0, floor_pos=(48, 0, 0), floor_size=(50, 1, 0.2), conaffinity=1)
    capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
    torso.add_geom(name="torso", type=capsule, fromto=[0, 0, -0.05, 0, 0, 0.2], size=[0.0653, 0, 0], default=hopper)
    torso.add_geom(name="nose", type=capsule, fromto=[0.08, 0, 0.13, 0.15, 0, 0.14], size=[0.03, 0, 0],
                   default=hopper)
    torso.add_geom(name="pelvis", type=capsule, fromto=[0, 0, -0.05, 0, 0, -0.2], size=[0.065, 0, 0],
                   default=hopper)
    torso.add_site(name="torso")
    return spec


def add_foot_contact(spec: mujoco.MjSpec) -> None:
    """The only contact: the foot with the floor."""
    spec.add_pair(name="foot_floor", geomname1="foot", geomname2="floor", condim=3,
                  friction=[0.7, 0.7, 0.005, 0.0001, 0.0001])


def rewards(ctx: StepContext) -> torch.Tensor:
    run = (ctx.qpos[:, 0] - ctx.qpos_before[:, 0]) / ctx.dt
    energy = -ENERGY_WEIGHT * ctx.qfrc_actuator[:, 3:].square().sum(-1)
    return torch.stack([run, energy], dim=-1) + 1.0


def terminated(ctx: StepContext) -> torch.Tensor:
    return (ctx.site_z[:, 0] < FALL_HEIGHT) | (ctx.qpos[:, 2].abs() > FALL_PITCH)


HOPPER = ParametricRobot(
    name="hopper",
    links=LINKS,
    build_base=build_base,
    link_class="hopper",
    objective_names=("run", "energy"),
    rewards=rewards,
    terminated=terminated,
    action_transform=lambda a: a.clamp(-1.0, 1.0),
    sites=("torso",),
    start_sites=("sole",),
    start_clearance=START_CLEARANCE,
    add_contacts=add_foot_contact,
)
