"""How an ``atlas run`` ends, tested with real processes and real signals.

- Workers die with their run: after SIGKILL, a crash (SIGSEGV), SIGTERM or Ctrl-C (SIGINT) of
  the main process, no worker process is left running 5 s later, and nothing of the run is left
  in /dev/shm (the rows shipped to the workers are anonymous memory files: the test also looks
  at the main process's open files to see them while it runs).
- A run killed while its rows were in the file fallback (``ATLAS_SHARED_ROWS=files``) leaves its
  run directory behind (nothing can remove it at SIGKILL); the next run's start removes it.
- Ctrl-C ends every run within 5 s whatever a plug-in is doing: a plug-in that sleeps, and one
  that swallows ``KeyboardInterrupt`` and goes on, under ``--serial`` (the plug-in runs in the
  main thread), the threaded scheduler (a thread the interpreter would wait for) and
  ``--processes 2``.

Each run is a subprocess in its own session (its signals never reach the test) on a tiny
configuration whose criterion stage is a plug-in that writes a marker file when it starts
evaluating and then never returns; the profiles cube it reads is built once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

ATLAS = str(Path(sys.executable).with_name("atlas"))

#: every process must be gone this long after the signal (the promise of ``atlas run``)
DEADLINE_S = 5.0

PLUGIN = '''
import os
import time

from atlas.criteria import Criterion, Evaluation, Parameter


class Hang(Criterion):
    """A criterion whose evaluate never returns (HANG_MODE=sleep: sleeps; swallow: catches
    every exception, KeyboardInterrupt included, and sleeps on)."""

    name, label, long_name = "hang", "H", "a criterion that never returns"
    ratio_name, ratio_long_name = "R_hang", "a ratio never computed"
    ratio_description = "none"
    admissible_description = "never"
    parameters = (Parameter("q", "q", "a number", default_grid={"values": [1.0]}),)

    def evaluate(self, samples, grid):
        mark = os.environ["HANG_MARK"]
        with open(f"{mark}.{os.getpid()}", "w") as f:
            f.write(str(samples.v))
        swallow = os.environ.get("HANG_MODE") == "swallow"
        while True:
            try:
                time.sleep(3600)
            except BaseException:
                if not swallow:
                    raise


HANG = Hang()
'''

#: 48 speeds: the samples shipped to the plug-in stage (2 x 48 x 10241 doubles, 7.9 MB) are
#: above SHARED_MIN_BYTES, so --processes ships them as shared rows
CONFIG = """
title = "run lifetime test"
criteria = ["hang.py:HANG"]
loads = ["remote_point_force"]
[grid.v]
start = 0.2
stop = 0.67
step = 0.01
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[numerics]
chunk_v = 8
ahead_extent = 40.0
"""


def _env(**extra) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    env.pop("ATLAS_SHARED_ROWS", None)
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def hang_atlas(tmp_path_factory):
    """The plug-in, its configuration and the profiles cube it reads."""
    root = tmp_path_factory.mktemp("lifetime")
    (root / "hang.py").write_text(PLUGIN)
    cfg = root / "hang.toml"
    cfg.write_text(CONFIG)
    out = root / "out"
    done = subprocess.run(
        [ATLAS, "stage", "profiles", "--config", str(cfg), "--output-dir", str(out), "--serial"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return cfg, out


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _running(procs) -> list[psutil.Process]:
    alive = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except psutil.NoSuchProcess:
            continue
    return alive


def _memfds(pid: int) -> int:
    fd_dir = Path(f"/proc/{pid}/fd")
    n = 0
    for fd in fd_dir.iterdir():
        try:
            n += "memfd:atlas-rows" in os.readlink(fd)
        except OSError:
            continue
    return n


def _dev_shm_in_use(pids) -> list[str]:
    """Names in /dev/shm that the processes ``pids`` hold open or mapped (multiprocessing's
    semaphores are there too, but unlinked at once: "(deleted)", no name is left)."""
    used = []
    for pid in pids:
        try:
            links = [os.readlink(fd) for fd in Path(f"/proc/{pid}/fd").iterdir()]
            maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
        except OSError:
            continue
        paths = links + [m.split(maxsplit=5)[-1] for m in maps if len(m.split()) > 5]
        used += [x for x in paths if x.startswith("/dev/shm/") and not x.endswith("(deleted)")]
    return sorted(set(used))


def _run_dirs_of(pid: int) -> list[Path]:
    """The run directories of the run ``pid`` (the file fallback's naming)."""
    from atlas.core.parallel import RUN_DIR_PREFIX, run_dir_base

    return list(Path(run_dir_base()).glob(f"{RUN_DIR_PREFIX}{pid}-*"))


#: every Run started by the current test, killed at its teardown whatever the verdict: a run
#: left alive holds the output directory's lock and stalls every later run of the module
_STARTED: list[Run] = []


@pytest.fixture(autouse=True)
def _no_run_survives_its_test():
    yield
    while _STARTED:
        _STARTED.pop().kill_all()


class Run:
    """One ``atlas stage hang`` in its own session, started and waited for until the plug-in
    is evaluating (its marker files exist) in ``busy`` processes."""

    def __init__(self, hang_atlas, tmp_path, flags, *, mode="sleep", busy=1, **env):
        _STARTED.append(self)
        cfg, out = hang_atlas
        self.mark = tmp_path / "started"
        argv = [ATLAS, "stage", "hang", "--config", str(cfg), "--output-dir", str(out), *flags]
        self.proc = subprocess.Popen(
            argv,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(HANG_MARK=str(self.mark), HANG_MODE=mode, **env),
            start_new_session=True,
        )
        self.children: list = []  # kill_all below may run before the workers are known
        t0 = time.monotonic()
        while len(list(tmp_path.glob("started.*"))) < busy:
            if self.proc.poll() is not None:
                pytest.fail(f"the run ended before the plug-in started: {self.proc.stderr.read()}")
            if time.monotonic() - t0 > 240:
                self.kill_all()
                pytest.fail("the plug-in did not start within 240 s")
            time.sleep(0.05)
        self.children = _descendants(self.proc.pid)

    def signal(self, signum: int, *, group: bool = False) -> float:
        t0 = time.monotonic()
        if group:
            os.killpg(self.proc.pid, signum)
        else:
            os.kill(self.proc.pid, signum)
        return t0

    def wait_gone(self, t0: float) -> tuple[int, float, list]:
        """(exit status, seconds until every process of the run had gone, the survivors)."""
        try:
            status = self.proc.wait(timeout=DEADLINE_S + 10)
        except subprocess.TimeoutExpired:
            self.kill_all()
            pytest.fail(f"the run did not end within {DEADLINE_S + 10} s of the signal")
        while _running(self.children) and time.monotonic() - t0 < DEADLINE_S + 5:
            time.sleep(0.05)
        took = time.monotonic() - t0
        survivors = _running(self.children)
        for p in survivors:  # leave nothing behind, whatever the verdict
            p.kill()
        return status, took, survivors

    def kill_all(self) -> None:
        # also before __init__ has listed the children (a run that never started its plug-in):
        # a survivor would hold the output directory's lock and stall every later run
        if not hasattr(self, "proc"):
            return
        children = getattr(self, "children", [])
        for p in _running([*children, *_descendants(self.proc.pid)]):
            with contextlib.suppress(psutil.NoSuchProcess):
                p.kill()
        self.proc.kill()
        self.proc.wait()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "status"),
    [
        (signal.SIGKILL, -signal.SIGKILL),
        (signal.SIGSEGV, -signal.SIGSEGV),
        (signal.SIGTERM, 128 + signal.SIGTERM),
        (signal.SIGINT, 130),
    ],
    ids=["SIGKILL", "crash", "SIGTERM", "SIGINT"],
)
def test_workers_die_with_the_run_and_leave_nothing_in_dev_shm(
    hang_atlas, tmp_path, signum, status
):
    """(Other runs on this machine may use /dev/shm meanwhile: the test looks at what this
    run's processes hold, and at this run's names.)"""
    run = Run(hang_atlas, tmp_path, ["--processes", "2"], busy=2)
    workers = [p for p in run.children if "resource_tracker" not in " ".join(p.cmdline())]
    assert len(workers) == 2, [p.cmdline() for p in run.children]
    # the sample arrays shipped to the workers, as anonymous memory files (their number
    # follows atlas.steady.samples.AheadSamples; what matters is that they are memfds)
    assert _memfds(run.proc.pid) >= 1
    assert _dev_shm_in_use([run.proc.pid, *(p.pid for p in workers)]) == []
    assert _run_dirs_of(run.proc.pid) == []
    t0 = run.signal(signum)
    got, took, survivors = run.wait_gone(t0)
    assert got == status
    assert not survivors, f"{len(survivors)} process(es) alive {took:.1f} s after the signal"
    assert took <= DEADLINE_S
    assert _run_dirs_of(run.proc.pid) == []


@pytest.mark.slow
def test_a_killed_runs_directory_is_removed_at_the_next_start(hang_atlas, tmp_path):
    """The file fallback: SIGKILL leaves /dev/shm/atlas-run-<pid>-*; the next run removes it
    before it starts its workers (and its own directory goes when it ends)."""
    (tmp_path / "first").mkdir()
    run = Run(hang_atlas, tmp_path / "first", ["--processes", "2"], ATLAS_SHARED_ROWS="files")
    left = _run_dirs_of(run.proc.pid)
    assert len(left) == 1 and list(left[0].glob("*.npy"))  # the shipped sample arrays
    _, _, survivors = run.wait_gone(run.signal(signal.SIGKILL))
    assert not survivors
    assert left[0].is_dir()  # nothing could remove it
    cfg, out = hang_atlas
    again = subprocess.run(
        [
            ATLAS,
            "stage",
            "profiles",
            "--config",
            str(cfg),
            "--output-dir",
            str(tmp_path / "o2"),
            "--processes",
            "2",
        ],
        capture_output=True,
        text=True,
        env=_env(ATLAS_SHARED_ROWS="files"),
        timeout=600,
    )
    assert again.returncode == 0, again.stderr
    assert not left[0].exists()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["sleep", "swallow"])
@pytest.mark.parametrize(
    "flags",
    [["--serial"], ["--threads", "2"], ["--processes", "2"]],
    ids=["serial", "threads", "processes"],
)
def test_ctrl_c_ends_a_run_whose_plugin_hangs(hang_atlas, tmp_path, flags, mode):
    """Ctrl-C as a terminal sends it (to the whole process group): status 130 within 5 s, one
    line, no process left, no cube written."""
    cfg, out = hang_atlas
    run = Run(hang_atlas, tmp_path, flags, mode=mode)
    t0 = run.signal(signal.SIGINT, group=True)
    status, took, survivors = run.wait_gone(t0)
    err = run.proc.stderr.read().strip().splitlines()
    assert status == 130
    assert took <= DEADLINE_S, f"{took:.1f} s"
    assert not survivors
    assert err[-1] == "atlas: interrupted; previous outputs intact", err
    assert not any("Traceback" in line for line in err), err
    assert not (out / "hang.nc").exists()


def test_plugin_rules_are_documented():
    """docs/criteria.md says where a plug-in runs and what it may and may not do."""
    text = (Path(__file__).parents[2] / "docs" / "criteria.md").read_text()
    section = text.split("## Where a plug-in runs", 1)[1]
    for phrase in ("Ctrl-C", "may not", "KeyboardInterrupt", "worker process", "5 s"):
        assert phrase in section, phrase
