"""Build the MuJoCo model of one design with `mujoco.MjSpec`."""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np
import torch

from envs.parametric import ROOT_BODY, ParametricRobot, RobotDefinitionError, StepContext, design_to_scales

def y_rotation_quat(angle_deg: float) -> list[float]:
    """Quaternion (w, x, y, z) of a rotation about the y axis."""
    half = np.deg2rad(angle_deg) / 2
    return [float(np.cos(half)), 0.0, float(np.sin(half)), 0.0]


def check_design(robot: ParametricRobot, design) -> np.ndarray:
    """Validate one design vector: width `design_dim`, finite, inside [0, 1]."""
    d = np.asarray(design, dtype=np.float64)
    if d.shape != (robot.design_dim,):
        raise ValueError(
            f"{robot.name} designs have {robot.design_dim} entries "
            f"({', '.join(robot.design_names)}); got shape {d.shape}."
        )
    if not np.all(np.isfinite(d)) or d.min() < 0.0 or d.max() > 1.0:
        raise ValueError(
            f"design {d.tolist()} is outside [0, 1]: each entry d maps to a link scale "
            f"0.5 + 1.5 d; clip it to [0, 1] (d = 1/3 is the original robot)."
        )
    return d


def _add_links(robot: ParametricRobot, spec: mujoco.MjSpec, scales: np.ndarray, density: float):
    """Attach the scaled links and tips to the base; parents precede children in `robot.links`."""
    scale_of = {ROOT_BODY: 1.0}
    link_default = spec.find_default(robot.link_class) if robot.link_class else None
    for link, s in zip(robot.links, scales):
        # The link's anchor is a point of its parent's frame and moves with the parent's scale.
        pos = scale_of[link.parent] * np.asarray(link.pos)
        body = spec.body(link.parent).add_body(name=link.name, pos=pos.tolist())
        defaults = {} if link_default is None else {"default": link_default}
        axis = {} if link.joint.axis is None else {"axis": list(link.joint.axis)}
        body.add_joint(name=link.joint.name, type=mujoco.mjtJoint.mjJNT_HINGE,
                       range=list(link.joint.range_deg), **defaults, **axis)
        g = link.geom
        geom = body.add_geom(
            name=link.name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[g.radius, s * g.half_length, 0.0],
            pos=(s * np.asarray(g.pos)).tolist(),
            **defaults,
        )
        if g.euler_deg is not None:
            geom.quat = y_rotation_quat(g.euler_deg[1])
        elif g.zaxis is not None:
            geom.quat = _zaxis_quat(g.zaxis)
        for site in link.sites:
            body.add_site(name=site.name, pos=list(site.pos))
        spec.add_actuator(
            name=link.name, target=link.joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[link.gear, 0, 0, 0, 0, 0],
        )
        scale_of[link.name] = s
    for tip in robot.tips:
        body = spec.body(tip.parent).add_body(name=tip.name, pos=(scale_of[tip.parent] * np.asarray(tip.pos)).tolist())
        body.add_site(name=tip.site)
    for geom in spec.geoms:
        geom.density = density


def _zaxis_quat(zaxis) -> list[float]:
    """Quaternion rotating the z axis onto `zaxis` (MJCF's `zaxis` attribute)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.asarray(zaxis, dtype=float) / np.linalg.norm(zaxis)
    axis = np.cross(z, v)
    angle = np.arccos(np.clip(z @ v, -1.0, 1.0))
    if np.linalg.norm(axis) < 1e-12:
        return [1.0, 0.0, 0.0, 0.0] if angle < 1 else [0.0, 1.0, 0.0, 0.0]
    axis = axis / np.linalg.norm(axis)
    return [float(np.cos(angle / 2)), *(float(a) for a in np.sin(angle / 2) * axis)]


def _spec_at_density(robot: ParametricRobot, design: np.ndarray, density: float) -> mujoco.MjSpec:
    spec = robot.build_base()
    spec.modelname = f"{robot.name}"
    _add_links(robot, spec, design_to_scales(design), density)
    if robot.add_contacts is not None:
        robot.add_contacts(spec)
    return spec


@lru_cache(maxsize=None)
def robot_density(robot: ParametricRobot) -> float:
    """The density that gives the original robot its total mass (`robot.density` otherwise)."""
    if robot.total_mass is None:
        return robot.density
    model = _spec_at_density(robot, robot.original_design(), robot.density).compile()  # exact, no XML
    return robot.density * robot.total_mass / float(model.body_mass.sum())


def build_spec(robot: ParametricRobot, design) -> mujoco.MjSpec:
    """The MjSpec of one design (validated), at the robot's fixed density."""
    check_robot(robot)
    return _spec_at_density(robot, check_design(robot, design), robot_density(robot))


CHECK_WORLDS = 2  # worlds of the dummy step that check_robot gives rewards and terminated


@lru_cache(maxsize=None)
def check_robot(robot: ParametricRobot) -> None:
    """The checks that need the compiled model, run once per robot before its first model is
    built: the base has a torso on exactly the root joints of `robot.root`, every named site exists, and
    `rewards`, `terminated` and `action_transform` return their shapes on a dummy step of
    `CHECK_WORLDS` worlds at the start state. (`ParametricRobot` checks the rest when made.)"""
    def fail(message: str):
        raise RobotDefinitionError(f"robot {robot.name!r}: {message}")

    base = robot.build_base()
    if base.body(ROOT_BODY) is None:
        fail(f"build_base() made no body named {ROOT_BODY!r}; the links hang from it")
    try:
        model = _spec_at_density(robot, robot.original_design(), robot.density).compile()
    except ValueError as e:  # MuJoCo's compiler names the element (a repeated name, a bad size)
        fail(f"MuJoCo cannot compile the original design: {e}")
    torso_joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == model.body(ROOT_BODY).id]
    root = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in torso_joints]
    if (model.njnt != len(robot.root.joint_types) + robot.design_dim
            or tuple(int(model.jnt_type[j]) for j in torso_joints) != robot.root.joint_types
            or model.nq != robot.root.nq + robot.design_dim):
        fail(f"build_base() must give {ROOT_BODY!r} exactly {robot.root.joints} (root={robot.root.name!r}) and add "
             f"no other joint; the model has {root} on the torso and {model.njnt} joints in all")
    if model.nu != robot.design_dim:
        fail(f"build_base() adds {model.nu - robot.design_dim} actuator(s); every actuator comes from a link")
    sites = [model.site(i).name for i in range(model.nsite)]
    for kind, names in (("start site", robot.start_sites), ("tracked site", robot.sites)):
        for name in names:
            if name not in sites:
                fail(f"{kind} {name!r} does not exist; the model's sites are: {', '.join(sites) or 'none'}")

    n = CHECK_WORLDS
    data = mujoco.MjData(model)
    data.qpos[:] = start_qpos(robot, model)
    mujoco.mj_kinematics(model, data)
    qpos = torch.as_tensor(data.qpos, dtype=torch.float32).expand(n, -1)
    site_z = torch.tensor([data.site(name).xpos[2] for name in robot.sites], dtype=torch.float32)
    root_xpos = torch.as_tensor(data.body(ROOT_BODY).xpos, dtype=torch.float32).expand(n, -1)
    ctx = StepContext(qpos_before=qpos.clone(), qpos=qpos.clone(), action=torch.zeros(n, model.nu),
                      qfrc_actuator=torch.zeros(n, model.nv), site_z=site_z.expand(n, -1).clone(),
                      dt=float(model.opt.timestep) * robot.control_substeps, start_qpos=qpos.clone(),
                      root_xpos_before=root_xpos.clone(), root_xpos=root_xpos.clone())
    shapes = f"N={n} worlds, nq={model.nq}, nv={model.nv}, nu={model.nu}, site_z [{n}, {len(robot.sites)}]"
    expected = {"rewards": ((n, robot.n_obj), f"[N, n_obj] = [{n}, {robot.n_obj}] (one column per objective: "
                                              f"{', '.join(robot.objective_names)})"),
                "terminated": ((n,), f"[N] = [{n}] of dtype torch.bool"),
                "action_transform": ((n, model.nu), f"[N, nu] = [{n}, {model.nu}]")}
    for name, (shape, meaning) in expected.items():
        fn = getattr(robot, name)
        try:
            out = fn(torch.zeros(n, model.nu)) if name == "action_transform" else fn(ctx)
        except Exception as e:
            fail(f"{name}() raised {type(e).__name__}: {e} on a dummy step ({shapes})")
        if not isinstance(out, torch.Tensor) or tuple(out.shape) != shape or (
                name == "terminated" and out.dtype != torch.bool):
            got = (f"a tensor of shape {list(out.shape)}, dtype {out.dtype}" if isinstance(out, torch.Tensor)
                   else f"a {type(out).__name__}")
            fail(f"{name}() must return {meaning}; it returned {got} on a dummy step ({shapes})")


def compile_design(robot: ParametricRobot, design) -> mujoco.MjModel:
    """The compiled C MuJoCo model of one design, exactly as its exported MJCF compiles.

    MJCF text holds 6 significant digits, so the model goes through its own XML: the
    simulation and a user loading the exported file then see the same numbers.
    """
    return mujoco.MjModel.from_xml_string(build_spec(robot, design).to_xml())


def start_qpos(robot: ParametricRobot, model: mujoco.MjModel) -> np.ndarray:
    """The design's start `[nq]`: the root at `qpos0`, each link joint at its `Joint.start`, the
    root lifted so that the lowest of the robot's start sites is `start_clearance` above the
    floor (the same start every episode)."""
    qpos = model.qpos0.copy()
    qpos[robot.root.nq:] += [link.joint.start for link in robot.links]
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lowest = min(float(data.site(name).xpos[2]) for name in robot.start_sites)
    qpos[robot.root.height] += robot.start_clearance - lowest
    return qpos


def root_position(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """The torso's world position `[3]` at `qpos`."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return data.body(ROOT_BODY).xpos.copy()


def design_mjcf(robot: ParametricRobot, design) -> str:
    """MJCF text of one design, with its start state as keyframe "start"."""
    spec = build_spec(robot, design)
    spec.add_key(name="start", qpos=start_qpos(robot, compile_design(robot, design)).tolist())
    return spec.to_xml()
