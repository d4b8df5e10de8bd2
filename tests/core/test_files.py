"""Atomic writes (``atlas.core.files``): the target is the old file or the complete new one,
and what a killed writer leaves behind is swept by the next write of the same file."""

from __future__ import annotations

import os

import pytest

from atlas.core import files
from atlas.core.files import atomic_write


def _dead_pid() -> int:
    """The pid of a process that has ended and been reaped."""
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid


def test_the_write_publishes_the_bytes_and_leaves_no_other_file(tmp_path):
    target = tmp_path / "index.md"
    assert atomic_write(target, "first\n") == target
    atomic_write(target, b"second\n")
    assert target.read_bytes() == b"second\n"
    assert [p.name for p in tmp_path.iterdir()] == ["index.md"]


def test_a_dead_writers_leftover_is_swept_and_a_live_ones_kept(tmp_path):
    """A hidden ``.<name>.<token>.<pid>.tmp`` of a writer that no longer runs (a SIGKILL after
    the new file was named) goes with the next write of that file; one of a running writer
    (pid 1 here, always alive), or of another file, stays."""
    target = tmp_path / "profiles.nc"
    dead = tmp_path / f".profiles.nc.0badc0de.{_dead_pid()}.tmp"
    live = tmp_path / ".profiles.nc.0badc0de.1.tmp"
    other = tmp_path / f".admissibility.nc.0badc0de.{_dead_pid()}.tmp"
    for p in (dead, live, other):
        p.write_bytes(b"left")
    atomic_write(target, b"cube")
    assert not dead.exists() and live.exists() and other.exists()
    assert target.read_bytes() == b"cube"


@pytest.mark.parametrize("anonymous", [True, False], ids=["o_tmpfile", "named"])
def test_a_failed_rename_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, anonymous):
    """Both routes (the anonymous O_TMPFILE and the named fallback): an error at the rename
    over the target propagates, the old file is untouched and no temporary file is left."""
    target = tmp_path / "run.nc"
    target.write_bytes(b"old")
    if not anonymous:
        monkeypatch.setattr(files, "_publish_anonymous", lambda *args: False)

    def refuse(*args, **kwargs):
        raise PermissionError(13, "refused for the test", str(target))

    monkeypatch.setattr(files.os, "replace", refuse)
    with pytest.raises(PermissionError, match="refused for the test"):
        atomic_write(target, b"new")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run.nc"]
