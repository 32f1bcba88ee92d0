"""Fail loudly, before any test runs, if a dependency of the fixed stack is missing."""

import importlib

import pytest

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


@pytest.fixture
def one_thread():
    """One torch thread for the test, restored after: the tensors of algorithm tests are tiny,
    and extra intra-op threads only add overhead (4x on 2 cores)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
