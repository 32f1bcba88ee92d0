"""Videos and pictures of designs, drawn with C MuJoCo's offscreen renderer.

Two steps, because the GPU machine that trains may not hand its checkpoints back:
`trajectory.rollout_trajectory` records a small `Trajectory` (the design's MJCF and its qpos
per control step) where the run is; `frames.render_trajectory` turns it into frames anywhere
with `mujoco.Renderer` on a headless OpenGL backend (`gl.use_gl_backend`: EGL, else OSMesa),
and `video.write_video` writes them. `design_sets` reads the saved sets that `render --from-set`
and `gallery` take; `frames.design_stills` draws a set's designs at one scale.
"""


class RenderSetupError(RuntimeError):
    """Something rendering needs is missing on this machine (an OpenGL library, imageio-ffmpeg)."""
