"""Robots defined in a file of the user's (`path/to/robot.py:NAME`, docs/robots.md).

The built-in hopper's own file, copied outside the repository, is the user's file: loaded by
path it gives the built-in hopper's models and rewards; each mistake of docs/robots.md, made in
a copy, is refused with an error that names it; and a tiny CPU training run of the copy is
found again by the commands that read its config.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

import envs.hopper
from envs import RobotDefinitionError, get_robot
from envs.builder import compile_design
from mocha_torch.cli import main
from mocha_torch.env import MochaEnv, SimConfig
from mocha_torch.sim.design_fields import design_fields

HOPPER_SOURCE = Path(envs.hopper.__file__).read_text()
DOC = Path(__file__).parent.parent / "docs" / "robots.md"
DESIGNS = np.array([[1 / 3] * 3, [0.0] * 3, [1.0] * 3, [0.2, 0.9, 0.4]], dtype=np.float32)
# MO-PPO at its smallest: 2 designs x 2 trade-offs x 2 trials, 8 steps, networks of 16 units
TINY = ["--preset", "cpu", "--designs", "2", "--tradeoffs", "2", "--trials", "2", "--unroll", "8",
        "--network.encoder-hidden", "16", "16", "--network.embedding-dim", "8", "--network.base-hidden", "16", "16",
        "--ppo.minibatches", "2", "--eval-every", "0", "--checkpoint-every", "1", "--progress", "false"]
TINY_STEPS = 2 * 2 * 2 * 8


def robot_file(folder: Path, source: str = HOPPER_SOURCE, name: str = "hopper.py") -> Path:
    path = folder / name
    path.write_text(source)
    return path


def edited(old: str, new: str) -> str:
    """The hopper's file with one edit (which must apply exactly once)."""
    assert HOPPER_SOURCE.count(old) == 1, old
    return HOPPER_SOURCE.replace(old, new)


def test_the_documented_example_is_the_hopper_file():
    """docs/robots.md shows envs/hopper.py whole, as the file to copy."""
    doc = DOC.read_text()
    start = doc.index("```python\n") + len("```python\n")
    assert doc[start:doc.index("```\n", start)] == HOPPER_SOURCE


@pytest.fixture(scope="module")
def user_hopper(tmp_path_factory):
    return get_robot(f"{robot_file(tmp_path_factory.mktemp('user'))}:HOPPER")


def numeric_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of a compiled model but the names (the model's name differs)."""
    return {k: getattr(model, k) for k in dir(model)
            if not k.startswith(("_", "name")) and isinstance(getattr(model, k), np.ndarray)}


def test_a_file_outside_the_repository_gives_the_built_in_model(user_hopper):
    hopper = get_robot("hopper")
    assert user_hopper is not hopper and user_hopper.name.endswith("hopper.py:HOPPER")
    for design in DESIGNS.astype(np.float64):
        ours, builtin = numeric_fields(compile_design(user_hopper, design)), numeric_fields(compile_design(hopper, design))
        assert ours.keys() == builtin.keys()
        for field, value in builtin.items():
            np.testing.assert_array_equal(ours[field], value, err_msg=f"{field} of design {design}")
    assert design_fields(user_hopper) == design_fields(hopper)


def test_the_batched_field_diff_finds_the_hoppers_fields(user_hopper):
    """Scaling the hopper's links changes the same fields as MOCHA's robots' (docs/simulation.md)."""
    fields = design_fields(get_robot("hopper"))
    assert fields == design_fields(get_robot("cheetah"))
    assert {"body_pos", "body_mass", "body_inertia", "geom_size", "geom_pos", "dof_invweight0"} <= set(fields)


def test_a_file_robot_steps_and_rewards_as_the_built_in_one(user_hopper):
    worlds = []
    for robot in (get_robot("hopper"), user_hopper):
        env = MochaEnv(robot, len(DESIGNS), sim=SimConfig(check_inputs=False))
        env.set_designs(torch.as_tensor(DESIGNS))
        env.reset()
        actions = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (30, len(DESIGNS), 3)), dtype=torch.float32)
        worlds.append([env.step(a)[:3] for a in actions])
    for t, (ours, builtin) in enumerate(zip(*worlds)):
        for a, b in zip(ours, builtin):
            torch.testing.assert_close(a, b, rtol=0, atol=0, msg=f"step {t}")


def test_a_spec_is_loaded_once_and_relative_paths_find_the_same_robot(user_hopper, monkeypatch):
    folder = Path(user_hopper.name.rpartition(":")[0]).parent
    monkeypatch.chdir(folder)
    assert get_robot("hopper.py:HOPPER") is user_hopper is get_robot(user_hopper.name)
    import mocha_torch as mt

    assert mt.make_env("hopper.py:HOPPER", 2).robot is user_hopper


MISTAKES = [
    # (what the user did, the edit of the hopper's file, text the error must contain)
    ("a link whose parent does not exist", ('Link("leg", "thigh"', 'Link("leg", "thihg"'),
     "link 'leg' has parent 'thihg', which is not a known parent (torso, thigh)"),
    ("duplicate link names", ('Link("foot", "leg"', 'Link("leg", "leg"'), "link name 'leg' appears twice"),
    ("no links (design dimension zero)", ("    links=LINKS,\n", "    links=(),\n"),
     "it has no links, so its design dimension would be zero"),
    ("empty objective_names", ('objective_names=("run", "energy"),', "objective_names=(),"),
     "objective_names is empty"),
    ("a start site that does not exist", ('start_sites=("sole",),', 'start_sites=("heel",),'),
     "start site 'heel' does not exist; the model's sites are: torso, sole"),
    ("a tracked site that does not exist", ('sites=("torso",),', 'sites=("head",),'),
     "tracked site 'head' does not exist; the model's sites are: torso, sole"),
    ("rewards of the wrong shape", ("torch.stack([run, energy], dim=-1) + 1.0", "run + energy + 1.0"),
     "rewards() must return [N, n_obj] = [2, 2] (one column per objective: run, energy); it returned a tensor "
     "of shape [2]"),
    ("rewards that fail on the step", ("ctx.qfrc_actuator[:, 3:]", "ctx.qfrc_actuator[:, 3:, 1]"),
     "rewards() raised IndexError"),
    ("terminated that is not boolean", ("return (ctx.site_z[:, 0] < FALL_HEIGHT) |", "return 1.0 * (ctx.site_z[:, 0] < FALL_HEIGHT) +"),
     "terminated() must return [N] = [2] of dtype torch.bool; it returned a tensor of shape [2], dtype torch.float32"),
    ("a joint range without the start angle 0", ('Joint("knee", (-5, 150))', 'Joint("knee", (5, 150))'),
     "joint 'knee' has range (5, 150) degrees, which does not contain 0"),
    ("a base without the torso", ('    torso.add_site(name="torso")\n', '    torso.add_site(name="torso")\n    torso.name = "body"\n'),
     "build_base() made no body named 'torso'; the links hang from it"),
    ("a free root on the planar base", ('    link_class="hopper",\n', '    link_class="hopper",\n    root=__import__("envs").FREE,\n'),
     "build_base() must give 'torso' exactly one free joint (position x, y, z, then the orientation quaternion w, "
     "x, y, z) (root='free') and add no other joint; the model has ['rootx', 'rootz', 'rooty'] on the torso"),
    ("a motor in the base", ('    torso.add_site(name="torso")\n',
                             '    torso.add_site(name="torso")\n    spec.add_actuator(target="rootx", trntype=mujoco.mjtTrn.mjTRN_JOINT)\n'),
     "build_base() adds 1 actuator(s); every actuator comes from a link"),
    ("lists instead of tuples", ('start_sites=("sole",),', 'start_sites=["sole"],'),
     "write its parts as tuples, not lists (links, sites, positions, ranges): unhashable type: 'list'"),
    ("an error while importing", ("FOOT_RADIUS = 0.04\n", "FOOT_RADIUS = 0.04 / undefined_name\n"),
     f"failed, line {HOPPER_SOURCE.splitlines().index('FOOT_RADIUS = 0.04') + 1}: NameError: name 'undefined_name' "
     f"is not defined"),
]


@pytest.mark.parametrize("edit, problem", [m[1:] for m in MISTAKES], ids=[m[0] for m in MISTAKES])
def test_each_mistake_gets_an_error_that_names_it(tmp_path, edit, problem):
    path = robot_file(tmp_path, edited(*edit))
    with pytest.raises(RobotDefinitionError) as error:
        get_robot(f"{path}:HOPPER")
    assert problem in str(error.value)
    assert str(path) in str(error.value)  # which file


@pytest.mark.parametrize("spec, problem", [
    ("{tmp}/missing.py:HOPPER", "robot file {tmp}/missing.py does not exist"),
    ("{tmp}/hopper.py", "names a file but not the robot in it; write path/to/robot.py:NAME"),
    ("{tmp}/hopper.py:HOPPR", "robot file {tmp}/hopper.py has no attribute 'HOPPR'; the ParametricRobots it "
                              "defines: HOPPER"),
    ("{tmp}/hopper.py:LINKS", "{tmp}/hopper.py:LINKS is a tuple, not a ParametricRobot"),
])
def test_a_bad_spec_says_what_to_write(tmp_path, spec, problem):
    robot_file(tmp_path)
    with pytest.raises(RobotDefinitionError) as error:
        get_robot(spec.format(tmp=tmp_path))
    assert problem.format(tmp=tmp_path) in str(error.value)


def test_the_cli_refuses_a_bad_robot_file_before_any_work(tmp_path, capsys):
    path = robot_file(tmp_path, edited('start_sites=("sole",),', 'start_sites=("heel",),'))
    with pytest.raises(SystemExit) as exit_:
        main(["train", f"{path}:HOPPER", "--run-dir", str(tmp_path / "run")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument robot:" in err and "start site 'heel' does not exist" in err and "docs/robots.md" in err
    assert not (tmp_path / "run").exists()


def test_a_run_of_a_robot_file_records_it_and_is_found_again(tmp_path, monkeypatch, capsys):
    """Train from a relative spec (default run folder), then resume, evaluate and export by the spec."""
    (tmp_path / "robots").mkdir()
    path = robot_file(tmp_path / "robots")
    monkeypatch.chdir(tmp_path)
    main(["train", "robots/hopper.py:HOPPER", "--steps", str(TINY_STEPS), *TINY])
    run = tmp_path / "runs" / "hopper-HOPPER-mdh-seed0"
    assert json.loads((run / "config.json").read_text())["robot"] == f"{path}:HOPPER"  # absolute
    main(["train", f"{path}:HOPPER", "--resume", str(run), "--steps", str(2 * TINY_STEPS)])
    main(["evaluate", str(run), "--design", "0.2,0.5,0.9", "--tradeoff", "0.5,0.5", "--trials", "1", "--steps", "5"])
    main(["export-design", "robots/hopper.py:HOPPER", "--design", "0.2,0.5,0.9", "-o", str(tmp_path / "d.xml")])
    out = capsys.readouterr().out
    assert "resuming" in out and "run:" in out and "energy:" in out
    exported = mujoco.MjModel.from_xml_path(str(tmp_path / "d.xml"))
    builtin = compile_design(get_robot("hopper"), np.array([0.2, 0.5, 0.9]))
    np.testing.assert_array_equal(exported.body_pos, builtin.body_pos)
    np.testing.assert_array_equal(exported.geom_size, builtin.geom_size)
    # the searches, a saved set's rollout and the explorer find the file's robot by the run's spec
    from test_search_end_to_end import PARETO_TINY

    main(["pareto", str(run), *PARETO_TINY, "--constraint", "thigh + leg <= 3"])
    front = run / "pareto" / "front.json"
    assert json.loads(front.read_text())["robot"] == f"{path}:HOPPER"
    trajectory = tmp_path / "front0.npz"
    main(["render", str(run), "--from-set", str(front), "--index", "0", "--steps", "5", "--no-video",
          "--save-trajectory", str(trajectory)])
    main(["explore", str(run), "--no-pictures", "-o", str(tmp_path / "page.html")])
    assert trajectory.is_file() and (tmp_path / "page.html").stat().st_size > 1e5
