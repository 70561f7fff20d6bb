"""One ``bench run`` per results folder: a lock file holding the owner's pid and host.

The lock is created with ``O_CREAT | O_EXCL``, so of two runs started together exactly one
gets it; the other refuses with one line naming the holder.  A lock whose process is gone
(``kill -9``, a crash, a reboot) is *stale*: the next run on the same host removes it and
goes on, and says so.  A lock held from another host is never removed automatically.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from bench.core.errors import LockError

LOCK_NAME = ".lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class ResultsLock:
    """Context manager holding ``<folder>/.lock`` for the duration of a run."""

    def __init__(self, folder: Path, purpose: str = "bench run") -> None:
        self.path = Path(folder) / LOCK_NAME
        self.purpose = purpose
        self.removed_stale: dict | None = None

    def _holder(self) -> dict:
        try:
            return json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}

    def acquire(self) -> None:
        me = {"pid": os.getpid(), "host": socket.gethostname(), "purpose": self.purpose,
              "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        for _ in range(50):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._holder()
                pid, host = holder.get("pid"), holder.get("host")
                if not holder:  # being written right now, or an empty leftover
                    age = time.time() - self.path.stat().st_mtime if self.path.exists() else 0
                    if age > 10:
                        self._remove_stale(holder)
                    else:
                        time.sleep(0.2)
                    continue
                if host == me["host"] and isinstance(pid, int) and not _alive(pid):
                    self._remove_stale(holder)
                    continue
                raise LockError(
                    f"results folder {self.path.parent} is in use by {holder.get('purpose')} "
                    f"(pid {pid} on {host}, since {holder.get('since')}); wait for it to "
                    "finish or pass another --results folder (if that process is gone, "
                    f"delete {self.path})") from None
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            return
        raise LockError(f"could not take the lock {self.path}; delete it if no run is using "
                        "the folder")

    def _remove_stale(self, holder: dict) -> None:
        try:
            self.path.unlink()
            self.removed_stale = holder
        except FileNotFoundError:
            pass

    def release(self) -> None:
        if self._holder().get("pid") == os.getpid():
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> ResultsLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
