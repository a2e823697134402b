"""The one writer's lock of a study directory."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from swarm_jax.sweep.files import LOCK, check_writable
from swarm_jax.sweep.study import StudyError

_held: dict[str, list] = {}  # realpath of a study directory -> [fd of its lock file, depth]


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {info['pid']} on {info['host']}, since {info['since']}"
    except (ValueError, KeyError, TypeError, OSError):
        return "a process that has not yet said who it is"


def _acquire(path: Path, log: Callable[[str], None]) -> int:
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise StudyError(f"cannot create the lock file {path}: {e}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise StudyError(f"{path.parent} is being written by another process ({holder}); "
                             "wait for it to finish, or use another directory "
                             "(hydra.run.dir=...)") from None
        except OSError as e:
            os.close(fd)
            raise StudyError(f"cannot lock {path}: {e}") from None
        try:
            st = os.stat(path)
            fs = os.fstat(fd)
            if (st.st_ino, st.st_dev) == (fs.st_ino, fs.st_dev):
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # its holder removed this file between our open and our lock: again
    if os.fstat(fd).st_size:  # a clean release removes the file: its holder was killed
        log(f"{path}: taking over a stale lock ({_holder(fd)}, which ended without "
            "releasing it)")
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
    os.fsync(fd)
    return fd


@contextmanager
def study_lock(out_dir: Path, log: Callable[[str], None] = print):
    """Hold the one writer's lock of the study directory ``out_dir`` (created if needed).

    An exclusive ``fcntl.flock`` on ``out_dir/sweep.lock``, which records who holds it. A
    second process is refused with a :class:`StudyError` naming the holder. The kernel drops
    the lock when its holder dies, so a lock file left by a killed process is taken over
    (with a log line). Re-entrant within a process; released, and its file removed, on exit.
    """
    out_dir = Path(out_dir)
    check_writable(out_dir)
    key = os.path.realpath(out_dir)
    if key in _held:
        _held[key][1] += 1
        try:
            yield
        finally:
            _held[key][1] -= 1
        return
    path = out_dir / LOCK
    fd = _acquire(path, log)
    _held[key] = [fd, 1]
    try:
        yield
    finally:
        del _held[key]
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # while still holding it: a waiter that opened it will retry
        os.close(fd)
