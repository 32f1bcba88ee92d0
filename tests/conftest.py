"""Fail loudly, before any test runs, if a dependency of the fixed stack is missing."""

import importlib

REQUIRED = ["torch", "warp", "mujoco", "mujoco_warp", "pymoo", "moocore", "botorch", "gpytorch",
            "torch.utils.tensorboard", "matplotlib", "tqdm", "imageio_ffmpeg"]

missing = []
for name in REQUIRED:
    try:
        importlib.import_module(name)
    except ImportError as e:
        missing.append(f"{name} ({e})")
if missing:
    raise ImportError("missing dependencies: " + ", ".join(missing) + '; install them with pip install -e ".[test]"')
