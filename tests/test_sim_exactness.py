"""Per-world designs are exact: the batched MuJoCo Warp model against C MuJoCo, design by design.

(a) Every array of the batched model, world by world, equals MuJoCo Warp's own conversion
of that design's C MuJoCo model. (b) Stepping agrees with C MuJoCo on the exported MJCF.
The dynamics comparisons run both solvers to convergence so that what is left is float32
against float64, and the tolerance is set from the original design's own drift. Each of
the 100 control steps starts from C MuJoCo's state (teacher forcing): free-running, a joint
reaching its limit or a foot touching down in one precision and not the other makes the
trajectories part chaotically (docs/simulation.md has the free-running numbers).
"""

import dataclasses

import mujoco
import mujoco_warp as mjw
import numpy as np
import pytest
import torch
import warp as wp
from mujoco_warp._src import types as mjw_types
from mujoco_warp._src import warp_util

from envs import get_robot
from envs.builder import compile_design, design_mjcf
from mocha_torch.env import MochaEnv, SimConfig
from mocha_torch.sim.design_fields import UNBATCHABLE_OK

STEPS = 100
RNG = np.random.default_rng(7)
# two original worlds (their drift sets the tolerance), the two corners, five random designs;
# a robot with fewer design dimensions takes the first columns
DESIGNS = np.concatenate([np.full((2, 6), 1 / 3), np.zeros((1, 6)), np.ones((1, 6)), RNG.random((5, 6))]).astype(np.float32)
N = len(DESIGNS)
N_ORIGINAL = 2
ROBOT_NAMES = ["cheetah", "hopper", "walker"]


def designs_of(robot) -> np.ndarray:
    """`DESIGNS` [N, design_dim] of `robot`."""
    return DESIGNS[:, : robot.design_dim]


def converged(robot):
    """The same robot with the solver run to convergence (both C MuJoCo and MuJoCo Warp)."""
    def build_base():
        spec = robot.build_base()
        spec.option.iterations, spec.option.ls_iterations, spec.option.tolerance = 100, 50, 1e-12
        return spec
    return dataclasses.replace(robot, build_base=build_base)


def make(robot):
    env = MochaEnv(robot, N, sim=SimConfig(check_inputs=False))
    env.set_designs(torch.as_tensor(designs_of(robot)))
    env.reset()
    return env


def c_models(robot):
    return [mujoco.MjModel.from_xml_string(design_mjcf(robot, d.astype(np.float64))) for d in designs_of(robot)]


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_batched_field_equals_the_designs_own_model(name):
    robot = get_robot(name)
    env = make(robot)
    fields = [f.name for f in dataclasses.fields(mjw_types.Model) if warp_util.is_array_spec(f.type)]
    for i, design in enumerate(designs_of(robot)):
        reference = mjw.put_model(compile_design(robot, design.astype(np.float64)))
        for field in fields:
            ours, theirs = getattr(env.sim.model, field), getattr(reference, field)
            if ours is None or ours.size == 0:
                continue
            ours, theirs = wp.to_torch(ours), wp.to_torch(theirs)
            if field in env.sim.fields:
                ours, theirs = ours[i], theirs[0]
            if field in UNBATCHABLE_OK:
                continue
            torch.testing.assert_close(ours, theirs, rtol=0, atol=0, msg=f"{name} design {i}: field {field}")


def drift(robot, env, teacher_forced: bool, actions: np.ndarray) -> np.ndarray:
    """Largest |qpos| difference per world between the batched env and C MuJoCo over STEPS."""
    models = c_models(robot)
    datas = [mujoco.MjData(m) for m in models]
    start = env.qpos.double().numpy().copy()
    for data, q in zip(datas, start):
        data.qpos[:] = q
    sim, worst = env.sim, np.zeros(N)
    for t in range(STEPS):
        if teacher_forced:
            for view, attr in ((sim.qpos, "qpos"), (sim.qvel, "qvel"), (sim.qacc_warmstart, "qacc_warmstart")):
                view.copy_(torch.as_tensor(np.stack([getattr(d, attr) for d in datas])))
        ctrl = robot.action_transform(torch.as_tensor(actions[t]))
        sim.ctrl.copy_(ctrl)
        sim.step()
        for i, (model, data) in enumerate(zip(models, datas)):
            data.ctrl[:] = ctrl[i].numpy()
            for _ in range(robot.control_substeps):
                mujoco.mj_step(model, data)
            worst[i] = max(worst[i], np.abs(data.qpos - sim.qpos[i].double().numpy()).max())
    return worst


CASES = [(name, True) for name in ROBOT_NAMES]


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}-{'teacher' if c[1] else 'free'}")
def case(request):
    name, teacher = request.param
    robot = converged(get_robot(name))
    actions = np.random.default_rng(3).uniform(-1, 1, (STEPS, N, robot.design_dim)).astype(np.float32)  # one motor a link
    return robot, teacher, actions


@pytest.fixture(scope="module")
def case_drift(case) -> np.ndarray:
    """`drift` of the case's batched env as built, per world (computed once per robot)."""
    robot, teacher, actions = case
    return drift(robot, make(robot), teacher, actions)


def tolerance(errors: np.ndarray) -> float:
    return 20 * max(errors[:N_ORIGINAL].max(), 1e-7)


def test_batched_dynamics_match_c_mujoco_for_every_design(case, case_drift):
    robot, teacher, _ = case
    errors = case_drift
    tol = tolerance(errors)
    print(f"\n{robot.name} ({'teacher-forced' if teacher else 'free-running'}): original drift "
          f"{errors[:N_ORIGINAL].max():.2e}, tolerance {tol:.2e}, worst design {errors.max():.2e}")
    assert errors.max() <= tol, f"per-design drift {errors} exceeds {tol:.2e}"


@pytest.mark.parametrize("field", ["dof_invweight0", "body_invweight0"])
def test_leaving_a_derived_field_at_the_original_breaks_the_match(case, case_drift, field):
    robot, teacher, actions = case
    env = make(robot)
    view = env.sim.field_views[field]
    view.copy_(view[0:1].expand_as(view).clone())  # world 0 holds the original design
    errors = drift(robot, env, teacher, actions)
    assert errors.max() > tolerance(case_drift)
