"""Frames of a recorded rollout and still pictures of designs: the design's model dressed for
video, a camera that follows the robot, `mujoco.Renderer`."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from mocha_torch.render.gl import use_gl_backend
from mocha_torch.render.trajectory import Trajectory
from mocha_torch.render.video import check_video_options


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


def check_camera(mjcf: str, robot: str, camera: str | None) -> None:
    """Refuse a `camera` that the design's model does not have (None: the tracking camera)."""
    if camera is None:
        return
    model = mujoco.MjModel.from_xml_string(mjcf)
    if camera not in {model.camera(i).name for i in range(model.ncam)}:
        raise ValueError(f"the {robot} model has no camera {camera!r}; use side, or none for the tracking camera")


class StateRenderer:
    """Pictures `[height, width, 3]` (uint8) of one design's states, one `draw(qpos, qvel)` at a time.

    `camera`: one of the model's by name (the robots have `side`, 3 m beside the torso); default
    `tracking_camera`, sized to the robot at `start_qpos` (default: its `start` keyframe)."""

    def __init__(self, mjcf: str, robot: str, width: int, height: int, camera: str | None = None,
                 start_qpos: np.ndarray | None = None):
        check_camera(mjcf, robot, camera)
        use_gl_backend()
        self.model = scene_model(mjcf, width, height)
        size = robot_size(self.model, self.model.key("start").qpos if start_qpos is None else start_qpos)
        self.view = camera or tracking_camera(self.model, size)
        self.data = mujoco.MjData(self.model)
        self.renderer = _renderer(self.model, size, height, width)

    def draw(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.view)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> StateRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def render_trajectory(traj: Trajectory, width: int = 640, height: int = 480, camera: str | None = None,
                      fps: float = 30.0) -> np.ndarray:
    """Frames `[F, height, width, 3]` (uint8) of `traj` in real time at `fps`: each frame shows the
    state nearest its time, from `camera` (`StateRenderer`'s; the tracking one sized to the start)."""
    check_video_options(width, height, fps)
    duration = (len(traj.qpos) - 1) * traj.dt
    states = np.rint(np.arange(int(duration * fps + 1e-6) + 1) / fps / traj.dt).astype(int)
    frames = np.empty((len(states), height, width, 3), dtype=np.uint8)
    with StateRenderer(traj.mjcf, traj.robot, width, height, camera, traj.qpos[0]) as scene:
        for i, state in enumerate(states):
            frames[i] = scene.draw(traj.qpos[state], traj.qvel[state])
    return frames


def design_stills(mjcfs: list[str], width: int = 320, height: int = 240) -> Iterator[np.ndarray]:
    """Each design at its start pose, `[height, width, 3]` uint8, all seen from the same distance
    (twice the largest design's size), so that the pictures compare the designs' sizes. Yielded
    one at a time, for a caller to report progress: nothing is checked or drawn before the first."""
    check_video_options(width, height, 1.0)
    use_gl_backend()
    models = [scene_model(mjcf, width, height) for mjcf in mjcfs]
    starts = [m.key("start").qpos for m in models]
    size = max(robot_size(m, q) for m, q in zip(models, starts))
    for model, qpos in zip(models, starts):
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        with _renderer(model, size, height, width) as renderer:
            renderer.update_scene(data, camera=tracking_camera(model, size))
            yield renderer.render()


def _renderer(model: mujoco.MjModel, size: float, height: int, width: int) -> mujoco.Renderer:
    # The near clipping plane is 1% of the model's extent, which the long floor makes 100-270 m: it would cut the robot.
    model.stat.extent = size
    return mujoco.Renderer(model, height, width)
