"""Run a stage's work in chunks of speeds with dask: serial, local threads, or a cluster.

The split into chunks is fixed by the configuration (``numerics.chunk_v``), never by the number
of workers, and every chunk runs the same pure function on the same inputs; so serial, threaded
and distributed runs produce bit-identical results (tested).

Scheduler choice (``executor``):
- default: dask's threaded scheduler in this process (NumPy/SciPy release the GIL in the heavy
  loops); ``threads`` sets the pool size;
- ``serial=True``: dask's synchronous scheduler (debugging, reference runs);
- ``processes=N``: dask's local multiprocessing scheduler (no cluster), its N workers forked
  (``pool_context``) once per run and reused by every stage. The stages spend much
  of their time in small NumPy calls that hold the GIL, so this is the fastest on one machine:
  the profiles stage of the default grid takes 22 s with 2 processes against 37 s with 2
  threads here; ``make atlas`` uses it;
- ``workers=N``: a ``distributed.LocalCluster`` of N single-threaded worker processes, started
  and closed here;
- ``scheduler=ADDRESS`` (or the environment variable ``DASK_SCHEDULER_ADDRESS``): an existing
  dask.distributed cluster; its workers must have this package installed.

A tqdm bar per stage counts speeds done and their rate; it is silent when stderr is not a
terminal or when ``CI`` is set.

Determinism without the caller's environment: every process that runs chunks (this one, the
multiprocessing workers, the cluster's workers) pins its BLAS and OpenMP pools to one thread
with threadpoolctl (``pin_blas_threads``), so a plain ``atlas run`` gives the same bytes
whatever OMP_NUM_THREADS says. Worker processes of the local schedulers ignore SIGINT: a
Ctrl-C reaches the main process only, which ends them.

Worker processes end with their run, however it ends (``worker_init``): each asks the kernel
for SIGKILL when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``; elsewhere a thread polls
the parent's pid), so a crash, SIGKILL, SIGTERM or Ctrl-C of ``atlas run`` leaves no worker
behind. An interrupted or failed map kills the workers at once (``Executor.abort``) instead of
waiting for the chunks under way: they are pure, nothing of theirs is kept. The rows shipped to
the workers live in anonymous memory (``memfd_create``: nothing in /dev/shm, freed by the
kernel when the last process holding it dies); where that is unavailable (or
``ATLAS_SHARED_ROWS=files``), in ``/dev/shm/atlas-run-<pid>-<token>/``, removed when the map
ends and, after a killed run, by the next run's start (``sweep_stale_run_dirs``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import dask
import numpy as np
from dask.callbacks import Callback
from tqdm.auto import tqdm

__all__ = [
    "Executor",
    "chunk_slices",
    "concat_chunks",
    "executor",
    "ignore_sigint",
    "map_speeds",
    "pin_blas_threads",
    "progress_enabled",
    "retain_freed_memory",
]

_PINNED: set[int] = set()  # pids whose thread pools are pinned (forked children re-pin)


def pin_blas_threads() -> None:
    """Limit the BLAS and OpenMP thread pools of this process to one thread (idempotent).

    The chunks are small: one thread loses nothing, and a reduction order that depends on the
    number of BLAS threads would make the bytes of a cube depend on the shell. SciPy's own
    BLAS is loaded first so that it is pinned too.
    """
    if os.getpid() in _PINNED:
        return
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS so that threadpoolctl sees it
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)  # not used as a context: the limit stays for the process
    _PINNED.add(os.getpid())


#: glibc's mallopt parameters (malloc.h) and the values a worker sets: arrays below 32 MB (glibc's
#: largest mmap threshold on 64-bit) from the heap, and up to 128 MB of freed heap kept
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
WORKER_MMAP_THRESHOLD = 32 << 20
WORKER_TRIM_THRESHOLD = 128 << 20


def retain_freed_memory() -> bool:
    """Keep this process's freed heap memory for its next arrays (glibc; a worker process of
    ours only: it changes the whole process's allocator for good). Returns whether it was set.

    By default glibc serves an array above a threshold that adapts to the sizes freed so far
    (128 kB at start) with a fresh mmap, and gives freed memory at the heap's top back to the
    kernel; the next array then page-faults on every 4 kB it writes (~1.5 us each on the
    measuring machine). A solve's temporaries are 128 kB to 16 MB: in the benchmark's order of
    speeds (0.3, 0.6, 0.9, 0.1, 0.005; median of 7 fresh speeds each, two processes per
    side), one profile at v = 0.1 took 8.9-9.1 ms (600-1200 faults a solve) and 5.8-6.5 ms
    kept, at v = 0.3 4.8-5.1 ms (270-300 faults) and 3.8-4.0 ms, v = 0.9 4.3-4.4 and 3.3-3.5,
    v = 0.005 86-88 and 83-85 (its first solve 180-270 and 150-160); the same doubles. Left
    alone where MALLOC_MMAP_THRESHOLD_ or MALLOC_TRIM_THRESHOLD_ is set."""
    if not sys.platform.startswith("linux"):
        return False
    if os.environ.get("MALLOC_MMAP_THRESHOLD_") or os.environ.get("MALLOC_TRIM_THRESHOLD_"):
        return False
    import ctypes  # lazy: only worker processes on Linux need it

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, WORKER_MMAP_THRESHOLD) == 1
    return mallopt(_M_TRIM_THRESHOLD, WORKER_TRIM_THRESHOLD) == 1 and ok


def ignore_sigint() -> None:
    """Initializer of worker processes: Ctrl-C is the main process's to handle."""
    worker_signals()
    pin_blas_threads()
    retain_freed_memory()


def worker_init(parent_pid: int) -> None:
    """Initializer of every local worker process: SIGINT ignored (the main process handles
    Ctrl-C and ends the workers), SIGTERM and SIGHUP at their default action, no wakeup fd,
    killed when ``parent_pid`` (the run) dies, BLAS pinned, freed memory kept
    (``retain_freed_memory``)."""
    worker_signals()
    die_with_parent(parent_pid)
    pin_blas_threads()
    retain_freed_memory()


def worker_signals() -> None:
    """A worker's signal handling, whatever it inherited from the run: SIGINT ignored; SIGTERM
    and SIGHUP end it by their default action (``Pool.terminate`` sends SIGTERM to a worker
    not yet gone: no Python handler of the run's raising in it); the wakeup fd cleared, so that
    no signal of the worker is written into the run's pipe (``atlas.cli.interrupt``: its
    watchdog would take it for the run's own). A fork from an atlas process has done this
    already (``atlas.cli.interrupt.forget_run_signals``); this covers every start method."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    with contextlib.suppress(ValueError, OSError):  # ValueError: not the main thread
        signal.set_wakeup_fd(-1)


#: prctl option: the signal the kernel sends this process when its parent thread dies
_PR_SET_PDEATHSIG = 1
#: how often the fallback watcher (no prctl) looks at the parent's pid (seconds)
PARENT_POLL_S = 0.5


def die_with_parent(parent_pid: int) -> None:
    """End this process when the process ``parent_pid`` (its parent) dies, however it dies.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, the kernel kills this process the moment its
    parent exits (crash and SIGKILL included: no Python code of the parent needs to run). The
    parent may have died before the call: then the parent pid has changed and this process
    exits now. Elsewhere: a daemon thread compares ``os.getppid()`` with ``parent_pid`` every
    PARENT_POLL_S seconds and exits the process when they differ (reparented: the parent died).
    """
    if not _set_parent_death_signal():
        threading.Thread(
            target=_watch_parent, args=(parent_pid,), name="atlas-parent-watch", daemon=True
        ).start()
    if os.getppid() != parent_pid:
        os._exit(1)


def _set_parent_death_signal() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    import time

    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


#: environment variable naming the run's pid to the LocalCluster's worker processes
RUN_PID_ENV = "ATLAS_RUN_PID"


def dask_setup(worker) -> None:
    """dask.distributed preload hook (``LocalCluster(preload=["atlas.core.parallel"])``): a
    worker of a cluster this run started dies with the run (``die_with_parent``)."""
    pid = os.environ.get(RUN_PID_ENV)
    if pid and pid.isdigit():
        die_with_parent(int(pid))
    pin_blas_threads()
    retain_freed_memory()


def kill_workers(pool) -> None:
    """SIGKILL the worker processes of a ``ProcessPoolExecutor`` or ``multiprocessing.Pool``
    now and reap them (chunks are pure: nothing they were computing is kept). Python 3.11 has
    no public call for this; both pools keep their processes in ``_processes`` / ``_pool``."""
    procs = getattr(pool, "_processes", None) or {}
    procs = list(procs.values()) if isinstance(procs, dict) else list(procs)
    procs += list(getattr(pool, "_pool", None) or [])
    for p in procs:
        with contextlib.suppress(Exception):
            p.kill()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=2.0)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Start worker processes inside this: they never see a Ctrl-C, and this process does not
    lose one.

    SIGINT is blocked in this thread meanwhile: a process started here inherits the blocked
    signal mask, also across the exec of a spawned worker, from its first instruction on (an
    initializer would run only after the imports, too late for a Ctrl-C during start-up), and
    so do the threads started here (the pool's manager, the cluster's event loop). A Ctrl-C
    meanwhile (delivered to another thread, or pending here until the block ends) is recorded
    and handed to this process's own handler when the workers are up; it used to be ignored
    here, and a run whose cluster took 10 s to start went on to the end. The main process
    handles Ctrl-C and ends the workers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    masked = hasattr(signal, "pthread_sigmask")
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if masked else None
    try:
        yield
    finally:
        if masked:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # one pending here is recorded
        signal.signal(signal.SIGINT, previous)
        if pending:
            _deliver(previous)


def _deliver(handler) -> None:
    """Run the SIGINT handler ``handler`` for a Ctrl-C that arrived while it was deferred."""
    if callable(handler):
        handler(signal.SIGINT, None)
    elif handler != signal.SIG_IGN:
        raise KeyboardInterrupt


def _noop() -> None:
    return None


def start_process_pool(n: int, ex: Executor | None = None):
    """dask's multiprocessing pool, built as dask builds it, with its n workers started now
    (SIGINT ignored, BLAS pinned) and reused by every stage of the run; put on ``ex`` (with its
    closer) as soon as it exists."""
    from concurrent.futures import ProcessPoolExecutor
    from functools import partial

    from dask.multiprocessing import get_context, initialize_worker_process

    if os.environ.get("PYTHONHASHSEED") in (None, "0"):  # as dask does: consistent hashing
        os.environ["PYTHONHASHSEED"] = "6640"
    init = partial(initialize_worker_process, user_initializer=partial(worker_init, os.getpid()))
    context = pool_context(get_context)
    if context.get_start_method() == "fork":
        preload_for_workers()
    with sigint_ignored():
        pool = ProcessPoolExecutor(n, mp_context=context, initializer=init)
        if ex is not None:
            ex.pool = pool
            ex._closers.append(lambda: pool.shutdown(wait=True, cancel_futures=True))
        # each submit spawns a worker while none is idle yet: n submits start all n now
        warm = [pool.submit(_noop) for _ in range(n)]
    for f in warm:
        f.result()
    return pool


def preload_for_workers() -> None:
    """Do once, in the process about to fork the pool, what each worker would otherwise do on
    its own at its first chunk: numba's lowering registries, which the first load of a cached
    kernel imports (``target_context.refresh()``: ~0.4 CPU s of imports per process), and
    SciPy's interpolation package (the links' splines, ~0.1 s). A forked worker inherits both;
    per ``atlas run --processes 2`` of the tiny rebuild atlas this took 0.88 CPU s down to
    0.40. Nothing here computes, so the bytes of the cubes cannot depend on it."""
    from numba.core.registry import cpu_target

    refresh = getattr(cpu_target.target_context, "refresh", None)
    if refresh is not None:  # an optimisation only: a numba without it loads lazily, as before
        refresh()
    import scipy.interpolate  # noqa: F401  (the import is the point)


def pool_context(dask_context):
    """Start method of the worker pool: ``fork`` where the platform has it (the workers
    inherit the imported package: a spawned worker re-imports NumPy, SciPy, xarray and atlas,
    ~1.5 s of CPU each per stage process), else dask's (spawn). ``ATLAS_POOL_START=spawn``
    (or forkserver) chooses explicitly. The pool is started before any cube is opened, from a
    process whose BLAS pools are pinned and that runs no other threads, so fork is safe; the
    chunks are pure functions of their arguments, so the bytes of the cubes do not depend on
    the start method (tested)."""
    import multiprocessing as mp

    method = os.environ.get("ATLAS_POOL_START", "").strip()
    if method:
        if method not in mp.get_all_start_methods():
            raise ValueError(
                f"ATLAS_POOL_START must be one of {mp.get_all_start_methods()}, got {method!r}"
            )
        return mp.get_context(method)
    if "fork" in mp.get_all_start_methods() and not _other_threads():
        return mp.get_context("fork")
    return dask_context()


#: threads that may run while the pool is forked: each only waits in a system call and holds
#: no lock a child could inherit held (``atlas.cli.interrupt.Watchdog``'s pipe reader)
FORK_SAFE_THREADS = frozenset({"atlas-watchdog"})


def _other_threads() -> bool:
    """Threads besides this one that a fork could catch holding a lock."""
    return any(
        t is not threading.current_thread() and t.is_alive() and t.name not in FORK_SAFE_THREADS
        for t in threading.enumerate()
    )


def _pinned_call(func, *args):
    """Run one chunk in a (possibly remote) worker with its thread pools pinned."""
    pin_blas_threads()
    return func(*args)


def chunk_slices(n: int, size: int) -> list[slice]:
    """Consecutive slices of length ``size`` (the last may be shorter) covering ``range(n)``."""
    if size < 1:
        raise ValueError(f"chunk size must be >= 1, got {size}")
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


def progress_enabled() -> bool:
    """Progress bars only on an interactive terminal, never under CI."""
    if os.environ.get("CI"):
        return False
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


@dataclass
class Executor:
    """Where chunks run. Use through ``executor(...)``."""

    mode: str  # "serial" | "threads" | "processes" | "distributed"
    threads: int | None = None
    client: Any = None
    pool: Any = None  # the processes mode's worker pool
    cluster: Any = None  # the LocalCluster this executor started (workers=N)
    description: str = ""
    _closers: list[Callable[[], None]] = field(default_factory=list, repr=False)

    def map(
        self,
        func: Callable[..., Any],
        chunk_args: Sequence[tuple],
        *,
        sizes: Sequence[int],
        desc: str,
    ) -> list[Any]:
        """``[func(*args) for args in chunk_args]``, computed by this executor, in order.

        ``sizes[i]`` is the number of speeds in chunk ``i`` (for the progress bar).
        """
        if len(sizes) != len(chunk_args):
            raise ValueError("sizes and chunk_args must have the same length")
        bar = tqdm(
            total=int(sum(sizes)),
            desc=desc,
            unit="speed",
            disable=not progress_enabled(),
            leave=True,
            dynamic_ncols=True,
        )
        with bar:
            if self.mode == "distributed":
                return self._map_distributed(func, chunk_args, sizes, bar)
            return self._map_local(func, chunk_args, sizes, bar)

    def _map_local(self, func, chunk_args, sizes, bar) -> list[Any]:
        keys = chunk_keys(len(chunk_args))
        tasks = [
            dask.delayed(func, pure=True)(*args, dask_key_name=key)
            for key, args in zip(keys, chunk_args, strict=True)
        ]
        done_sizes = dict(zip(keys, sizes, strict=True))

        def posttask(key, result, dsk, state, worker_id):
            n = done_sizes.get(key if isinstance(key, str) else str(key))
            if n:
                bar.update(n)

        scheduler = {"serial": "synchronous", "processes": "processes"}.get(self.mode, "threads")
        kwargs = (
            {"num_workers": self.threads}
            if self.mode in ("threads", "processes") and self.threads
            else {}
        )
        if self.mode == "processes" and self.pool is not None:
            # chunksize=1: one chunk per dispatch (dask batches 6 by default, and a batch of
            # expensive chunks left one worker idle for 4.6 s at the end of the profiles stage)
            kwargs = {"pool": self.pool, "chunksize": 1}
        with Callback(posttask=posttask):
            return list(dask.compute(*tasks, scheduler=scheduler, **kwargs))

    def _map_distributed(self, func, chunk_args, sizes, bar) -> list[Any]:
        from distributed import as_completed

        # keys unique to this map: every criterion stage runs the same chunk function, and a
        # stage submitted while the scheduler still held the previous stage's keys got that
        # stage's results back (found when the stage order changed: incubation received the
        # structural-temporal chunks)
        token = uuid.uuid4().hex[:12]
        futures = [
            self.client.submit(
                _pinned_call, func, *args, key=f"{desc_key(func)}-{token}-{i}", pure=False
            )
            for i, args in enumerate(chunk_args)
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            bar.update(sizes[index[fut.key]])
        return self.client.gather(futures)

    def close(self) -> None:
        while self._closers:
            self._closers.pop()()

    def abort(self) -> None:
        """End now (Ctrl-C, a failed stage): the local worker processes are killed, not waited
        for (a chunk under way may never return: a plug-in that hangs), then ``close``. A
        LocalCluster's orderly close waits up to 5 s per busy worker for it to finish its task
        (6.4 s measured after a Ctrl-C); killed first, it closes in 0.15 s."""
        if self.pool is not None:
            kill_workers(self.pool)
        if self.cluster is not None:
            _kill_cluster_workers(self.cluster)
        self.close()


def _kill_cluster_workers(cluster) -> None:
    """SIGKILL the worker processes of a LocalCluster this run started. Each nanny is first
    told the worker is closing (``closing_gracefully``: on the worker's exit it closes itself
    instead of starting a new worker, which would then block the cluster's close)."""
    from distributed.core import Status

    for nanny in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            nanny.status = Status.closing_gracefully
        pid = getattr(nanny, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def chunk_keys(n: int) -> list[str]:
    """dask keys of n chunks such that the local schedulers start them in chunk order.

    dask orders independent tasks by their keys, the greatest first (``dask.order``), so
    chunk i is named after n - 1 - i, zero-padded: chunk 0 (the lowest speeds, the most
    expensive profiles: 10 s of the default grid's 45 s) starts first instead of last, and
    the last to run are the cheap ones (the longest-first rule that keeps the workers'
    finishing times together). The order changes no result: every chunk is pure.
    """
    width = len(str(max(n - 1, 0)))
    return [f"chunk-{n - 1 - i:0{width}d}" for i in range(n)]


def desc_key(func: Callable) -> str:
    return f"{getattr(func, '__module__', 'atlas')}.{getattr(func, '__name__', 'task')}"


@contextlib.contextmanager
def executor(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int | None = None,
    serial: bool = False,
    processes: int | None = None,
) -> Iterator[Executor]:
    """Context manager yielding an ``Executor``; closes any cluster or client it opened."""
    address = check_executor_options(
        workers=workers, scheduler=scheduler, threads=threads, serial=serial, processes=processes
    )
    pin_blas_threads()
    sweep_stale_run_dirs()
    ex = Executor("serial")
    try:
        # every pool, cluster and client is on ``ex`` from the moment it exists: an interrupt
        # while the next one starts (a Ctrl-C held back while the workers start arrives when
        # they are up) aborts what was started
        _start(
            ex,
            workers=workers,
            address=address,
            threads=threads,
            serial=serial,
            processes=processes,
        )
        yield ex
    except BaseException:
        ex.abort()
        raise
    ex.close()


def _start(ex: Executor, *, workers, address, threads, serial, processes) -> None:
    """Fill ``ex`` for the chosen scheduler, starting its pool, cluster or client."""
    if processes:
        ex.mode, ex.threads = "processes", processes
        ex.description = f"dask multiprocessing scheduler, {processes} processes"
        start_process_pool(processes, ex)
    elif serial:
        ex.description = "dask synchronous scheduler (serial)"
    elif workers:
        ex.mode = "distributed"
        ex.description = f"dask LocalCluster with {workers} worker process(es)"
        _start_local_cluster(ex, workers)
    elif address:
        from distributed import Client

        ex.mode, ex.description = "distributed", f"dask cluster at {address}"
        try:
            ex.client = Client(address, timeout="10s")
        except OSError as exc:
            raise ValueError(f"cannot connect to dask scheduler at {address!r}: {exc}") from None
        ex._closers.append(ex.client.close)
    else:
        n = threads or os.cpu_count() or 1
        ex.mode, ex.threads = "threads", n
        ex.description = f"dask threaded scheduler, {n} threads"


def _start_local_cluster(ex: Executor, workers: int) -> None:
    from distributed import Client, LocalCluster
    from distributed.utils import silence_logging_cmgr

    # the cluster silences distributed's log handlers only until its own close has begun; the
    # scheduler here logs the closed comms of its client and workers after that (a traceback on
    # stderr after a Ctrl-C, seen once in twenty suite runs): they stay silenced until the
    # client and the cluster are closed (the closers run last in, first out)
    quiet = contextlib.ExitStack()
    quiet.enter_context(silence_logging_cmgr(logging.CRITICAL))
    ex._closers.append(quiet.close)
    # host pinned to loopback (no network exposure); see ecosystem.md for the
    # processes=False + host pitfall avoided here by using worker processes.
    with sigint_ignored(), warnings.catch_warnings():  # nannies start with SIGINT blocked
        # with no dashboard the scheduler still opens its small HTTP server, on 8787 if
        # free, else on a random port with a UserWarning on stderr: the port is unused here
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        os.environ[RUN_PID_ENV] = str(os.getpid())  # the workers' dask_setup reads it
        ex.cluster = LocalCluster(
            n_workers=workers,
            preload=["atlas.core.parallel"],  # dask_setup: die with this process
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # task errors reach the client as exceptions; worker logs at shutdown (a
            # heartbeat to a closed scheduler after Ctrl-C) are noise
            silence_logs=logging.CRITICAL,
        )
        ex._closers.append(ex.cluster.close)
    ex.client = Client(ex.cluster)
    ex._closers.append(ex.client.close)


def check_executor_options(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int | None = None,
    serial: bool = False,
    processes: int | None = None,
) -> str | None:
    """Refuse a bad choice of executor (``executor``'s arguments) in one line, before anything
    starts or is written; return the scheduler address (``scheduler`` or
    ``$DASK_SCHEDULER_ADDRESS``, None for none)."""
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if processes is not None and (not isinstance(processes, int) or processes < 1):
        raise ValueError(f"processes must be an integer >= 1, got {processes!r}")
    chosen = sum(bool(x) for x in (workers, scheduler, serial, processes))
    if chosen > 1:
        raise ValueError(
            "choose at most one of serial, processes=N, workers=N and scheduler=ADDRESS"
        )
    check_threads_alone(
        threads, workers=workers, scheduler=address, serial=serial, processes=processes
    )
    return address


def check_threads_alone(threads, **others) -> None:
    """``threads`` sizes the threaded scheduler only; with any other choice it would be ignored
    silently, so the combination is refused, naming both."""
    if threads is None:
        return
    given = [k for k, val in others.items() if val]
    if given:
        other = given[0]
        hint = {
            "processes": "processes=N already sets the number of processes",
            "workers": "workers=N starts single-threaded worker processes",
            "scheduler": "an existing cluster sets its own threads (DASK_SCHEDULER_ADDRESS counts)",
            "serial": "serial runs one chunk at a time",
        }[other]
        raise ValueError(f"threads cannot be combined with {other}: {hint}")


def concat_chunks(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Join per-chunk result dicts along the first axis (speeds), in chunk order."""
    import numpy as np

    if not parts:
        raise ValueError("no chunks to join")
    return {key: np.concatenate([np.asarray(p[key]) for p in parts], axis=0) for key in parts[0]}


def map_speeds(
    ex: Executor,
    func: Callable[..., dict],
    chunk_v: int,
    sliced: Sequence[Any],
    shared: Sequence[Any] = (),
    *,
    desc: str,
    join: Callable[[list[dict]], dict] | None = None,
) -> dict:
    """Run ``func(*sliced_chunk, *shared)`` over consecutive chunks of speeds; join the results.

    ``sliced`` are arrays whose first axis runs over the speeds (e.g. ``v`` itself, or the
    profiles ``w(v, eta)``); each task gets the same rows of each. ``func`` returns a dict of
    arrays whose first axis runs over the chunk's speeds. Chunk boundaries depend only on the
    number of speeds and ``chunk_v``, never on the scheduler. ``join`` replaces
    ``concat_chunks`` for results that need more than concatenation.
    """
    import numpy as np

    sliced = [np.asarray(a) for a in sliced]
    n = sliced[0].shape[0]
    if any(a.shape[0] != n for a in sliced):
        raise ValueError("sliced arrays must share their first (speed) axis")
    slices = chunk_slices(n, chunk_v)
    sizes = [s.stop - s.start for s in slices]
    if ex.mode == "processes" and sum(a.nbytes for a in sliced) >= SHARED_MIN_BYTES:
        # the local worker processes read their rows from one shared-memory block instead of
        # receiving them pickled through a pipe (the criteria stages ship ~160 MB of samples)
        with SharedArrays(sliced) as block:
            parts = ex.map(
                _rows_from_shared,
                [(func, block.handle, s, *shared) for s in slices],
                sizes=sizes,
                desc=desc,
            )
    else:
        parts = ex.map(
            func,
            [(*(a[s].copy() for a in sliced), *shared) for s in slices],
            sizes=sizes,
            desc=desc,
        )
    return (join or concat_chunks)(list(parts))


#: arrays of a map at least this large go to the local processes through shared memory
SHARED_MIN_BYTES = 1 << 20


class SharedArrays:
    """The ``sliced`` arrays of one ``map_speeds`` written once as ``.npy`` images for the
    local worker processes to map and read their chunk's rows from (``_rows_from_shared``)
    instead of receiving them pickled through a pipe. ``handle`` (a token unique to this map
    and the paths) is what a task carries.

    Linux: each array is an anonymous memory file (``memfd_create``) held open by this process;
    a worker opens it as ``/proc/<pid>/fd/<fd>``. Nothing has a name in /dev/shm, and the
    kernel frees the memory when the last process holding it ends, a killed run included.
    Elsewhere (or ``ATLAS_SHARED_ROWS=files``): files in a run directory
    ``atlas-run-<pid>-<token>`` in /dev/shm (where writable) or the temporary directory,
    removed when the context ends; one left by a killed run is removed by the next run's
    ``sweep_stale_run_dirs``. A worker's open map stays valid until it drops it."""

    def __init__(self, arrays):
        self.arrays = list(arrays)
        self.handle: tuple = ()
        self._fds: list[int] = []
        self._dir: str | None = None

    def __enter__(self) -> SharedArrays:
        token = uuid.uuid4().hex[:12]
        if _use_memfd():
            paths = [self._memfd(i, a) for i, a in enumerate(self.arrays)]
        else:
            self._dir = os.path.join(run_dir_base(), f"{RUN_DIR_PREFIX}{os.getpid()}-{token}")
            os.mkdir(self._dir, 0o700)
            paths = [self._file(i, a) for i, a in enumerate(self.arrays)]
        self.handle = (token, *paths)
        return self

    def _memfd(self, i: int, a: np.ndarray) -> str:
        fd = os.memfd_create(f"atlas-rows-{i}", os.MFD_CLOEXEC)
        self._fds.append(fd)
        with os.fdopen(os.dup(fd), "wb") as f:
            np.lib.format.write_array(f, np.ascontiguousarray(a), allow_pickle=False)
        return f"/proc/{os.getpid()}/fd/{fd}"

    def _file(self, i: int, a: np.ndarray) -> str:
        path = os.path.join(self._dir, f"{i}.npy")
        out = np.lib.format.open_memmap(path, mode="w+", dtype=a.dtype, shape=a.shape)
        out[...] = a
        out.flush()
        del out
        return path

    def __exit__(self, *exc) -> None:
        while self._fds:
            os.close(self._fds.pop())
        if self._dir is not None:
            import shutil

            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


#: run directories of the file fallback: ``atlas-run-<pid>-<token>``
RUN_DIR_PREFIX = "atlas-run-"
#: the run directories of earlier versions (``atlas-rows-<random>``: no pid in the name) are
#: removed once they are older than this (seconds); no run lasts that long
LEGACY_RUN_DIR_AGE_S = 6 * 3600.0


def _use_memfd() -> bool:
    how = os.environ.get("ATLAS_SHARED_ROWS", "").strip()
    if how not in ("", "memfd", "files"):
        raise ValueError(f"ATLAS_SHARED_ROWS must be memfd or files, got {how!r}")
    return how != "files" and hasattr(os, "memfd_create") and os.path.isdir("/proc/self/fd")


def run_dir_base() -> str:
    """Where the file fallback puts its run directories: /dev/shm (memory) where writable."""
    import tempfile

    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK) else tempfile.gettempdir()


def sweep_stale_run_dirs(base: str | None = None) -> list[str]:
    """Remove the run directories that no running process owns: ``atlas-run-<pid>-*`` whose
    pid is not alive (a run killed before it could clean up), and the former
    ``atlas-rows-*`` older than LEGACY_RUN_DIR_AGE_S. Returns the removed paths."""
    import shutil
    import time

    base = run_dir_base() if base is None else base
    removed = []
    try:
        names = os.listdir(base)
    except OSError:
        return removed
    for name in names:
        path = os.path.join(base, name)
        if name.startswith(RUN_DIR_PREFIX):
            try:
                pid = int(name[len(RUN_DIR_PREFIX) :].split("-", 1)[0])
            except ValueError:
                continue
            stale = pid != os.getpid() and not _pid_alive(pid)
        elif name.startswith("atlas-rows-"):
            try:
                stale = time.time() - os.stat(path).st_mtime > LEGACY_RUN_DIR_AGE_S
            except OSError:
                continue
        else:
            continue
        if stale and os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive, and not ours to judge
        return True
    return True


_MAPPED: dict = {}  # in a worker: {handle: the mapped arrays} of the map it last served


def _rows_from_shared(func, handle, rows: slice, *shared):
    """A chunk task in a local worker: its rows of the shared arrays (copied, as the pickled
    path ships them), then ``func(*rows, *shared)``."""
    arrays = _MAPPED.get(handle)
    if arrays is None:
        _MAPPED.clear()
        arrays = _MAPPED[handle] = [np.load(p, mmap_mode="r") for p in handle[1:]]
    return func(*(np.array(a[rows]) for a in arrays), *shared)
