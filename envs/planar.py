"""What every planar robot's base shares: solver options, motor and link-joint defaults, the
floor, and a torso on root joints."""

import mujoco


def new_spec(timestep: float, iterations: int, ls_iterations: int) -> mujoco.MjSpec:
    """An empty model with MO-Playground's solver settings style: Euler damping disabled."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.iterations = iterations
    spec.option.ls_iterations = ls_iterations
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    return spec


def limit_controls(spec: mujoco.MjSpec, limit: float = 1.0) -> None:
    """Motors clamp their controls to [-limit, limit] (MJCF's `ctrllimited`, `ctrlrange`)."""
    actuator = spec.default.actuator
    actuator.ctrllimited, actuator.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-limit, limit]


def add_hinge_class(spec: mujoco.MjSpec, name: str, damping: float, armature: float, stiffness: float = 0.0,
                    axis=(0, 1, 0)) -> mujoco.MjsDefault:
    """A default class for the links (`ParametricRobot.link_class`): limited hinges about `axis`
    with this damping, armature and stiffness; its geom defaults are the caller's to set."""
    link_class = spec.add_default(name, spec.default)
    joint = link_class.joint
    joint.type, joint.axis, joint.limited = mujoco.mjtJoint.mjJNT_HINGE, list(axis), mujoco.mjtLimited.mjLIMITED_TRUE
    joint.damping, joint.armature, joint.stiffness = [damping, 0, 0], armature, [stiffness, 0, 0]
    return link_class


def add_floor_and_torso(spec: mujoco.MjSpec, torso_z: float, floor_pos, floor_size, **floor) -> mujoco.MjsBody:
    """A light, the floor plane, and the torso body on unlimited, undamped rootx, rootz, rooty
    joints, with a `side` camera that tracks the robot's centre of mass."""
    world = spec.worldbody
    world.add_light(name="light", pos=[0, 0, 3], dir=[0, 0, -1])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=list(floor_pos), size=list(floor_size), **floor)
    torso = world.add_body(name="torso", pos=[0, 0, torso_z])
    torso.add_camera(name="side", pos=[0, -3, 0], quat=[0.7071068, 0.7071068, 0, 0],
                     mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)
    free = dict(limited=mujoco.mjtLimited.mjLIMITED_FALSE, damping=[0, 0, 0], armature=0, stiffness=[0, 0, 0])
    torso.add_joint(name="rootx", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], **free)
    torso.add_joint(name="rootz", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], **free)
    torso.add_joint(name="rooty", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], **free)
    return torso
