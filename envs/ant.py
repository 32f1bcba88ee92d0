"""Ant: Gymnasium's quadruped (`gymnasium/envs/mujoco/assets/ant.xml` and `ant_v5.py`, gymnasium
1.4.0), a torso on a free joint with four two-link legs that reach out sideways; every number of
the model is the file's but the friction cone (docs/robots.md, "A 3-D robot: the ant").

Leg i (1 to 4, as the file numbers them) is a hip connector fixed to the torso (the file's
`aux_i_geom`, not scaled), an upper link `leg_i` (its `*_leg_geom`, on hinge `hip_i` about z) and
a lower link `ankle_i` (its `*_ankle_geom`, on hinge `ankle_i` about the horizontal axis across
the leg); the design scales the 8 links. Per control step of 0.05 s (5 RK4 steps of 0.01 s), as
Ant-v5's terms, each objective plus the healthy reward: run `dx/dt` and lateral `dy/dt` of the
torso (Ant-v5's x and y velocity), energy `-0.5 sum(action^2)` (its control cost). The healthy
reward is 1 while the torso's height lies in Ant-v5's (0.2, 1.0) m, scaled by the design's start
height over the original's; outside it the episode terminates (and that step's healthy reward is 0).
"""

import math

import mujoco
import torch

from envs.parametric import FREE, Capsule, Joint, Link, ParametricRobot, StepContext, Tip

RADIUS = 0.08  # every capsule's
TORSO_RADIUS = 0.25
DENSITY = 5.0  # the file's default class
GEAR = 150.0
CTRL_COST_WEIGHT = 0.5  # Ant-v5's ctrl_cost_weight
HEALTHY_REWARD = 1.0
HEALTHY_Z = (0.2, 1.0)  # Ant-v5's healthy_z_range for the original design, metres
ANKLE_START = 1.0  # radians: the file's `init_qpos` (the hips start at 0)
START_CLEARANCE = RADIUS + 0.03  # foot tips (the lower capsules' end centres): undersides 0.03 m up, out of contact
# Leg i: where it points in the torso's x-y plane (the file's fromto ends, in units of 0.2 m), its
# ankle's axis (across the leg) and the sign of the ankle angles that lower the foot (the range's).
LEGS = {1: ((1, 1), (-1, 1, 0), 1), 2: ((-1, 1), (1, 1, 0), -1), 3: ((-1, -1), (-1, 1, 0), -1),
        4: ((1, -1), (1, 1, 0), 1)}
ORIGINAL_HEIGHT = START_CLEARANCE + 0.4 * math.sqrt(2) * math.sin(ANKLE_START)
"""The original's start height of the torso: foot tips 0.4 sqrt(2) m out, lowered by the ankle's start angle."""


def _leg(i: int) -> tuple[Link, ...]:
    (x, y), ankle_axis, sign = LEGS[i]
    # ankles 1 and 4 range over [30, 70] degrees, 2 and 3 over [-70, -30]; each starts at +-1 rad
    ankle_range = (30, 70) if sign > 0 else (-70, -30)
    return (
        Link(f"leg_{i}", "torso", (0.2 * x, 0.2 * y, 0), Joint(f"hip_{i}", (-30, 30), axis=(0, 0, 1)),
             Capsule.to(RADIUS, (0.2 * x, 0.2 * y, 0)), gear=GEAR),
        Link(f"ankle_{i}", f"leg_{i}", (0.2 * x, 0.2 * y, 0),
             Joint(f"ankle_{i}", ankle_range, axis=ankle_axis, start=sign * ANKLE_START),
             Capsule.to(RADIUS, (0.4 * x, 0.4 * y, 0)), gear=GEAR),
    )


LINKS = tuple(link for i in LEGS for link in _leg(i))
TIPS = tuple(Tip(f"toe_{i}", f"ankle_{i}", (0.4 * x, 0.4 * y, 0), f"foot_{i}") for i, ((x, y), _, _) in LEGS.items())


def build_base() -> mujoco.MjSpec:
    """The file's options and defaults, the floor and light, and the torso: its sphere, the four
    hip connectors (the file's fixed `*_leg` bodies, merged into the torso: the same rigid body),
    the free joint and the tracking camera (the file's `track`, named `side` as the other robots')."""
    spec = mujoco.MjSpec()
    spec.option.timestep, spec.option.integrator = 0.01, mujoco.mjtIntegrator.mjINT_RK4
    # The one change to the file: elliptic friction cones, not MuJoCo's default pyramidal ones. MuJoCo
    # Warp orients the friction pyramid of a capsule steeper than 60 degrees on the floor otherwise
    # than C MuJoCo does (docs/robots.md, "The ant"); an elliptic cone has no orientation.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    joint, geom = spec.default.joint, spec.default.geom
    joint.armature, joint.damping, joint.limited = 1.0, [1.0, 0, 0], mujoco.mjtLimited.mjLIMITED_TRUE
    geom.conaffinity, geom.condim, geom.friction, geom.margin = 0, 3, [1.0, 0.5, 0.5], 0.01
    geom.rgba = [0.8, 0.6, 0.4, 1]
    actuator = spec.default.actuator
    actuator.ctrllimited, actuator.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-1.0, 1.0]
    world = spec.worldbody
    world.add_light(name="light", pos=[0, 0, 1.3], dir=[0, 0, -1.3], diffuse=[1, 1, 1], specular=[0.1, 0.1, 0.1],
                    cutoff=100, exponent=1, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[40, 40, 40], conaffinity=1,
                   rgba=[0.8, 0.9, 0.8, 1])
    torso = world.add_body(name="torso", pos=[0, 0, 0.75])
    torso.add_camera(name="side", pos=[0, -3, 0.3], xyaxes=[1, 0, 0, 0, 0, 1],
                     mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)
    torso.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TORSO_RADIUS, 0, 0])
    torso.add_joint(name="root", type=mujoco.mjtJoint.mjJNT_FREE, armature=0, damping=[0, 0, 0],
                    limited=mujoco.mjtLimited.mjLIMITED_FALSE, margin=0.01)
    for i, ((x, y), _, _) in LEGS.items():
        torso.add_geom(name=f"aux_{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[RADIUS, 0, 0],
                       fromto=[0, 0, 0, 0.2 * x, 0.2 * y, 0])
    return spec


def healthy(ctx: StepContext) -> torch.Tensor:
    """Ant-v5's `is_healthy` after the step: the torso's height inside `HEALTHY_Z`, scaled by the
    design's start height over the original's (the original's range is Ant-v5's)."""
    scale = ctx.start_qpos[:, 2] / ORIGINAL_HEIGHT
    z = ctx.qpos[:, 2]  # a non-finite state is unhealthy too (and the env resets it as diverged)
    return (HEALTHY_Z[0] * scale <= z) & (z <= HEALTHY_Z[1] * scale)


def rewards(ctx: StepContext) -> torch.Tensor:
    velocity = (ctx.root_xpos[:, :2] - ctx.root_xpos_before[:, :2]) / ctx.dt
    energy = -CTRL_COST_WEIGHT * ctx.action.square().sum(-1)
    shared = HEALTHY_REWARD * healthy(ctx).float()
    return torch.stack([velocity[:, 0], energy, velocity[:, 1]], dim=-1) + shared[:, None]


def terminated(ctx: StepContext) -> torch.Tensor:
    return ~healthy(ctx)


ANT = ParametricRobot(
    name="ant",
    links=LINKS,
    tips=TIPS,
    build_base=build_base,
    root=FREE,
    objective_names=("run", "energy", "lateral"),
    rewards=rewards,
    terminated=terminated,
    action_transform=lambda a: a.clamp(-1.0, 1.0),
    start_sites=tuple(tip.site for tip in TIPS),
    start_clearance=START_CLEARANCE,
    control_substeps=5,
    density=DENSITY,
    qvel_obs_clip=None,
)
