"""Stop requests: Ctrl-C (SIGINT), SIGTERM and SIGUSR2 ask the run to stop at a safe point.

Who sends what: a person at a terminal sends SIGINT; SLURM sends SIGTERM when a job is
cancelled (``scancel``), requeued (``scontrol requeue``) or preempted; submitit's batch script
asks SLURM for ``--signal=USR2@<signal_delay_s>``, SIGUSR2 that many seconds before the time limit.

Python's default SIGINT handler raises ``KeyboardInterrupt`` wherever the main thread happens to
be, and TorchRL's loss can catch it and fail with an unrelated error; submitit's own SIGUSR2
handler requeues the job and exits the same way, from wherever the run is. Inside a
``StopRequest`` the first of these signals only sets a flag that the training loop checks once
per iteration; the loop then writes a checkpoint the resumed run continues from bit-identically
(mid-episode too: ``ResetSnapshot``) and stops. The same stop is honoured once, however many
signals arrive (SLURM and srun may both deliver it, and a signal that arrives while an update
runs must not break it): later ones are ignored, except a second Ctrl-C, which stops at once.
After the stop checkpoint, :func:`pass_on` gives SIGUSR2 to the handler that was there before
the run (submitit's, which returns the resubmission and requeues the job).
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2)


class Interrupted(Exception):
    """Training stopped on a signal; a checkpoint was written if ``iteration`` is not None."""

    def __init__(self, signum: int, iteration: int | None):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum, self.iteration = signum, iteration

    @property
    def exit_status(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 SIGINT, 143 SIGTERM, 140 SIGUSR2


class StopRequest:
    """Context manager: while inside, SIGINT/SIGTERM/SIGUSR2 set ``signum`` instead of acting.

    Nested inside another ``StopRequest`` (a SLURM job guards its whole run, the loop its own
    part), it starts with the outer one's request and passes its own on, so a signal is never
    lost between the two.
    """

    def __init__(self):
        self.signum: int | None = None
        self.ignored = 0  # signals after the first: SLURM and srun may both send the same stop
        self._previous: dict = {}
        self._outer: StopRequest | None = None

    def _handle(self, signum, frame) -> None:
        if self._outer is not None:
            self._outer._note(signum)
        if self._note(signum) and signum == signal.SIGINT:  # Ctrl-C twice: stop now, no checkpoint
            raise SystemExit(128 + signum)

    def _note(self, signum) -> bool:
        """Record ``signum``; whether a stop was asked for already (then it is ignored, unless it is a
        second SIGINT after a first)."""
        if self.signum is None:
            self.signum = signum
            return False
        self.ignored += 1
        return self.signum == signal.SIGINT

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
            outer = getattr(self._previous[signal.SIGINT], "__self__", None)
            if isinstance(outer, StopRequest):
                self._outer, self.signum = outer, outer.signum
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous, self._outer = {}, None


def pass_on(signum: int) -> None:
    """Give ``signum`` to the Python handler installed for it now, if that is submitit's.

    In a submitit job, that is ``SignalHandler.checkpoint_and_try_requeue`` for SIGUSR2: it calls
    the launcher's ``checkpoint()`` (a ``DelayedSubmission`` of the same run, which resumes from
    the checkpoint just written), requeues the job with ``scontrol requeue`` and exits; after
    ``max_num_timeout`` time limits it raises ``UncompletedJobError`` instead, and the sweep
    fails naming the run. Called once the run's own ``StopRequest`` is left, so it never runs
    inside the training loop. Elsewhere it does nothing.
    """
    handler = signal.getsignal(signum)
    owner = getattr(handler, "__self__", None)
    if callable(handler) and type(owner).__module__.startswith("submitit."):
        handler(signum, None)


def start_resource_tracker_without(signum: int) -> None:
    """Start multiprocessing's resource tracker now, with ``signum`` blocked in it for good.

    SLURM signals every process of a job step, and the tracker (a child process that tqdm's and
    torch's semaphores register with) ignores SIGINT and SIGTERM but dies of SIGUSR2; the run's
    next semaphore then starts a new one, which prints ``KeyError`` tracebacks into the job's log.
    A blocked signal stays blocked across the tracker's exec, so it never sees the signal.
    """
    from multiprocessing import resource_tracker

    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signum})
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
