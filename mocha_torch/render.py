"""Videos of a trained policy: record a rollout in the batched env, render it with C MuJoCo.

Two steps, because the GPU machine that trains may not hand its checkpoints back:
`rollout_trajectory` records a small `Trajectory` (the design's MJCF and its qpos per
control step) where the run is, and `render_trajectory` turns it into frames anywhere with
`mujoco.Renderer` on a headless OpenGL backend: EGL (a GPU's driver, or Mesa's software
llvmpipe on a CPU), else OSMesa.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import subprocess
import sys
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import mujoco
import numpy as np
import torch

from envs import get_robot
from envs.builder import design_mjcf
from envs.parametric import ParametricRobot
from mocha_torch.algorithm.sampling import check_tradeoffs
from mocha_torch.env import MochaEnv
from mocha_torch.files import read_text, reading
from mocha_torch.runner.run import Run

GL_BACKENDS = ("egl", "osmesa")
GL_PACKAGES = "EGL (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa (apt-get install libosmesa6)"
VIDEO_SUFFIXES = (".mp4", ".gif")
SET_USAGE = "take RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json"
# Renders one tiny frame; run in a child process, which reads MUJOCO_GL at `import mujoco`.
GL_PROBE = "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()"
MAX_FRAME_SIZE = 16384
"""Largest frame width or height: the offscreen buffers of common OpenGL drivers (Mesa's too) stop there."""
FPS_RANGE = (0.01, 1000.0)
"""Frame rates of a video: a GIF frame lasts at most 655 s, and a faster rate only repeats states."""


class RenderSetupError(RuntimeError):
    """Something rendering needs is missing on this machine (an OpenGL library, imageio-ffmpeg)."""


@dataclass
class Trajectory:
    """One rollout of the deterministic policy `H(w, d)`: all a video needs, saved as `.npz`."""

    robot: str
    design: np.ndarray  # [design_dim]
    tradeoff: np.ndarray  # [n_obj], the conditioning trade-off
    qpos: np.ndarray  # [T + 1, nq]: the start state, then the state each control step reached
    qvel: np.ndarray  # [T + 1, nv]
    rewards: np.ndarray  # [T, n_obj]
    returns: np.ndarray  # [n_obj]: undiscounted, alive terms included, as `evaluate` reports
    dt: float  # seconds per control step
    mjcf: str  # the design's model, with its start keyframe

    def save(self, path: str | Path) -> None:
        with open(path, "wb") as f:  # through a file: np.savez would append ".npz" to another suffix
            np.savez(f, **asdict(self))

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        try:
            saved = np.load(path)
        except ValueError:  # neither .npz nor .npy (numpy would unpickle it: refused)
            saved = None
        missing = [f.name for f in fields(cls) if not isinstance(saved, np.lib.npyio.NpzFile) or f.name not in saved]
        if missing:
            raise ValueError(f"{path} is not a trajectory of mocha-torch render (it lacks {', '.join(missing)}); "
                             f"save one with --save-trajectory FILE")
        with saved:
            values = {f.name: saved[f.name] for f in fields(cls)}
        get_robot(str(values["robot"]))  # an unknown robot is an error that lists the known ones
        return cls(**(values | {"robot": str(values["robot"]), "mjcf": str(values["mjcf"]), "dt": float(values["dt"])}))


class _RecordingEnv(MochaEnv):
    """`MochaEnv` that keeps the state each step reached: `step` restarts a finished episode
    before it returns, and a video should end on the pose that finished it."""

    def _reset_worlds(self, mask: torch.Tensor, u: torch.Tensor | None = None) -> None:
        self.reached = self.sim.qpos.clone(), self.sim.qvel.clone()
        super()._reset_worlds(mask, u)


@torch.no_grad()
def rollout_trajectory(run: Run, tradeoff, design, steps: int | None = None, seed: int = 0) -> Trajectory:
    """One episode of `H(w, d)` in a 1-world env on the run's device, until it terminates, reaches
    the time limit or `steps`; `seed` draws the reset noise as `evaluate --trials 1 --seed` does."""
    if steps is not None and steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps}")
    robot = get_robot(run.config.robot)
    policy = run.policy(tradeoff, design)  # refuses a trade-off off the simplex, a design outside [0, 1]
    env = _RecordingEnv(robot, 1, run.device, seed)
    env.set_designs(torch.as_tensor(design, dtype=torch.float32).reshape(1, -1))
    obs = env.reset()
    qpos, qvel, rewards = [env.qpos[0].clone()], [env.qvel[0].clone()], []
    for _ in range(min(steps or robot.episode_length, robot.episode_length)):
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        qpos.append(env.reached[0][0])
        qvel.append(env.reached[1][0])
        rewards.append(reward[0])
        if bool(terminated[0] | truncated[0]):
            break
    env.check_overflow()
    rewards = torch.stack(rewards).cpu().double().numpy()
    design = np.asarray(design, dtype=np.float64)
    return Trajectory(robot.name, design, np.asarray(tradeoff, dtype=np.float64), torch.stack(qpos).cpu().numpy(),
                      torch.stack(qvel).cpu().numpy(), rewards, rewards.sum(0), env.sim.control_dt,
                      design_mjcf(robot, design))


def set_entries(path: str | Path) -> list[dict]:
    """The entries of a saved set: a Design Pareto front (`pareto/front.json`, one per `w*`) or
    the generalist and specialists (`generalist/generalist.json`)."""
    try:
        saved = json.loads(read_text(path))
        entries = saved.get("front", saved.get("designs"))
    except OSError as e:
        raise ValueError(f"cannot read the set {str(path)!r} ({e.strerror or e}); {SET_USAGE}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, AttributeError):  # not text, not JSON, not an object
        entries = None
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{path} is not a saved set of designs; {SET_USAGE}")
    return entries


def set_robot(path: str | Path, entries: list[dict]) -> ParametricRobot:
    """The robot the set names (`robot`: a built-in name or a robot file's `path.py:NAME`), else the
    built-in robot whose design columns (`d_<link>`) the entries carry."""
    from envs import ROBOTS

    named = json.loads(read_text(path)).get("robot")
    if named is not None:
        return get_robot(named)
    for name in ROBOTS:
        robot = get_robot(name)
        if all(f"d_{link}" in entries[0] for link in robot.design_names):
            return robot
    raise ValueError(f"{path} holds no design of a known robot ({', '.join(ROBOTS)}); {SET_USAGE}")


def entry_design(entry: dict, robot: ParametricRobot) -> np.ndarray:
    design = np.array([entry[f"d_{name}"] for name in robot.design_names], dtype=np.float64)
    if not np.all((design >= 0) & (design <= 1)):  # NaN too
        raise ValueError(f"an entry's design {design.tolist()} lies outside [0, 1]")
    return design


def set_entry(path: str | Path, index: int, robot: ParametricRobot) -> tuple[np.ndarray, np.ndarray | None]:
    """Design and conditioning trade-off `w~` of entry `index` of a saved set (`set_entries`);
    generalist entries carry no trade-off: `None`."""
    entries = set_entries(path)
    if not 0 <= index < len(entries):
        raise ValueError(f"--index {index} is out of range: {path} holds {len(entries)} entries, "
                         f"choose 0..{len(entries) - 1}")
    with reading(path, SET_USAGE):
        named = set_robot(path, entries)
    if named is not robot:
        raise ValueError(f"{path} is not a set of {robot.name} designs; {SET_USAGE} of this run")
    with reading(path, SET_USAGE):
        entry = entries[index]
        tradeoff = [entry.get(f"w_tilde_{name}") for name in robot.objective_names]
        if None in tradeoff:
            return entry_design(entry, robot), None
        check_tradeoffs(torch.tensor([tradeoff], dtype=torch.float64), robot.n_obj)
        return entry_design(entry, robot), np.array(tradeoff, dtype=np.float64)


def gallery_entries(path: str | Path, limit: int) -> tuple[ParametricRobot, list[tuple[np.ndarray, str]]]:
    """Up to `limit` distinct designs of a saved set with a label each: the generalist file's
    labels, or a front's `w*` (of the first entry with that design), evenly spaced along the front."""
    entries = set_entries(path)
    distinct: dict[tuple, str] = {}
    with reading(path, SET_USAGE):
        robot = set_robot(path, entries)
        for entry in entries:
            key = tuple(entry_design(entry, robot))
            if key not in distinct:
                distinct[key] = entry.get("label") or "w* = (" + ", ".join(
                    f"{entry[f'w_star_{name}']:.2f}" for name in robot.objective_names) + ")"
    chosen = list(distinct.items())
    if len(chosen) > limit:
        chosen = [chosen[i] for i in np.linspace(0, len(chosen) - 1, limit).round().astype(int)]
    return robot, [(np.array(design), label) for design, label in chosen]


@functools.cache
def use_gl_backend() -> str:
    """Make `mujoco.Renderer` render offscreen: MUJOCO_GL if set, else EGL, else OSMesa; returns it.

    MuJoCo reads MUJOCO_GL when `mujoco` is first imported (the robots import it long before
    anything renders), so its GL context module is reloaded to read the choice. A backend that
    fails may leave PyOpenGL bound to its platform for the rest of the process, so each one
    is first tried in a child process.
    """
    from mujoco.rendering.classic import gl_context  # what mujoco.Renderer creates its context from

    errors = {}
    for backend in [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else GL_BACKENDS:
        probe = subprocess.run([sys.executable, "-c", GL_PROBE], env=os.environ | {"MUJOCO_GL": backend},
                               capture_output=True, text=True)
        if probe.returncode == 0:
            os.environ["MUJOCO_GL"] = backend
            importlib.reload(gl_context)
            return backend
        errors[backend] = (probe.stderr.strip().splitlines() or ["no message"])[-1]
    tried = "; ".join(f"MUJOCO_GL={b}: {e}" for b, e in errors.items())
    raise RenderSetupError(f"no offscreen OpenGL backend works here ({tried}); install Debian's {GL_PACKAGES}, "
                           f"or set MUJOCO_GL to a backend that works")


def scene_model(mjcf: str, width: int, height: int) -> mujoco.MjModel:
    """The design's model dressed for video (it is never simulated): a wide checker floor to show
    speed, a sky, a sun that lights the robot wherever it runs (the robots' own light is a spot
    at the start), an offscreen buffer of the frame's size."""
    spec = mujoco.MjSpec.from_string(mjcf)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3], mark=mujoco.mjtMark.mjMARK_EDGE,
                     markrgb=[0.8, 0.8, 0.8], width=300, height=300)
    grid = spec.add_material(name="grid", texrepeat=[1, 1], texuniform=True)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    floor = spec.geom("floor")
    floor.material = "grid"
    # A plane collides everywhere and its size is only what is drawn: the robots' 1.6 m wide strip,
    # which starts 2 m behind the start, would show its edges.
    floor.size = [2 * floor.size[0], 20.0, floor.size[2]]
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.4, 0.6, 0.8], rgb2=[0, 0, 0], width=800, height=800)
    spec.light("light").type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL  # straight down: each link's shadow below it
    spec.visual.quality.shadowsize = 1024  # a quarter of MuJoCo's default: Mesa's software renderer takes half the time
    return spec.compile()


def robot_size(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Largest side of the box around the robot's geoms (every geom but the floor) at `qpos`."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    robot = model.geom_bodyid > 0
    low = (data.geom_xpos[robot] - model.geom_rbound[robot, None]).min(0)
    high = (data.geom_xpos[robot] + model.geom_rbound[robot, None]).max(0)
    return float(np.max(high - low))


def tracking_camera(model: mujoco.MjModel, size: float) -> mujoco.MjvCamera:
    """A free camera beside the robot, slightly above, that follows its torso from twice its size."""
    camera = mujoco.MjvCamera()
    camera.type, camera.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, model.body("torso").id
    camera.distance, camera.azimuth, camera.elevation = 2.0 * size, 90.0, -10.0
    return camera


def render_trajectory(traj: Trajectory, width: int = 640, height: int = 480, camera: str | None = None,
                      fps: float = 30.0) -> np.ndarray:
    """Frames `[F, height, width, 3]` (uint8) of `traj` in real time at `fps`: each frame shows the
    state nearest its time. `camera`: one of the model's by name (the robots have `side`, 3 m
    beside the torso); default `tracking_camera`, sized to the robot's start pose."""
    check_video_options(width, height, fps)
    use_gl_backend()
    model = scene_model(traj.mjcf, width, height)
    if camera is not None and camera not in {model.camera(i).name for i in range(model.ncam)}:
        raise ValueError(f"the {traj.robot} model has no camera {camera!r}; use side, or none for the tracking camera")
    size = robot_size(model, traj.qpos[0])
    view = camera or tracking_camera(model, size)
    duration = (len(traj.qpos) - 1) * traj.dt
    states = np.rint(np.arange(int(duration * fps + 1e-6) + 1) / fps / traj.dt).astype(int)
    frames = np.empty((len(states), height, width, 3), dtype=np.uint8)
    data = mujoco.MjData(model)
    with _renderer(model, size, height, width) as renderer:
        for i, state in enumerate(states):
            data.qpos[:], data.qvel[:] = traj.qpos[state], traj.qvel[state]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=view)
            frames[i] = renderer.render()
    return frames


def design_stills(mjcfs: list[str], width: int = 320, height: int = 240) -> list[np.ndarray]:
    """Each design at its start pose, `[height, width, 3]` uint8, all seen from the same distance
    (twice the largest design's size), so that the pictures compare the designs' sizes."""
    check_video_options(width, height, 1.0)
    use_gl_backend()
    models = [scene_model(mjcf, width, height) for mjcf in mjcfs]
    starts = [m.key("start").qpos for m in models]
    size = max(robot_size(m, q) for m, q in zip(models, starts))
    images = []
    for model, qpos in zip(models, starts):
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        with _renderer(model, size, height, width) as renderer:
            renderer.update_scene(data, camera=tracking_camera(model, size))
            images.append(renderer.render())
    return images


def _renderer(model: mujoco.MjModel, size: float, height: int, width: int) -> mujoco.Renderer:
    # The near clipping plane is 1% of the model's extent, which the long floor makes 100-270 m: it would cut the robot.
    model.stat.extent = size
    return mujoco.Renderer(model, height, width)


def check_video_options(width: int, height: int, fps: float, path: str | Path | None = None) -> None:
    """Refuse a frame size, frame rate or video file that cannot be written, before any work."""
    if not (1 <= width <= MAX_FRAME_SIZE and 1 <= height <= MAX_FRAME_SIZE):
        raise ValueError(f"--width and --height must be 1 to {MAX_FRAME_SIZE} pixels; got {width}x{height}")
    if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
        raise ValueError(f"--fps must be {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g} frames per second; got {fps}")
    if path is None:
        return
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"cannot write a video to {path}: name it .mp4 or .gif")
    if suffix == ".mp4":
        if width % 2 or height % 2:
            raise ValueError(f"an .mp4 (H.264, yuv420p) needs an even frame size; got {width}x{height}")
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RenderSetupError('writing .mp4 needs imageio-ffmpeg: pip install -e ".[render]" '
                                   "(or write a .gif)") from None


def write_video(frames: np.ndarray, path: str | Path, fps: float = 30.0) -> None:
    """Write `frames [F, H, W, 3]` (uint8) as .mp4 (H.264 through imageio-ffmpeg's own ffmpeg) or
    .gif (Pillow), by the file's suffix."""
    check_video_options(frames.shape[2], frames.shape[1], fps, path)
    if Path(path).suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(frame) for frame in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=1000.0 / fps, loop=0)
        return
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(str(path), (frames.shape[2], frames.shape[1]), fps=fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=1)
    writer.send(None)  # starts ffmpeg
    for frame in frames:
        writer.send(np.ascontiguousarray(frame))
    writer.close()
