"""Ctrl-C (SIGINT) and SLURM's preemption signal (SIGTERM) as a request to stop at a safe point.

Python's default SIGINT handler raises ``KeyboardInterrupt`` wherever the main thread happens to
be, and TorchRL's loss can catch it and fail with an unrelated error. Here the first signal only
sets a flag that the training loop checks once per iteration; the loop then stops where it can
write a checkpoint the resumed run continues from bit-identically. A second signal stops at once.
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """Training stopped on a signal; a checkpoint was written if ``iteration`` is not None."""

    def __init__(self, signum: int, iteration: int | None):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum, self.iteration = signum, iteration

    @property
    def exit_status(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


class StopRequest:
    """Context manager: while inside, SIGINT/SIGTERM set ``signum`` instead of killing the process."""

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:  # asked twice: stop now, without a checkpoint
            raise SystemExit(128 + signum)
        self.signum = signum

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
