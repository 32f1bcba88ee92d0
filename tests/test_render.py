"""Videos: a rollout of a tiny trained cheetah run is recorded exactly as the env steps it,
rendered offscreen (EGL on Mesa's llvmpipe here), written as .mp4 and .gif that decode back,
and reached through `mocha-torch render` from a saved Pareto set and from a saved trajectory."""

import dataclasses
import json

import imageio_ffmpeg
import numpy as np
import pytest
import torch
from PIL import Image

from envs import get_robot
from mocha_torch.cli import main
from mocha_torch.env import MochaEnv
from mocha_torch.evaluation import RunEvaluator
from mocha_torch.render import RenderSetupError
from mocha_torch.render.design_sets import gallery_entries
from mocha_torch.render.frames import design_stills, render_trajectory
from mocha_torch.render.gl import use_gl_backend
from mocha_torch.render.trajectory import Trajectory, rollout_trajectory
from mocha_torch.render.video import write_video
from mocha_torch.runner.run import load_run
from mocha_torch.columns import design_columns
from test_search_end_to_end import run_dir  # noqa: F401 (the tiny trained cheetah run, a fixture)

TRADEOFF, DESIGN = [0.2, 0.3, 0.5], [0.1, 0.9, 0.5, 0.2, 0.7, 0.4]
SMALL = ["--width", "64", "--height", "48"]


@pytest.fixture(scope="module")
def run(run_dir):  # noqa: F811 (the imported fixture)
    return load_run(run_dir)


@pytest.fixture(scope="module")
def front(run_dir):  # noqa: F811
    """A saved Design Pareto set of the run: RUN_DIR/pareto/front.json, 3 entries."""
    main(["pareto", str(run_dir), "--pop-size", "4", "--generations", "1", "--trials", "1", "--eval-points", "3",
          "--steps", "5"])
    return run_dir / "pareto" / "front.json"


@pytest.fixture(scope="module")
def trajectory(run):
    return rollout_trajectory(run, TRADEOFF, DESIGN, steps=40, seed=3)


def test_trajectory_is_the_env_rollout_of_the_policy(run, trajectory):
    env = MochaEnv(get_robot("cheetah"), 1, "cpu", seed=3)
    env.set_designs(torch.tensor([DESIGN]))
    obs, policy = env.reset(), run.policy(TRADEOFF, DESIGN)
    qpos, rewards = [env.qpos[0].clone()], []
    for _ in range(40):
        obs, reward, *_ = env.step(policy(obs))
        qpos.append(env.qpos[0].clone())
        rewards.append(reward[0])
    np.testing.assert_array_equal(trajectory.qpos, torch.stack(qpos).numpy())
    np.testing.assert_allclose(trajectory.rewards, torch.stack(rewards).numpy(), rtol=1e-6)
    assert trajectory.qpos.shape == (41, 9) and trajectory.qvel.shape == (41, 9) and trajectory.dt == 0.01
    # The same return as `evaluate --trials 1 --seed 3 --steps 40`, through the batched evaluator.
    evaluated = RunEvaluator(run, 1, 1, seed=3, steps=40).returns([TRADEOFF], [DESIGN])[0, 0]
    np.testing.assert_allclose(trajectory.returns, evaluated, rtol=1e-5)


def test_a_finished_episode_ends_on_the_pose_that_finished_it(run, trajectory, monkeypatch):
    # An episode of 25 steps: the env restarts the world inside the 25th step.
    short = dataclasses.replace(get_robot("cheetah"), episode_length=25)
    monkeypatch.setattr(run.dir, "robot", short)
    ended = rollout_trajectory(run, TRADEOFF, DESIGN, steps=40, seed=3)
    assert len(ended.qpos) == 26 and len(ended.rewards) == 25
    np.testing.assert_array_equal(ended.qpos, trajectory.qpos[:26])


def test_frames_show_the_robot_moving(trajectory):
    frames = render_trajectory(trajectory, width=96, height=64, fps=30)
    assert frames.shape == (13, 64, 96, 3) and frames.dtype == np.uint8  # 0.4 s at 30 fps, both ends
    assert all(frame.std() > 10 for frame in frames)  # sky, floor and robot, not one colour
    # The robot (grey capsules) is in view and moves: the floor and sky are blue.
    grey = robot_pixels(frames)
    assert grey[:, 8:56, 16:80].sum((1, 2)).min() > 50
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 2


def robot_pixels(images: np.ndarray) -> np.ndarray:
    """Where `images [..., 3]` show the robot: grey pixels (the floor and sky are blue)."""
    return (images.max(-1).astype(int) - images.min(-1) < 12) & (images.min(-1) > 60)


def test_videos_decode_back_with_every_frame(trajectory, tmp_path):
    frames = render_trajectory(trajectory, width=64, height=48, fps=50)
    write_video(frames, tmp_path / "out.mp4", fps=50)
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "out.mp4"))
    meta = next(reader)
    decoded = np.stack([np.frombuffer(f, np.uint8).reshape(48, 64, 3) for f in reader])
    assert meta["size"] == (64, 48) and meta["fps"] == 50 and len(decoded) == len(frames) == 21
    assert np.abs(decoded.astype(int) - frames).mean() < 8  # H.264 is lossy, not wrong
    write_video(frames, tmp_path / "out.gif", fps=50)
    gif = Image.open(tmp_path / "out.gif")
    assert gif.n_frames == len(frames) and gif.size == (64, 48)


def test_render_from_a_pareto_set_then_from_the_saved_trajectory(run_dir, front, tmp_path, capsys):  # noqa: F811
    entry = json.loads(front.read_text())["front"][2]
    saved = tmp_path / "rollout.npz"
    main(["render", str(run_dir), "--from-set", str(front), "--index", "2", "--steps", "12", *SMALL,
          "-o", str(tmp_path / "set.mp4"), "--save-trajectory", str(saved)])
    assert "rolled out 12 steps of cheetah" in capsys.readouterr().out
    traj = Trajectory.load(saved)
    robot = get_robot("cheetah")
    np.testing.assert_array_equal(traj.design, [entry[f"d_{n}"] for n in robot.design_names])
    np.testing.assert_array_equal(traj.tradeoff, [entry[f"w_tilde_{n}"] for n in robot.objective_names])
    assert traj.qpos.shape == (13, 9) and traj.robot == "cheetah" and "<mujoco" in traj.mjcf
    main(["render", "--trajectory", str(saved), "--fps", "100", *SMALL, "-o", str(tmp_path / "again.gif")])
    assert "wrote" in capsys.readouterr().out and Image.open(tmp_path / "again.gif").n_frames == 13
    assert next(imageio_ffmpeg.read_frames(str(tmp_path / "set.mp4")))["size"] == (64, 48)


def test_a_generalist_design_takes_its_tradeoff_from_the_command_line(run_dir, tmp_path, capsys):  # noqa: F811
    robot = get_robot("cheetah")
    designs = tmp_path / "generalist.json"  # as write_generalist lays it out
    designs.write_text(json.dumps({"designs": [{"label": "generalist", **design_columns(robot, np.array(DESIGN))}]}))
    saved = tmp_path / "generalist.npz"
    args = ["render", str(run_dir), "--from-set", str(designs), "--index", "0", "--steps", "3", "--no-video",
            "--save-trajectory", str(saved)]
    with pytest.raises(SystemExit, match="without a trade-off; give one with --tradeoff"):
        main(args)
    main([*args, "--tradeoff", "1,0,0"])
    np.testing.assert_allclose(Trajectory.load(saved).design, DESIGN)


@pytest.mark.parametrize("args, message", [
    (["--from-set", "{front}", "--index", "7"], r"--index 7 is out of range: .* holds 3 entries, choose 0..2"),
    (["--design", "0.5,0.5,0.5,0.5,0.5,1.5", "--tradeoff", "1,0,0"], r"designs lie outside \[0, 1\]"),
    (["--design", "0.5,0.5,0.5,0.5,0.5,0.5", "--tradeoff", "0.5,0.6,0"], "trade-offs are off the simplex"),
    (["--design", "0.5,0.5,0.5,0.5,0.5,0.5"], "give --design and --tradeoff, or --from-set FILE --index I"),
    (["--from-set", "{missing}", "--index", "0"], "No such file or directory"),
    (["--from-set", "{run}/checkpoint.pt", "--index", "0"], "is not a saved set of designs"),
])
def test_bad_render_input_gets_a_clear_error(run_dir, front, tmp_path, args, message):  # noqa: F811
    paths = {"front": front, "missing": tmp_path / "nope.json", "run": run_dir}
    with pytest.raises(SystemExit, match=message):
        main(["render", str(run_dir), *(a.format(**paths) for a in args), *SMALL, "-o", str(tmp_path / "x.mp4")])


@pytest.mark.parametrize("args, message", [
    (["-o", "{tmp}/x.avi"], "name it .mp4 or .gif"),
    (["--width", "63", "-o", "{tmp}/x.mp4"], "even frame size"),
    (["--no-video"], "--no-video only saves the rollout: give --save-trajectory FILE, and no -o"),
    (["-o", "{tmp}/x.gif", "--design", "0.5,0.5,0.5,0.5,0.5,0.5"], "leave out --design"),
    (["-o", "{tmp}/x.gif", "--camera", "top"], "has no camera 'top'; use side"),
])
def test_bad_video_options_get_a_clear_error(trajectory, tmp_path, args, message):
    trajectory.save(tmp_path / "t.npz")
    with pytest.raises(SystemExit, match=message):
        main(["render", "--trajectory", str(tmp_path / "t.npz"), *SMALL, *(a.format(tmp=tmp_path) for a in args)])


def test_a_camera_the_model_lacks_is_refused_before_the_rollout_is_saved(run_dir, tmp_path):  # noqa: F811
    """Found by fuzzing: `--save-trajectory` had written the rollout before the camera was refused."""
    with pytest.raises(SystemExit, match="the cheetah model has no camera ''; use side"):
        main(["render", str(run_dir), "--design", "0.5,0.5,0.5,0.5,0.5,0.5", "--tradeoff", "0.2,0.3,0.5", "--steps",
              "2", *SMALL, "-o", str(tmp_path / "v.gif"), "--save-trajectory", str(tmp_path / "t.npz"), "--camera", ""])
    assert not any(tmp_path.iterdir())


def test_a_saved_trajectory_is_checked_when_loaded(trajectory, tmp_path):
    dataclasses.replace(trajectory, robot="dog").save(tmp_path / "dog.npz")
    with pytest.raises(ValueError, match="unknown robot 'dog'; choose one of: ant, cheetah, hopper, walker"):
        Trajectory.load(tmp_path / "dog.npz")
    np.savez(tmp_path / "other.npz", qpos=trajectory.qpos)
    with pytest.raises(ValueError, match="not a trajectory of mocha-torch render .it lacks robot, design"):
        Trajectory.load(tmp_path / "other.npz")


def test_no_working_gl_backend_names_the_debian_packages(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setenv("PYOPENGL_PLATFORM", "glx")  # neither EGL nor OSMesa accepts it
    with pytest.raises(RenderSetupError, match="libegl1 libegl-mesa0 libgl1-mesa-dri.*libosmesa6"):
        use_gl_backend.__wrapped__()


def test_gallery_keeps_distinct_designs_evenly_spaced_along_the_front(tmp_path):
    robot = get_robot("cheetah")
    designs = [[0.1 * i] * 6 for i in range(6)]
    rows = [design_columns(robot, d) | {"w_star_run": i / 11, "w_star_height": 0.0, "w_star_energy": 1 - i / 11}
            for i, d in enumerate(designs + designs[:1] * 6)]  # 6 distinct designs, the first one 7 times
    path = tmp_path / "front.json"
    path.write_text(json.dumps({"objectives": robot.objective_names, "front": rows}))
    found, chosen = gallery_entries(path, limit=3)
    assert found is robot
    np.testing.assert_allclose([d for d, _ in chosen], [designs[0], designs[2], designs[5]])  # of 0..5
    assert chosen[0][1] == "w* = (0.00, 1.00, 0.00)"  # the first entry with that design (run, energy, height)


def test_gallery_draws_every_design_at_one_scale(tmp_path):
    robot = get_robot("cheetah")
    small, large = [0.0] * 6, [1.0] * 6
    path = tmp_path / "generalist.json"
    path.write_text(json.dumps({"robot": "cheetah", "designs": [{"label": "small", **design_columns(robot, small)},
                                                                 {"label": "large", **design_columns(robot, large)}]}))
    main(["gallery", str(path), "-o", str(tmp_path / "g.png"), "--width", "96", "--height", "64"])
    assert Image.open(tmp_path / "g.png").size[0] > 2 * 96
    from envs.builder import design_mjcf

    stills = design_stills([design_mjcf(robot, small), design_mjcf(robot, large)], 96, 64)
    small_px, large_px = (robot_pixels(s).sum() for s in stills)
    assert large_px > 1.5 * small_px > 0  # seen from one distance, the large design looks larger


@pytest.mark.parametrize("args, message", [
    (["-o", "{tmp}/g.jpg"], "name it .png"),
    (["-o", "{tmp}/g.png", "--max", "0"], "--max must be a positive integer"),
])
def test_bad_gallery_input_gets_a_clear_error(front, tmp_path, args, message):
    with pytest.raises(SystemExit, match=message):
        main(["gallery", str(front), *(a.format(tmp=tmp_path) for a in args)])
