"""Warp's runtime, started quietly: no banner, no per-kernel messages, and on a machine where torch
sees no GPU, not the warning that it found no CUDA driver."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import torch
import warp as wp

NO_DRIVER_WARNING = b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver."
"""The start of the line Warp's native start-up writes to file descriptor 2 where it finds no CUDA
driver; warp-lang 1.19 has no setting that turns it off."""
COMPILED = {"cpu": ("*.o",), "cuda": ("*.cubin", "*.ptx")}
"""What warp-lang 1.19 leaves in a module's cache folder once it compiled the module for the CPU
or for a GPU."""


def init_warp() -> None:
    """`wp.init()` at the warning log level. Where torch sees no GPU the CPU is the device, so the
    no-driver warning is dropped; anything else the start-up writes to stderr is passed on. With
    a GPU, a missing driver is a fault, and Warp's warning stays."""
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no banner, no per-kernel load messages
    if torch.cuda.is_available():
        wp.init()
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        passed_on = b"".join(line for line in captured if not line.startswith(NO_DRIVER_WARNING))
    if passed_on:
        os.write(2, passed_on)


def kernel_cache(device) -> tuple[Path, bool] | None:
    """Warp's kernel cache folder and whether it holds kernels compiled for `device`'s kind (cpu,
    cuda) already; None where Warp was not started (nothing of this process simulates). Where it
    holds none, the first steps compile MuJoCo Warp's kernels (about a minute on a CPU)."""
    if wp.config.kernel_cache_dir is None:
        return None
    folder = Path(wp.config.kernel_cache_dir)
    patterns = COMPILED.get(torch.device(device).type, ())
    return folder, any(next(folder.glob(f"wp_*/{pattern}"), None) is not None for pattern in patterns)
