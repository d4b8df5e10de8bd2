"""How the ``atlas`` process ends when it is asked to: Ctrl-C (SIGINT), SIGTERM, SIGHUP.

The signal raises ``Interrupted`` (a ``KeyboardInterrupt``) in the main thread, which unwinds
in order: the cube write under way finishes (writes are atomic: the previous cube or the new
one), the worker processes are killed (``atlas.core.parallel.Executor.abort``), one line is
printed, and the exit status is 128 + the signal's number (130 for Ctrl-C).

That order needs the main thread to run Python code, which a plug-in criterion may prevent:
it may hang in a C call in the main thread (``--serial``), swallow ``KeyboardInterrupt``, or
hang in a thread of the threaded scheduler, which the interpreter would wait for at exit
forever. So a process that runs ``atlas`` as its program also gets a ``Watchdog``: the C-level
signal handler writes the signal's number to a pipe (``signal.set_wakeup_fd``) whatever the
main thread is doing, a daemon thread reading that pipe gives the orderly path GRACE_S
seconds, and then kills the worker processes, prints the same line and ends the process
(``os._exit``). A second signal ends it at once. Whatever is left unwritten stays as it was
(atomic writes), so "previous outputs intact" holds either way. The deadline also covers the
interpreter's own exit after the orderly path (it waits for every thread: a plug-in hanging in
a scheduler thread would hold it forever); ``exit_deadline`` does the same after a failure.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

from atlas.pipeline.runner import INTERRUPTED

__all__ = [
    "GRACE_S",
    "Interrupted",
    "Watchdog",
    "exit_deadline",
    "exit_status",
    "hard_exit",
    "interrupt_handlers",
    "message",
]

#: seconds the orderly shutdown gets after a signal before the watchdog ends the process
#: (the longest write of the default atlas, profiles.nc, takes ~1 s; the promise is 5 s)
GRACE_S = 3.0
#: the signals that end a run, each as an orderly interrupt
SIGNALS = tuple(
    s
    for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
    if s is not None
)


class Interrupted(KeyboardInterrupt):
    """A signal asked the run to end; ``signum`` says which."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signum)
        self.signum = int(signum)


def message(signum: int = signal.SIGINT) -> str:
    """The one line printed when a signal ends the process."""
    if signum == signal.SIGINT:
        return INTERRUPTED
    name = signal.Signals(signum).name
    return f"atlas: stopped by {name}; previous outputs intact"


def exit_status(signum: int = signal.SIGINT) -> int:
    """128 + the signal's number, as a shell reports a process ended by it."""
    return 128 + int(signum)


def _raise(signum, frame):
    # a second signal must not interrupt the orderly shutdown: a Python handler that does
    # nothing (not SIG_IGN: the watchdog, where there is one, still sees the signal through the
    # wakeup pipe and ends the process at once)
    for s in SIGNALS:
        with contextlib.suppress(ValueError, OSError):
            signal.signal(s, _ignore)
    raise Interrupted(signum)


def _ignore(signum, frame) -> None:
    return None


@contextlib.contextmanager
def interrupt_handlers():
    """SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` in the main thread inside this (outside
    the main thread: nothing, Python allows handlers only there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _kill_children() -> None:
    """SIGKILL this process's multiprocessing children (the worker pools)."""
    import multiprocessing

    for p in multiprocessing.active_children():
        with contextlib.suppress(Exception):
            p.kill()


def _release_semaphores() -> None:
    """Unlink the named semaphores of this process's multiprocessing queues and locks, as
    their finalizers would at a normal exit; skipped by ``os._exit``, the resource tracker would
    find them and print a "leaked semaphore objects" warning after the run's last line."""
    import multiprocessing.synchronize as mps
    import multiprocessing.util as mpu

    for finalizer in list(getattr(mpu, "_finalizer_registry", {}).values()):
        if getattr(finalizer, "_callback", None) is getattr(mps.SemLock, "_cleanup", None):
            with contextlib.suppress(Exception):
                finalizer()


def hard_exit(status: int, line: str | None = None) -> None:
    """End the process now with ``status``: flush what was printed, print ``line``, kill the
    worker processes, skip the interpreter's wait for threads that cannot be stopped."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    if line:
        with contextlib.suppress(Exception):
            os.write(2, (line + "\n").encode())
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    _kill_children()
    with contextlib.suppress(Exception):
        _release_semaphores()
    os._exit(status)


def exit_deadline(status: int, seconds: float = GRACE_S) -> None:
    """End the process with ``status`` in ``seconds`` unless it has ended by then: the
    interpreter's exit waits for every thread, and a thread of the threaded scheduler still
    running a plug-in's evaluate would hold it forever."""
    import time

    def later() -> None:
        time.sleep(seconds)
        hard_exit(status)

    threading.Thread(target=later, name="atlas-exit-deadline", daemon=True).start()


class Watchdog:
    """Ends the process GRACE_S seconds after a signal if it has not ended by then (see the
    module docstring). Use as a context around the program in the main thread. If a signal
    came, the deadline stays armed after the context, through the interpreter's exit, and
    ``announced`` (the orderly path printed its line) keeps the forced exit silent."""

    def __init__(self, grace: float = GRACE_S) -> None:
        self.grace = grace
        self._done = threading.Event()
        self._fds: tuple[int, int] | None = None
        self._previous = -1
        self.signalled: int | None = None
        self.announced = False

    def __enter__(self) -> Watchdog:
        if threading.current_thread() is not threading.main_thread():
            return self
        r, w = os.pipe()
        os.set_blocking(w, False)
        self._previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._fds = (r, w)
        # the name marks it fork-safe (atlas.core.parallel.FORK_SAFE_THREADS): it only waits in read
        threading.Thread(target=self._watch, args=(r,), name="atlas-watchdog", daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        if self.signalled is not None:  # stay armed: the exit itself may hang on a thread
            self.announced = True
            return
        self._done.set()
        if self._fds is None:
            return
        signal.set_wakeup_fd(self._previous)
        r, w = self._fds
        with contextlib.suppress(OSError):
            os.write(w, b"\0")  # wakes the reader, which then returns
        self._fds = None

    def _watch(self, r: int) -> None:
        first = None
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data or self._done.is_set():
                return
            signums = [b for b in data if b in SIGNALS]
            if not signums:
                continue
            if first is not None:  # a second signal: end now
                hard_exit(exit_status(first), None if self.announced else message(first))
            first = self.signalled = signums[0]
            threading.Thread(
                target=self._deadline, args=(first,), name="atlas-deadline", daemon=True
            ).start()

    def _deadline(self, signum: int) -> None:
        if not self._done.wait(self.grace):
            hard_exit(exit_status(signum), None if self.announced else message(signum))
