"""A signal to a forked child of an ``atlas`` process is the child's, never the run's.

An ``atlas`` process installs Python handlers for SIGINT, SIGTERM and SIGHUP and a watchdog
that reads the signals from a wakeup pipe (``atlas.cli.interrupt``). A forked child inherited
both: ``Pool.terminate`` (which SIGTERMs every worker not yet gone) made the worker raise
``Interrupted`` and write 15 into the run's pipe, and the run's watchdog ended a healthy run with
exit 143 ("stopped by SIGTERM"). Here each way of forking a child (a multiprocessing fork pool,
with and without the workers' initializer, the run's ProcessPoolExecutor, ``os.fork`` from the
main thread and from another thread) runs inside ``atlas.cli.commands.main`` as its own
process, the child gets SIGTERM or SIGHUP, and the run goes on for longer than the watchdog's
grace (shortened to GRACE): it must exit 0 with nothing on stderr, its child must have died by
the signal's default action, and the child must have started with no wakeup fd and default
handlers. The run's own SIGTERM after a fork still ends it with 143 (the signals blocked around
the fork are unblocked in the run).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

#: the script: one scenario, run as the command of ``atlas.cli.commands.main`` in its own
#: process (the watchdog and the handlers installed exactly as for ``atlas`` itself)
SCRIPT = textwrap.dedent(
    '''
    import multiprocessing as mp
    import os
    import signal
    import sys
    import threading
    import time

    from atlas.cli import commands, interrupt
    from atlas.core import parallel

    SCENARIO, SIGNUM, GRACE = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])


    def nap(seconds):
        time.sleep(seconds)
        return seconds


    def report_child():
        """In the child: what it inherited (one line on fd 1)."""
        fd = signal.set_wakeup_fd(-1)
        handlers = [signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)]
        dfl = all(h == signal.SIG_DFL for h in handlers)
        os.write(1, f"child wakeup_fd={fd} default_handlers={dfl}\\n".encode())


    def forked(in_thread):
        status = {}

        def fork():
            pid = os.fork()
            if pid == 0:
                report_child()
                time.sleep(30)
                os._exit(0)
            time.sleep(0.5)  # the child is in its sleep
            os.kill(pid, SIGNUM)
            status["wait"] = os.waitpid(pid, 0)[1]

        if in_thread:
            t = threading.Thread(target=fork)
            t.start()
            t.join()
        else:
            fork()
        return os.WIFSIGNALED(status["wait"]) and os.WTERMSIG(status["wait"]) == SIGNUM


    def pool(initializer):
        kwargs = {"initializer": parallel.worker_init, "initargs": (os.getpid(),)}
        p = mp.get_context("fork").Pool(1, **(kwargs if initializer else {}))
        p.apply(nap, (0.0,))  # the worker is up (its initializer done)
        p.apply_async(nap, (30.0,))  # busy: terminate() must signal it, not send it a sentinel
        time.sleep(0.5)
        worker = p._pool[0]
        if SIGNUM == signal.SIGTERM:
            p.terminate()  # SIGTERM to the busy worker, as at the end of a `with Pool()`
        else:
            os.kill(worker.pid, SIGNUM)
            worker.join(5)
            p.terminate()
        p.join()
        return worker.exitcode == -SIGNUM


    def process_pool():
        ppe = parallel.start_process_pool(1)
        (pid,) = list(ppe._processes)
        os.kill(pid, SIGNUM)
        ppe._processes[pid].join(5)
        code = ppe._processes[pid].exitcode if pid in ppe._processes else None
        ppe.shutdown(wait=True, cancel_futures=True)
        return code in (None, -SIGNUM)  # None: reaped by the pool's manager first


    def scenario(args):
        ok = {
            "fork": lambda: forked(False),
            "fork_in_thread": lambda: forked(True),
            "pool_with_worker_init": lambda: pool(True),
            "bare_pool": lambda: pool(False),
            "process_pool": process_pool,
            "own_signal_after_fork": lambda: forked(False),
        }[SCENARIO]()
        print(f"child ended by its signal: {ok}", flush=True)
        if SCENARIO == "own_signal_after_fork":
            os.kill(os.getpid(), signal.SIGTERM)  # the run's own: must end it, 143
        time.sleep(GRACE + 1.0)  # a signal taken for the run's would end it here
        return 0


    # a shorter grace than the run's 3 s keeps the test short; the scenario outlives it
    interrupt.Watchdog.__init__.__defaults__ = (GRACE,)
    commands._dispatch = scenario
    sys.exit(commands.main(["config"], own_process=True))
    '''
)

SIGNALS = [signal.SIGTERM, signal.SIGHUP]
#: the watchdog's grace in the script (s): a signal taken for the run's ends it within this
GRACE = 0.5


def _run(scenario: str, signum: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", SCRIPT, scenario, str(int(signum)), str(GRACE)],
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,  # the run's signals never reach the test
        env=dict(os.environ, MPLBACKEND="Agg"),
    )


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize(
    "scenario",
    ["fork", "fork_in_thread", "pool_with_worker_init", "bare_pool", "process_pool"],
)
def test_a_signal_to_a_forked_child_does_not_end_the_run(scenario, signum):
    r = _run(scenario, signum)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr  # no "stopped by", no Interrupted traceback of the child
    assert "child ended by its signal: True" in r.stdout
    if scenario.startswith("fork"):  # what the child started with
        assert "child wakeup_fd=-1 default_handlers=True" in r.stdout


def test_the_runs_own_sigterm_after_a_fork_still_ends_it():
    r = _run("own_signal_after_fork", signal.SIGTERM)
    assert r.returncode == 128 + signal.SIGTERM, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "atlas: stopped by SIGTERM; previous outputs intact"
