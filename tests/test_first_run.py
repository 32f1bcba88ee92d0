"""A newcomer's first run: Warp starts quietly on a machine without a GPU, a command names the
device it chose, and training says that its first iteration compiles MuJoCo Warp's kernels, its
bar giving no ETA until that iteration has ended."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import warp as wp

from mocha_torch.sim import warp_runtime
from tiny_run import D6, TINY_STEPS, W3, train_tiny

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


def test_warps_kernel_cache_says_whether_it_holds_kernels_for_the_device(tiny_run_dir, tmp_path, monkeypatch):
    folder, cached = warp_runtime.kernel_cache("cpu")  # tiny_run_dir simulated in this process: Warp compiled
    assert folder == Path(wp.config.kernel_cache_dir) and cached
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path))  # as a machine that never ran Warp
    assert warp_runtime.kernel_cache(torch.device("cpu")) == (tmp_path, False)
    monkeypatch.setattr(wp.config, "kernel_cache_dir", None)  # Warp not started: nothing simulates
    assert warp_runtime.kernel_cache("cpu") is None


def bar_frames(stderr: str) -> list[str]:
    """Each state the progress bar showed (tqdm redraws its line after a carriage return)."""
    return [frame.strip() for frame in re.split(r"[\r\n]", stderr) if frame.strip()]


@pytest.mark.parametrize("cold", [True, False], ids=["cold-cache", "warm-cache"])
def test_the_first_iteration_says_what_it_does_and_the_bar_has_no_eta_until_it_ends(tiny_run_dir, tmp_path, capsys,
                                                                                    monkeypatch, cold):
    if cold:  # a machine's first run: Warp's cache (under the home folder) holds no kernel; this process's
        cache = tmp_path / ".cache" / "warp" / "1.19.0"  # are loaded already (tiny_run_dir), none compiles
        cache.mkdir(parents=True)
        monkeypatch.setenv("HOME", str(tmp_path))
        monkeypatch.setattr(wp.config, "kernel_cache_dir", str(cache))
    train_tiny(tmp_path / "run", progress=True, steps=2 * TINY_STEPS)
    out, err = capsys.readouterr()
    note = ("compiling MuJoCo Warp kernels for cheetah (first run on this machine, about a minute; cached in "
            "~/.cache/warp/1.19.0, so later runs skip it)")
    assert (note in out.splitlines()) == cold, out
    frames = bar_frames(err)
    first = [f for f in frames if f.endswith("[no ETA before the first iteration ends]")]
    assert first and frames[:len(first)] == first, frames  # the first iteration's bar, then no more of it
    assert all(f.startswith("compiling kernels:" if cold else "first iteration:") for f in first), first
    later = frames[len(first):]
    assert later and all(re.search(r"\[\d\d:\d\d<(\d\d:\d\d|\?), ", f) for f in later), later  # the full bar
    assert re.search(r"<\d\d:\d\d, [\d.]+k?step/s", later[-1]), later  # an ETA once a later iteration ended
