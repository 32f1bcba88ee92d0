"""A newcomer's first run: Warp starts quietly on a machine without a GPU, and a command names the
device it chose."""

import os
import subprocess
import sys

import pytest
import torch
import warp as wp

from mocha_torch.sim import warp_runtime
from tiny_run import D6, W3

NO_DRIVER = warp_runtime.NO_DRIVER_WARNING + b" GPU execution will not be available.\n"
OTHER = b"Warp CUDA error: Failed to get function cuGetProcAddress\n"


@pytest.mark.parametrize("gpu", [False, True], ids=["no-gpu", "gpu"])
def test_warp_drops_only_the_no_driver_warning_and_only_without_a_gpu(monkeypatch, capfd, gpu):
    monkeypatch.setattr(wp.config, "log_level", wp.config.log_level)  # restored after
    monkeypatch.setattr(warp_runtime.torch.cuda, "is_available", lambda: gpu)
    monkeypatch.setattr(warp_runtime.wp, "init", lambda: os.write(2, NO_DRIVER + OTHER))  # as Warp's native start-up
    warp_runtime.init_warp()
    assert capfd.readouterr().err == (NO_DRIVER + OTHER if gpu else OTHER).decode()


def test_evaluate_names_its_device_and_warp_says_nothing(tiny_run_dir):
    done = subprocess.run([sys.executable, "-m", "mocha_torch", "evaluate", str(tiny_run_dir), "--design", D6,
                           "--tradeoff", W3, "--trials", "1", "--steps", "2"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "NVIDIA CUDA driver" not in done.stderr and "Warp" not in done.stderr
    no_gpu = "" if torch.cuda.is_available() else " (torch sees no GPU)"
    assert done.stdout.splitlines()[0] == f"device cpu{no_gpu}"  # the run's device
