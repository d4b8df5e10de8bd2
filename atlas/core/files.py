"""Files written atomically: readers see the previous file or the complete new one, never a
partial file, whatever moment the writer is killed (``atomic_write``; every writer of the
package uses it: cubes, figures' index, reports, simulation runs)."""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

__all__ = ["atomic_write", "sweep_stale", "temporary_name"]


def temporary_name(path: Path, kind: str = "") -> Path:
    """A hidden name beside ``path`` for a writer of this process:
    ``.<name>.<kind><random>.<pid>.tmp``, which ``sweep_stale`` recognises once the process
    has ended."""
    return path.with_name(f".{path.name}.{kind}{secrets.token_hex(4)}.{os.getpid()}.tmp")


def sweep_stale(path: Path) -> None:
    """Remove what writers of ``path`` that no longer run left beside it: their hidden
    temporary files and directories (``temporary_name``; a directory is a Zarr store being
    written or set aside)."""
    import shutil

    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            pid = int(tmp.name.split(".")[-2])
        except (ValueError, IndexError):
            continue
        if pid != os.getpid() and not _alive(pid):
            if tmp.is_dir() and not tmp.is_symlink():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    tmp.unlink()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` atomically (see ``_publish``):
    readers see the previous file or the complete new one, never a partial file."""
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    sweep_stale(path)
    try:
        _publish(data, path)
    except OSError as exc:
        if exc.filename is not None or exc.errno is None:
            raise
        # a plain write names no file (``[Errno 28] No space left on device``): name the target
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    return path


def _publish(data: memoryview | bytes, path: Path) -> None:
    """Write ``data`` to ``path`` atomically.

    The bytes go to an anonymous file (O_TMPFILE) that gets a hidden name only once it is
    complete and synced, and that name is renamed over the target by the next system call: a
    process killed at any moment leaves either the old file or the new one at ``path``, and
    never a partial file. A SIGKILL between those two calls leaves the complete new file under
    its hidden name as well; the next write of the same file sweeps it (``sweep_stale``).
    Where anonymous files are unsupported, the hidden named file is written in place (removed
    on any Python-level error; a SIGKILL can leave it partial, and the next write sweeps it).
    """
    directory = path.parent
    directory.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    dfd = os.open(directory, os.O_RDONLY)
    try:
        try:
            if not _publish_anonymous(data, dfd, tmp.name, path.name):
                _publish_named(data, tmp)
                os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            raise
        os.fsync(dfd)  # make the rename durable
    finally:
        os.close(dfd)


def _write_all(fd: int, data: memoryview | bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]
    os.fsync(fd)


def _publish_anonymous(data, dfd: int, name: str, target: str) -> bool:
    """Write into an O_TMPFILE, link it as ``name`` in ``dfd`` and rename that over
    ``target`` at once (the file named only for the two calls); False if unsupported."""
    if not hasattr(os, "O_TMPFILE"):
        return False
    try:
        fd = os.open(".", os.O_TMPFILE | os.O_WRONLY, 0o644, dir_fd=dfd)
    except OSError:
        return False
    try:
        _write_all(fd, data)
        try:
            # linkat(AT_SYMLINK_FOLLOW) on the /proc magic link names the complete file
            # (passing dst_dir_fd makes Python call linkat rather than link).
            os.link(f"/proc/self/fd/{fd}", name, dst_dir_fd=dfd, follow_symlinks=True)
        except OSError:
            return False
        os.replace(name, target, src_dir_fd=dfd, dst_dir_fd=dfd)
    finally:
        os.close(fd)
    return True


def _publish_named(data, tmp: Path) -> None:
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        _write_all(fd, data)
    finally:
        os.close(fd)
