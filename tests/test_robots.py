"""Robot descriptions: geometry of scaled designs, the original robots, MJCF export, bad input."""

import mujoco
import numpy as np
import pytest

from envs import ROBOTS, get_robot
from envs.builder import compile_design, design_mjcf, start_qpos
from envs.parametric import design_to_scales

RNG = np.random.default_rng(1)
# fractions of the box: both corners and six random designs, the same for every robot's width
DESIGNS = [np.zeros(6), np.ones(6), *RNG.random((6, 6))]
NAMES = sorted(ROBOTS, key=lambda name: (name == "ant", name))  # the ant last: the others draw from RNG as before
# the ant's two more columns: corners where the others are, then random
WIDER = [np.zeros(2), np.ones(2), *np.random.default_rng(2).random((6, 2))]


def sized(design: np.ndarray, robot) -> np.ndarray:
    """`design` cut to the robot's design dimension (the ant's 8: its WIDER columns appended)."""
    if robot.design_dim > len(design):
        design = np.concatenate([design, WIDER[next(i for i, d in enumerate(DESIGNS) if d is design)]])
    return design[: robot.design_dim]


def anchor_world(model, data, joint_name):
    """World position of a hinge joint's anchor."""
    return data.xanchor[model.joint(joint_name).id].copy()


def kinematics(model):
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: ",".join(f"{x:.2f}" for x in d))
def test_a_link_scales_its_capsule_and_its_children_positions(name, design):
    """MOCHA's `change_link_length`: a link's capsule position and half-length and its child
    bodies' positions are multiplied by its scale; its own position and its sites are not."""
    robot = get_robot(name)
    design = sized(design, robot)
    original, scaled = compile_design(robot, robot.original_design()), compile_design(robot, design)
    scale_of = dict(zip(robot.design_names, design_to_scales(design)))
    for link in robot.links:
        s = scale_of[link.name]
        geom0, geom1 = original.geom(link.name), scaled.geom(link.name)
        np.testing.assert_allclose(geom1.pos, s * geom0.pos, rtol=1e-5, atol=1e-9)  # MJCF holds 6 digits
        assert geom1.size[1] == pytest.approx(s * geom0.size[1], rel=1e-5)
        assert geom1.size[0] == pytest.approx(link.geom.radius)
        parent_scale = scale_of.get(link.parent, 1.0)
        np.testing.assert_allclose(scaled.body(link.name).pos, parent_scale * original.body(link.name).pos, rtol=1e-5)
        for site in link.sites:
            np.testing.assert_allclose(scaled.site(site.name).pos, original.site(site.name).pos)
    for tip in robot.tips:
        np.testing.assert_allclose(scaled.body(tip.name).pos, scale_of[tip.parent] * original.body(tip.name).pos,
                                   rtol=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_mass_grows_with_capsule_volume_at_constant_density(name):
    robot = get_robot(name)
    densities = []
    for design in [robot.original_design(), *(sized(d, robot) for d in DESIGNS)]:
        model = compile_design(robot, design)
        capsules = model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE
        r, h = model.geom_size[capsules, 0], model.geom_size[capsules, 1]
        spheres = model.geom_size[model.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE, 0]  # the ant's torso
        volume = np.sum(np.pi * r**2 * 2 * h + 4 / 3 * np.pi * r**3) + np.sum(4 / 3 * np.pi * spheres**3)
        densities.append(model.body_mass.sum() / volume)
    assert np.allclose(densities, densities[0], rtol=1e-5)
    light, heavy = compile_design(robot, np.zeros(robot.design_dim)), compile_design(robot, np.ones(robot.design_dim))
    assert light.body_mass.sum() < compile_design(robot, robot.original_design()).body_mass.sum() < heavy.body_mass.sum()


def site_heights(model, qpos):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return {model.site(i).name: float(data.site_xpos[i, 2]) for i in range(model.nsite)}


def test_original_cheetah_is_the_authors():
    """The numbers of MOCHA's `xmls/cheetah.xml` (docs/fidelity.md): default density, no springs."""
    robot = get_robot("cheetah")
    model = compile_design(robot, robot.original_design())
    assert model.body_mass.sum() == pytest.approx(21.44, abs=5e-3)
    expected_pos = {"torso": (0, 0, 0.65), "bthigh": (-0.5, 0, 0), "bshin": (0.2, 0, -0.26),
                    "bfoot": (-0.28, 0, -0.14), "btoe": (0.054, 0, -0.188), "fthigh": (0.5, 0, 0),
                    "fshin": (-0.14, 0, -0.24), "ffoot": (0.13, 0, -0.18), "ftoe": (0.09, 0, -0.14)}
    for body, pos in expected_pos.items():
        np.testing.assert_allclose(model.body(body).pos, pos, atol=1e-9)
    half_lengths = {"bthigh": 0.164, "bshin": 0.15, "bfoot": 0.094, "fthigh": 0.133, "fshin": 0.106, "ffoot": 0.07}
    for geom, h in half_lengths.items():
        assert model.geom(geom).size[1] == pytest.approx(h)
    legs = slice(3, None)
    np.testing.assert_allclose(model.jnt_stiffness[legs], 1.0)
    np.testing.assert_allclose(model.dof_damping[legs], 0.1)
    np.testing.assert_allclose(model.dof_armature[legs], 0.1)
    assert not model.jnt_stiffness[:3].any() and not model.dof_damping[:3].any()
    np.testing.assert_allclose(model.geom_friction[model.geom("bthigh").id], [0.4, 0.1, 0.1])
    np.testing.assert_allclose(model.geom_friction[model.geom("floor").id], [1.0, 0.005, 0.0001])  # MuJoCo's default
    assert model.opt.timestep == 0.01 and model.opt.iterations == 4 and model.opt.ls_iterations == 8
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    np.testing.assert_allclose(model.actuator_gear[:, 0], [90, 60, 30, 120, 90, 60])
    np.testing.assert_allclose(np.rad2deg(model.jnt_range[model.joint("bthigh").id]), [-60, 60], rtol=1e-5)
    np.testing.assert_allclose(np.rad2deg(model.jnt_range[model.joint("bfoot").id]), [-230, 50], rtol=1e-5)
    heights = site_heights(model, model.qpos0)
    assert heights["bfoot_tip"] == pytest.approx(0.062, abs=1e-3) and heights["ffoot_tip"] == pytest.approx(0.090, abs=1e-3)
    assert heights["head_tip"] == pytest.approx(0.846, abs=1e-3)


def test_original_walker_is_the_authors():
    """The numbers of MOCHA's `xmls/walker.xml`: leg 0.45 below the hip, foot 0.5 below the knee."""
    robot = get_robot("walker")
    model = compile_design(robot, robot.original_design())
    expected_pos = {"right_thigh": (0, -0.05, -0.3), "right_leg": (0, 0, -0.45), "right_foot": (0, 0, -0.5),
                    "left_thigh": (0, 0.05, -0.3), "left_leg": (0, 0, -0.45), "left_foot": (0, 0, -0.5)}
    for body, pos in expected_pos.items():
        np.testing.assert_allclose(model.body(body).pos, pos, atol=1e-9)
    assert not model.jnt_pos.any()
    # density 1000 (MuJoCo's default): the torso capsule alone is pi r^2 (2h) + 4/3 pi r^3 of water
    r, h = 0.07, 0.3
    assert model.body("torso").mass == pytest.approx(1000 * (np.pi * r**2 * 2 * h + 4 / 3 * np.pi * r**3))
    assert model.npair == 2 and not model.geom_contype.any()
    assert model.opt.timestep == 0.01 and model.opt.iterations == 2 and model.opt.ls_iterations == 5
    np.testing.assert_allclose(model.actuator_gear[:, 0], [100, 50, 20, 100, 50, 20])
    heights = site_heights(model, model.qpos0)
    assert heights["rfoot"] == heights["lfoot"] == pytest.approx(-1.25) and heights["head"] == pytest.approx(0.3)


@pytest.mark.parametrize("name", NAMES)
def test_exported_mjcf_compiles_to_the_same_model(name):
    robot = get_robot(name)
    design = RNG.random(robot.design_dim)
    exported = mujoco.MjModel.from_xml_string(design_mjcf(robot, design))
    built = compile_design(robot, design)
    for field in ("body_pos", "body_mass", "body_inertia", "geom_size", "geom_pos", "jnt_pos", "dof_invweight0"):
        np.testing.assert_array_equal(getattr(exported, field), getattr(built, field))
    np.testing.assert_allclose(exported.key("start").qpos, start_qpos(robot, built), atol=1e-5)  # 6 digits
    sites = {exported.site(i).name for i in range(exported.nsite)}
    assert set(robot.sites) | set(robot.start_sites) <= sites


def test_original_hopper_is_dm_controls():
    """dm_control's and MO-Playground's `hopper.xml` with the pelvis fixed to the torso: thigh
    0.33, leg (their calf) 0.32, foot from -0.08 to 0.17, their joint defaults, ranges and gears."""
    robot = get_robot("hopper")
    model = compile_design(robot, robot.original_design())
    expected_pos = {"torso": (0, 0, 0), "thigh": (0, 0, -0.25), "leg": (0, 0, -0.33), "foot": (0, 0, -0.32)}
    for body, pos in expected_pos.items():
        np.testing.assert_allclose(model.body(body).pos, pos, atol=1e-9)
    for geom, (radius, half_length) in {"torso": (0.0653, 0.125), "pelvis": (0.065, 0.075), "thigh": (0.04, 0.165),
                                        "leg": (0.03, 0.16), "foot": (0.04, 0.125)}.items():
        np.testing.assert_allclose(model.geom(geom).size[:2], (radius, half_length), rtol=1e-6)
    np.testing.assert_allclose(model.geom("foot").pos, (0.045, 0, 0), atol=1e-9)
    legs = slice(3, None)
    np.testing.assert_allclose(model.dof_damping[legs], 0.05)
    np.testing.assert_allclose(model.dof_armature[legs], 0.2)
    assert not model.dof_damping[:3].any() and not model.jnt_stiffness.any()
    for joint, limits in {"hip": (-170, 10), "knee": (-5, 150), "ankle": (-45, 45)}.items():
        np.testing.assert_allclose(np.rad2deg(model.jnt_range[model.joint(joint).id]), limits, rtol=1e-5)
    np.testing.assert_allclose(model.actuator_gear[:, 0], [40, 30, 10])
    body_geoms = model.geom_bodyid > 0  # only the foot-floor pair touches
    assert model.npair == 1 and not model.geom_contype[body_geoms].any() and not model.geom_conaffinity[body_geoms].any()
    assert model.opt.timestep == 0.01 and model.opt.iterations == 4 and model.opt.ls_iterations == 10
    assert model.body_mass.sum() == pytest.approx(12.439, abs=1e-3)
    heights = site_heights(model, start_qpos(robot, model))
    assert heights["sole"] == pytest.approx(0.02) and heights["torso"] == pytest.approx(0.96)


def test_unknown_robot_names_the_known_ones():
    with pytest.raises(ValueError, match="unknown robot 'spider'; choose one of: ant, cheetah, hopper, walker, or load your "
                                         "own robot file as path/to/robot.py:NAME"):
        get_robot("spider")


@pytest.mark.parametrize("design, message", [
    (np.full(5, 0.5), "have 6 entries"),
    (np.full(6, 1.2), r"outside \[0, 1\]"),
    (np.array([0.5, 0.5, np.nan, 0.5, 0.5, 0.5]), r"outside \[0, 1\]"),
    (np.full(6, -0.1), r"outside \[0, 1\]"),
])
def test_bad_designs_are_refused(design, message):
    with pytest.raises(ValueError, match=message):
        design_mjcf(get_robot("cheetah"), design)
