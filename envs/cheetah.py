"""Cheetah: MOCHA's planar half-cheetah (the authors' `xmls/cheetah.xml` and `cheetah.py`).

Objectives, each plus the shared alive term of 1 per step (docs/fidelity.md):
run `dx/dt` (uncapped), energy `-3e-5 sum(qfrc_actuator[3:]^2)` (the leg joints' squared
actuator forces), height `10 (qpos[1] + 0.2)` (the root slide, relative to the torso's 0.65).
Starts with the joints at 0 and the lower foot tip 0.02 m above the floor; terminates when the
head tip is below 0.1 m.
"""

import mujoco
import torch

from envs.parametric import Capsule, Joint, Link, ParametricRobot, StepContext, Tip
from envs.planar import add_floor_and_torso, add_hinge_class, limit_controls, new_spec

TORSO_Z = 0.65
RADIUS = 0.046
ENERGY_WEIGHT = 3e-5
HEIGHT_WEIGHT, HEIGHT_OFFSET = 10.0, 0.2
FALL_HEIGHT = 0.1  # head tip, metres
START_CLEARANCE = 0.02  # lower foot tip, metres

# Design order: the front leg, then the back leg (the authors' GEOM_BODY_PAIRS).
LINKS = (
    Link("fthigh", "torso", (0.5, 0, 0), Joint("fthigh", (-57, 0.4)),
         Capsule(RADIUS, 0.133, (-0.07, 0, -0.12), euler_deg=(0, 30, 0)), gear=90),
    Link("fshin", "fthigh", (-0.14, 0, -0.24), Joint("fshin", (-70, 50)),
         Capsule(RADIUS, 0.106, (0.065, 0, -0.09), euler_deg=(0, -34, 0)), gear=60),
    Link("ffoot", "fshin", (0.13, 0, -0.18), Joint("ffoot", (-28, 28)),
         Capsule(RADIUS, 0.07, (0.045, 0, -0.07), euler_deg=(0, -34, 0)), gear=30),
    Link("bthigh", "torso", (-0.5, 0, 0), Joint("bthigh", (-60, 60)),
         Capsule(RADIUS, 0.164, (0.1, 0, -0.13), euler_deg=(0, -218, 0)), gear=120),
    Link("bshin", "bthigh", (0.2, 0, -0.26), Joint("bshin", (-50, 50)),
         Capsule(RADIUS, 0.15, (-0.14, 0, -0.07), euler_deg=(0, -116, 0)), gear=90),
    Link("bfoot", "bshin", (-0.28, 0, -0.14), Joint("bfoot", (-230, 50)),
         Capsule(RADIUS, 0.094, (0.03, 0, -0.097), euler_deg=(0, -15, 0)), gear=60),
)
TIPS = (Tip("ftoe", "ffoot", (0.09, 0, -0.14), "ffoot_tip"), Tip("btoe", "bfoot", (0.054, 0, -0.188), "bfoot_tip"))


def build_base() -> mujoco.MjSpec:
    """World, floor, torso with head and head tip, root joints, the `cheetah` class and solver options."""
    from envs.builder import y_rotation_quat

    spec = new_spec(timestep=0.01, iterations=4, ls_iterations=8)
    limit_controls(spec)
    # The robot's own class: the floor keeps MuJoCo's defaults (friction 1), as in the authors' model.
    cheetah = add_hinge_class(spec, "cheetah", damping=0.1, armature=0.1, stiffness=1.0)
    geom = cheetah.geom
    geom.contype, geom.conaffinity, geom.condim, geom.friction = 1, 1, 3, [0.4, 0.1, 0.1]
    torso = add_floor_and_torso(spec, TORSO_Z, floor_pos=(98, 0, 0), floor_size=(100, 0.8, 0.5))
    torso.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[-0.5, 0, 0, 0.5, 0, 0],
                   size=[RADIUS, 0, 0], default=cheetah)
    torso.add_geom(name="head", type=mujoco.mjtGeom.mjGEOM_CAPSULE, pos=[0.6, 0, 0.1],
                   quat=y_rotation_quat(50), size=[RADIUS, 0.15, 0], default=cheetah)
    torso.add_site(name="head_tip", pos=[0.715, 0, 0.196])
    return spec


def rewards(ctx: StepContext) -> torch.Tensor:
    run = (ctx.qpos[:, 0] - ctx.qpos_before[:, 0]) / ctx.dt
    energy = -ENERGY_WEIGHT * ctx.qfrc_actuator[:, 3:].square().sum(-1)
    height = HEIGHT_WEIGHT * (ctx.qpos[:, 1] + HEIGHT_OFFSET)
    return torch.stack([run, energy, height], dim=-1) + 1.0


def terminated(ctx: StepContext) -> torch.Tensor:
    return ctx.site_z[:, 0] < FALL_HEIGHT


CHEETAH = ParametricRobot(
    name="cheetah",
    links=LINKS,
    tips=TIPS,
    build_base=build_base,
    link_class="cheetah",
    objective_names=("run", "energy", "height"),
    rewards=rewards,
    terminated=terminated,
    action_transform=lambda a: a.clamp(-1.0, 1.0),
    sites=("head_tip",),
    start_sites=("ffoot_tip", "bfoot_tip"),
    start_clearance=START_CLEARANCE,
)
