"""One writer at a time: per output directory (``atlas run``/``stage``/``figures`` and
``make atlas``) and per venv (``make venv``, which every goal depends on in a fresh clone).

Each lock is held by the test itself (``flock`` on the same file, as the other process would)
while the second writer starts: it must say in one line what it waits for, write nothing, and
finish once the lock is released. The venv set-up runs with a stand-in Python whose ``pip``
refuses to run twice at once, so the test sees an overlap as a failure, as the real pip did (an
AssertionError inside pip).
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.pipeline.test_pipeline import ROOT, env

ATLAS = str(Path(sys.executable).with_name("atlas"))

TINY = """
criteria = ["incubation"]
loads = ["remote_point_force"]
[grid.v]
values = [0.3, 0.5, 0.7]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.tau]
values = [1.0, 2.0]
[numerics]
ahead_extent = 20.0
"""


class Held:
    """An exclusive flock on ``path`` held by this test process."""

    def __init__(self, path: Path, text: str = "") -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        if text:
            os.pwrite(self.fd, text.encode(), 0)

    def release(self) -> None:
        os.close(self.fd)


def _start(argv, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), **kw
    )


def _first_line(proc: subprocess.Popen, timeout: float = 120.0) -> str:
    """The first line the process prints on stderr (it must print one while it waits)."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    if not sel.select(timeout):
        proc.kill()
        pytest.fail(f"nothing on stderr within {timeout} s")
    return proc.stderr.readline().strip()


def test_a_second_atlas_run_waits_for_the_first_and_says_so(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    held = Held(out / ".atlas.lock", "pid 4242 (atlas run --config tiny.toml)\n")
    proc = _start(
        [ATLAS, "stage", "profiles", "--config", str(cfg), "--output-dir", str(out), "--serial"]
    )
    line = _first_line(proc)
    assert line == (
        f"atlas: waiting for pid 4242 (atlas run --config tiny.toml) to finish writing {out}"
    )
    time.sleep(1.0)
    assert proc.poll() is None and not (out / "profiles.nc").exists()  # it waits, writes nothing
    held.release()
    assert proc.wait(timeout=300) == 0, proc.stderr.read()
    assert (out / "profiles.nc").is_file()
    # the holder's line is its own while it runs, and the file is left empty after it
    assert (out / ".atlas.lock").read_text() == ""


def test_ctrl_c_ends_the_wait(tmp_path):
    import signal

    out = tmp_path / "out"
    held = Held(out / ".atlas.lock")
    proc = _start(
        [ATLAS, "stage", "profiles", "--config", "quick", "--output-dir", str(out)],
        start_new_session=True,
    )
    assert "atlas: waiting for another process to finish writing" in _first_line(proc)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=10) == 130
    assert proc.stderr.read().strip() == "atlas: interrupted; previous outputs intact"
    held.release()


@pytest.mark.slow
def test_a_second_make_atlas_waits_then_finds_the_atlas_up_to_date(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    make = [
        "make",
        "--no-print-directory",
        "-C",
        str(ROOT),
        "atlas",
        f"CONFIG={cfg}",
        f"OUT={out}",
        "VENV_DEP=",
    ]
    held = Held(out / ".make.lock")
    proc = _start(make)
    line = _first_line(proc)
    assert line == f"make: waiting for another make atlas in {out} (lock {out}/.make.lock)"
    time.sleep(1.0)
    assert proc.poll() is None and not (out / "profiles.nc").exists()
    held.release()
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert "atlas run" in stdout and (out / "admissibility.nc").is_file()
    # what a second make atlas started meanwhile sees once the first is done
    again = subprocess.run(make, capture_output=True, text=True, env=env(), timeout=600)
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip().splitlines()[-1] == f"make: atlas in {out} is up to date"


FAKE_PYTHON = """#!/bin/sh
# stands in for "python3 -m venv DIR": a venv whose pip refuses to run twice at once (its
# python, the kernel warm-up, runs as two processes at once on purpose, after pip)
dir="$3"
mkdir -p "$dir/bin"
cat > "$dir/bin/pip" <<EOF
#!/bin/sh
mkdir "$dir/busy" 2> /dev/null || { echo "two set-ups at once" >&2; exit 3; }
sleep 1
echo "\\$(basename \\$0) \\$*" >> "$dir/log"
rmdir "$dir/busy"
EOF
chmod +x "$dir/bin/pip"
cat > "$dir/bin/python" <<EOF
#!/bin/sh
test -d "$dir/busy" && { echo "the warm-up ran during pip" >&2; exit 3; }
echo "\\$(basename \\$0) \\$*" >> "$dir/log"
EOF
chmod +x "$dir/bin/python"
"""


def test_concurrent_first_setups_of_the_venv_do_not_overlap(tmp_path):
    """Two `make venv` at once in a fresh checkout: one sets the venv up, the other waits,
    says so, and finds it done; pip never runs twice at once."""
    fake = tmp_path / "python3"
    fake.write_text(FAKE_PYTHON)
    fake.chmod(0o755)
    venv = tmp_path / "venv"
    make = ["make", "--no-print-directory", "-C", str(ROOT), "venv", f"VENV={venv}", f"PY={fake}"]
    first = _start(make)
    while not (venv / "busy").exists():  # the first is inside pip
        assert first.poll() is None, first.communicate()
        time.sleep(0.02)
    second = _start(make)
    assert _first_line(second) == (
        f"make: waiting for another make that is setting up {venv} (lock {venv}.lock)"
    )
    out1, err1 = first.communicate(timeout=60)
    out2, err2 = second.communicate(timeout=60)
    assert first.returncode == 0 and second.returncode == 0, (err1, err2)
    assert f"make: {venv} was set up meanwhile" in out2
    log = (venv / "log").read_text().splitlines()
    assert log[0] == "pip install -q --no-compile -e .[test,docs]"
    assert sorted(log[1:]) == [f"python -m atlas.pipeline.compiled --part {k}/2" for k in (1, 2)]
    assert (venv / ".installed").is_file()


def test_two_makes_at_once_both_remake_the_generated_makefiles(tmp_path):
    # two `make atlas` started at once in a fresh output directory both remake the included
    # criteria list (and the configuration stamp) before either reaches the directory's lock;
    # with one temporary file name for both, one's mv took the other's file and that make
    # failed with "mv: cannot stat '.../.criteria.mk.tmp'" (exit 2, seen 1 time in 1 in a fresh
    # clone). Each round: both exit 0, the list is the one `atlas list-criteria --make` prints,
    # no temporary file is left
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    want = subprocess.run(
        [ATLAS, "list-criteria", "--make", "--config", str(cfg)],
        capture_output=True,
        text=True,
        env=env(),
        check=True,
    ).stdout
    for round_ in range(3):
        out = tmp_path / f"out{round_}"
        make = [
            "make",
            "--no-print-directory",
            "-C",
            str(ROOT),
            f"{out}/.criteria.mk",
            f"CONFIG={cfg}",
            f"OUT={out}",
            "VENV_DEP=",
        ]
        procs = [_start(make), _start(make)]
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=300)
            assert proc.returncode == 0, stderr
        assert (out / ".criteria.mk").read_text() == want
        assert sorted(p.name for p in out.iterdir()) == [".config.stamp", ".criteria.mk"]
