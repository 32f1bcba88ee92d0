"""The offscreen OpenGL backend that `mujoco.Renderer` draws with: MUJOCO_GL if set, else EGL
(a GPU's driver, or Mesa's software llvmpipe on a CPU), else OSMesa."""

from __future__ import annotations

import functools
import importlib
import os
import subprocess
import sys

from mocha_torch.render import RenderSetupError

GL_BACKENDS = ("egl", "osmesa")
GL_PACKAGES = "EGL (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa (apt-get install libosmesa6)"
# Renders one tiny frame; run in a child process, which reads MUJOCO_GL at `import mujoco`.
GL_PROBE = "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()"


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
