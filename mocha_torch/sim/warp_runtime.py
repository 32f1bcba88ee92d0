"""Warp's runtime, started quietly: no banner, no per-kernel messages, and on a machine where torch
sees no GPU, not the warning that it found no CUDA driver."""

from __future__ import annotations

import os
import sys
import tempfile

import torch
import warp as wp

NO_DRIVER_WARNING = b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver."
"""The start of the line Warp's native start-up writes to file descriptor 2 where it finds no CUDA
driver; warp-lang 1.19 has no setting that turns it off."""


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
