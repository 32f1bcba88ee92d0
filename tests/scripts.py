"""The scripts of benchmarks/ run as their command lines, in the test's own process: a process of
their own would spend seconds importing torch again."""

from __future__ import annotations

import contextlib
import io
import runpy
import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def run_script(name: str, *args) -> subprocess.CompletedProcess:
    """`python benchmarks/NAME ARGS...`: its exit status, stdout and stderr, as `subprocess.run(...,
    capture_output=True, text=True)` gives them (a `SystemExit` with a message: status 1, the message
    on stderr, as Python prints it)."""
    script = BENCHMARKS / name
    argv = [str(script), *map(str, args)]
    out, err, code = io.StringIO(), io.StringIO(), 0
    saved_argv, saved_path = sys.argv, list(sys.path)
    sys.argv, sys.path[:0] = argv, [str(BENCHMARKS)]  # as Python starts a script: its folder first on the path
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            runpy.run_path(str(script), run_name="__main__")
    except SystemExit as e:
        code = 1 if isinstance(e.code, str) else e.code or 0
        if isinstance(e.code, str):
            err.write(e.code + "\n")
    finally:
        sys.argv, sys.path[:] = saved_argv, saved_path
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())
