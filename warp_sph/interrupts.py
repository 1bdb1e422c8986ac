"""SIGINT (Ctrl-C) and SIGTERM (what batch schedulers send before SIGKILL) during a run.

    with InterruptGuard() as guard:      # installs the handlers (main thread only), restores them after
        guard.running()                  # from here a signal stops the run at its next host check
        ... guard.check() at host checks raises Interrupted once a signal came

During set-up (scene, kernels: nothing to save yet) a signal raises Interrupted at once. While the
run steps, the first signal only sets a flag: the batch in flight finishes (at most
run.check_interval steps), the host check that follows raises Interrupted, and the runner writes a
checkpoint of that state, which has just passed the NaN guard, and says how to resume. A second
signal abandons the run at once (the checkpoints already on disk are whole: they are written
atomically). The exit status is 128 + the signal number: 130 for SIGINT, 143 for SIGTERM.
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal. `abandoned`: the step in flight was dropped (second signal, or set-up)."""

    def __init__(self, signum: int, abandoned: bool = False):
        self.signum = int(signum)
        self.abandoned = abandoned
        super().__init__(f"interrupted by {self.signal_name}")

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class InterruptGuard:
    def __init__(self):
        self.signum: int | None = None
        self.phase = "setup"
        self._previous = {}

    def __enter__(self) -> InterruptGuard:
        if threading.current_thread() is threading.main_thread():
            for signum in SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum, frame) -> None:
        if self.phase == "saving":
            return  # the checkpoint on the way out is written first
        if self.phase == "setup" or self.signum is not None:
            self.signum = signum
            raise Interrupted(signum, abandoned=True)
        self.signum = signum

    def running(self) -> None:
        """The run steps: a first signal now waits for the next host check."""
        self.phase = "running"

    def saving(self) -> None:
        """Writing the checkpoint of an interrupted run: further signals wait."""
        self.phase = "saving"

    def check(self, sim=None) -> None:
        """At a host check: raise Interrupted if a signal came."""
        if self.signum is not None and self.phase == "running":
            raise Interrupted(self.signum)
