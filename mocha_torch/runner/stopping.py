"""Ctrl-C and SIGTERM as a request to stop: finish the iteration, write a checkpoint, return.

One `StopRequest` serves a training, one seed or several trained as one batch
(`runner/seeds.py`): a signal stops all of them after the same iteration.
"""

from __future__ import annotations

import signal
import time
from contextlib import contextmanager

SIGNAL_REPEAT_S = 10.0
"""Under several ranks, a signal this soon after the stop began is the same request delivered
twice (SLURM signals every process of a step, and torchrun forwards the signal it got too)."""


class StopRequest:
    """Whether a stop was asked for, and since when (`time.monotonic()`)."""

    def __init__(self, several_ranks: bool = False, announce: bool = True) -> None:
        self.several_ranks, self.announce = several_ranks, announce
        self.requested, self.since = False, 0.0

    def request(self) -> None:
        if not self.requested:
            self.requested, self.since = True, time.monotonic()

    def _handle(self, signum, frame) -> None:
        if self.requested:  # a second signal: stop now
            if self.several_ranks and time.monotonic() - self.since < SIGNAL_REPEAT_S:
                return  # the first one again, through another route
            raise KeyboardInterrupt
        self.request()
        if self.announce:
            print(f"\nreceived {signal.Signals(signum).name}: writing a checkpoint after this iteration "
                  f"(send again to stop at once)", flush=True)

    @contextmanager
    def handling_signals(self):
        """SIGINT / SIGTERM request the stop while inside. Yields a function that installs the
        handlers again: a native library imported mid-run may replace them. Triton, which the first
        compiled update imports on a GPU, installs LLVM's signal handlers, under which a SIGTERM has
        ended processes at once (triton-lang/triton#4129); a GPU run with ``speed.update_compile``
        stopped that way without its checkpoint."""
        def install() -> dict:
            return {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        previous = install()
        try:
            yield install
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
