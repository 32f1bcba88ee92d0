"""One training process per run directory: an advisory `flock` on the directory itself.

Two processes training one run directory would interleave their `history.jsonl` rows and
overwrite each other's checkpoints. The lock adds no file to the run, and the kernel frees it
when its process ends, by SIGKILL too, so a killed run resumes at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path


class RunDirBusy(ValueError):
    """Another process is training in this run directory."""


@contextlib.contextmanager
def training_lock(run_dir: Path):
    """Hold the run directory `run_dir` (made if missing) for this process while inside; a
    `RunDirBusy` if another process holds it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(run_dir, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunDirBusy(f"another process is training in {run_dir}; let it finish or stop it (Ctrl-C "
                             f"checkpoints it) before resuming, or train into another --run-dir") from None
        yield
    finally:
        os.close(fd)  # frees the lock
