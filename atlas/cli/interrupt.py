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

A forked child is not the run (a worker of a multiprocessing pool, of a ProcessPoolExecutor,
of dask's local processes, a plug-in's own ``os.fork``): it inherits the run's Python handlers
and, at the C level, its wakeup pipe. Left so, a SIGTERM to a child (``Pool.terminate`` sends
one to each worker not yet gone) raised ``Interrupted`` in the child and wrote 15 into the run's
pipe: the run's watchdog took it for its own SIGTERM and ended a healthy run with 143. So, while
the handlers or a watchdog are installed, every fork (``os.register_at_fork``) blocks these
signals in the forking thread and the child starts with the wakeup fd cleared, the watchdog's
pipe closed, SIGTERM and SIGHUP at their default action and SIGINT at Python's default, and
only then unblocks them (``forget_run_signals``): no window in which a child's signal reaches
the run. The watchdog therefore acts only on signals its own process received. A child started
by exec (``subprocess``) resets caught signals and, the pipe being close-on-exec, never holds it.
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
    "forget_run_signals",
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
    the main thread: nothing, Python allows handlers only there). A process forked meanwhile
    starts without them (``forget_run_signals``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _FORK.handlers += 1
    previous = {s: signal.signal(s, _raise) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _FORK.handlers = max(0, _FORK.handlers - 1)


class _ForkState:
    """What a fork must undo in the child: the handlers installed (a count of the contexts
    open) and the watchdogs entered in this process; the signal masks to restore, per forking
    thread (several threads may fork at once)."""

    def __init__(self) -> None:
        self.handlers = 0
        self.watchdogs: list[Watchdog] = []
        self.masks: dict[int, object] = {}

    def active(self) -> bool:
        return bool(self.handlers or self.watchdogs)


_FORK = _ForkState()
_CAN_MASK = hasattr(signal, "pthread_sigmask")


def _block_before_fork() -> None:
    # blocked in the forking thread, so blocked in the child until it has forgotten the run's
    # handlers and pipe; in the run, a signal meanwhile goes to another thread or stays pending
    if _CAN_MASK and _FORK.active():
        _FORK.masks[threading.get_ident()] = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)


def _unblock_in_parent() -> None:
    mask = _FORK.masks.pop(threading.get_ident(), None)
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _forget_in_child() -> None:
    mask = _FORK.masks.pop(threading.get_ident(), None)
    _FORK.masks.clear()  # other threads' entries: those threads do not exist here
    if _FORK.active():
        forget_run_signals()
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def forget_run_signals() -> None:
    """In a process forked from a run: drop what it inherited of the run's signal handling,
    so that it behaves as a fresh Python process and none of its signals reaches the run.

    The wakeup fd is cleared and every watchdog's pipe closed (its reader thread does not exist
    here); SIGTERM and SIGHUP get their default action (a ``Pool.terminate`` ends the worker
    quietly) and SIGINT Python's ``default_int_handler``, where they were the run's handlers.
    Runs in the child's only thread, which Python makes its main thread after a fork."""
    for dog in _FORK.watchdogs:
        dog._orphan()
    _FORK.watchdogs.clear()
    _FORK.handlers = 0
    with contextlib.suppress(ValueError, OSError):
        signal.set_wakeup_fd(-1)
    for s in SIGNALS:
        if signal.getsignal(s) in (_raise, _ignore):
            default = signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL
            with contextlib.suppress(ValueError, OSError):
                signal.signal(s, default)


os.register_at_fork(
    before=_block_before_fork,
    after_in_parent=_unblock_in_parent,
    after_in_child=_forget_in_child,
)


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
        r, w = os.pipe()  # close-on-exec: a child started by exec never holds it
        os.set_blocking(w, False)
        self._previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._fds = (r, w)
        _FORK.watchdogs.append(self)
        # the name marks it fork-safe (atlas.core.parallel.FORK_SAFE_THREADS): it only waits in read
        threading.Thread(target=self._watch, args=(r,), name="atlas-watchdog", daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        if self.signalled is not None:  # stay armed: the exit itself may hang on a thread
            self.announced = True
            return
        self._done.set()
        if self in _FORK.watchdogs:
            _FORK.watchdogs.remove(self)
        if self._fds is None:
            return
        signal.set_wakeup_fd(self._previous)
        r, w = self._fds
        with contextlib.suppress(OSError):
            os.write(w, b"\0")  # wakes the reader, which then returns
        self._fds = None

    def _orphan(self) -> None:
        """In a forked child: this watchdog is the parent's; close the child's copies of its
        pipe and make the context's exit do nothing here."""
        self._done.set()
        for fd in self._fds or ():
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds = None
        self.signalled = None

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
