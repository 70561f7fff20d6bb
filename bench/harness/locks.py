"""One ``bench run`` per results folder: an advisory ``flock`` on ``<folder>/.lock``.

The kernel holds the lock for the life of the holder's open file, so a run that ends in any
way (``kill -9`` included) releases it, and of two runs started together exactly one gets it.
The file also names the holder (pid, host, start time, command) for the refusal's message; it
is never deleted, only emptied on release, so no run can lock a file another run has just
unlinked.  A run that finds the name of a process that is gone says it takes the lock over.
(``flock`` is per host on a local filesystem; results folders shared over NFS rely on the
server's lock support.)
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from bench.core.errors import LockError

LOCK_NAME = ".lock"


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux /proc), to tell a reused pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[-1].split()[19]  # field 22; the name before ")" may hold spaces


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class ResultsLock:
    """Context manager holding ``<folder>/.lock`` for the duration of a run.

    ``removed_stale`` is the previous holder's record when it was a process that no longer
    holds the lock (it died without releasing), else None.
    """

    def __init__(self, folder: Path, purpose: str = "bench run") -> None:
        self.path = Path(folder) / LOCK_NAME
        self.purpose = purpose
        self.removed_stale: dict | None = None
        self._fd: int | None = None

    def _read(self, fd: int) -> dict:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            holder = json.loads(os.read(fd, 4096).decode() or "{}")
        except (OSError, ValueError, UnicodeDecodeError):
            return {}
        return holder if isinstance(holder, dict) else {}

    def acquire(self) -> None:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise LockError(f"cannot open the lock {self.path} ({exc.strerror}); pass a "
                            "writable --results folder") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = self._read(fd)
            os.close(fd)
            # the holder writes its name just after taking the flock: until then the file is
            # empty or still names the previous holder, so name it only when it is alive
            pid = holder.get("pid")
            named = (isinstance(pid, int) and holder.get("host") == socket.gethostname()
                     and _alive(pid)) or (pid and holder.get("host") != socket.gethostname())
            who = (f"{holder.get('purpose', self.purpose)} (pid {pid} on "
                   f"{holder.get('host', '?')}, since {holder.get('since', '?')})"
                   if named else f"a {self.purpose} that has just taken the lock")
            raise LockError(
                f"results folder {self.path.parent} is in use by {who}; wait for it to "
                "finish or pass another --results folder") from None
        previous = self._read(fd)
        pid, host = previous.get("pid"), previous.get("host")
        same = previous.get("start") in (None, _start_time(pid) if isinstance(pid, int) else None)
        if (isinstance(pid, int) and pid != os.getpid() and host == socket.gethostname()
                and _alive(pid) and same):
            # named, alive, yet not holding the flock: a run of an older version (which
            # locked by creating the file), or an unrelated process that reused the pid
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
            raise LockError(
                f"results folder {self.path.parent} is named as in use by pid {pid} on {host} "
                f"(since {previous.get('since', '?')}), which is still running; wait for it, or "
                f"if that process is not a bench run, empty {self.path}")
        if pid:
            self.removed_stale = previous  # it named a holder that is gone
        me = {"pid": os.getpid(), "host": socket.gethostname(), "purpose": self.purpose,
              "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "start": _start_time(os.getpid()), "command": " ".join(sys.argv)[:300]}
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, json.dumps(me).encode())
        except OSError as exc:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
            raise LockError(f"cannot write the lock {self.path} ({exc.strerror}); free some "
                            "space or pass another --results folder") from None
        self._fd = fd

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)  # no holder named; the file itself stays
        finally:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> ResultsLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
