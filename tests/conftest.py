"""Fail loudly, before any test runs, if a dependency of the fixed stack is missing."""

import importlib
import os

import pytest

# tyro draws its errors in boxes as wide as the terminal: one row per line of the message, so
# that a test reads a message whole
os.environ["COLUMNS"] = "1000"

REQUIRED = ["torch", "warp", "mujoco", "mujoco_warp", "pymoo", "moocore", "botorch", "gpytorch",
            "torch.utils.tensorboard", "matplotlib", "tqdm", "tyro", "imageio_ffmpeg",
            "onnx", "onnxscript", "onnxruntime", "gymnasium", "mo_gymnasium", "imageio"]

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


@pytest.fixture(scope="module")
def kept_threads():
    """Torch's thread count, restored after the module: a trainer sets its config's cpu_threads."""
    import torch

    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def tiny_run_dir(tmp_path_factory):
    """A real (tiny) cheetah run of one iteration (tiny_run.py), shared: tests that write copy it."""
    from tiny_run import train_tiny

    return train_tiny(tmp_path_factory.mktemp("tiny") / "run")


@pytest.fixture(scope="session")
def tiny_searched_run_dir(tiny_run_dir, tmp_path_factory):
    """A copy of `tiny_run_dir` with a tiny Design Pareto front (pareto/)."""
    import contextlib
    import io
    import shutil

    from mocha_torch.cli import main

    path = tmp_path_factory.mktemp("searched") / "run"
    shutil.copytree(tiny_run_dir, path)
    with contextlib.redirect_stdout(io.StringIO()):
        main(["pareto", str(path), "--pop-size", "3", "--generations", "1", "--eval-points", "3", "--steps", "2"])
    return path


@pytest.fixture(scope="session")
def kept_run_dir(tmp_path_factory):
    """A tiny cheetah run of two iterations, each checkpoint kept (`TINY` of test_search_end_to_end.py),
    shared by the searches', the renderer's and the explorer's tests: each searches a copy."""
    from mocha_torch.runner import Trainer
    from mocha_torch.runner.options import build_config
    from test_search_end_to_end import STEPS_PER_ITERATION, TINY

    path = tmp_path_factory.mktemp("kept") / "run"
    Trainer(build_config({**TINY, "steps": 2 * STEPS_PER_ITERATION}), path).run()
    return path


@pytest.fixture(scope="session")
def constrained_run_dir(kept_run_dir, tmp_path_factory):
    """A copy of `kept_run_dir` searched by `pareto` under test_search_end_to_end.py's `CONSTRAINTS`,
    and what the search printed."""
    import contextlib
    import io
    import shutil

    from mocha_torch.cli import main
    from test_search_end_to_end import CONSTRAINTS, PARETO_TINY, constraint_options

    path, printed = tmp_path_factory.mktemp("constrained") / "run", io.StringIO()
    shutil.copytree(kept_run_dir, path)
    with contextlib.redirect_stdout(printed):
        main(["pareto", str(path), *PARETO_TINY, *constraint_options(CONSTRAINTS)])
    return path, printed.getvalue()
