"""One writer per run folder: a lock file that names the process training into it.

Two trainings into one folder would overwrite each other's model, normaliser and logs while both
exit 0. :class:`RunLock` makes ``<run>/train.lock`` with its content in one step (the content is
written to a temporary file that is then hard-linked as ``train.lock``, which fails if the lock
exists), so no reader ever sees an empty lock. The content names the holder by more than its pid:
``{"pid", "start", "boot", "host", "token"}``, the process's start time since boot (from
``/proc/<pid>/stat``), the boot id and the host name, and a random token of this lock. A lock is
stale when its host is this machine and its process no longer runs (no such pid, or a pid that
now belongs to a process started at another time, or a lock from an earlier boot); a stale lock
is taken over with a note. A lock of another host is never taken over: the message says how to
remove it by hand. Judging and taking over a stale lock happens under an exclusive ``flock`` of
the run folder, so that two processes never both take over the same stale lock.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

__all__ = ["LOCK_NAME", "RunLock", "RunLockedError", "pid_alive", "process_start", "holder_alive"]

LOCK_NAME = "train.lock"


class RunLockedError(RuntimeError):
    """The run folder is in use by another live process (the message names it)."""


def pid_alive(pid: int) -> bool:
    """Whether a process with id ``pid`` runs on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    except OverflowError:
        return False
    return True


def process_start(pid: int) -> int | None:
    """The start time of process ``pid`` in clock ticks since boot (``/proc/<pid>/stat``, field
    22), or None where there is no such process or no ``/proc``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        # the command name (field 2) is in parentheses and may hold spaces: split after it
        return int(stat.rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def _boot_id() -> str | None:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None


def holder_alive(holder: dict[str, Any]) -> bool:
    """Whether the process a lock's content ``holder`` names still runs (True for another
    host's lock: it cannot be checked from here)."""
    if holder.get("host", socket.gethostname()) != socket.gethostname():
        return True
    boot = _boot_id()
    if holder.get("boot") is not None and boot is not None and holder["boot"] != boot:
        return False  # written before the machine last booted
    pid = holder.get("pid", -1)
    if not isinstance(pid, int) or not pid_alive(pid):
        return False
    start = holder.get("start")
    now = process_start(pid)
    return start is None or now is None or start == now  # another start time: a reused pid


def _read(path: Path) -> dict[str, Any] | None:
    """The holder a lock file names (its JSON, or the bare pid older versions wrote), or None
    for a file that names no process."""
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    try:
        d = json.loads(text)
    except ValueError:
        d = None
    if isinstance(d, dict) and isinstance(d.get("pid"), int):
        return d
    try:
        return {"pid": int(text.split()[0])}
    except (ValueError, IndexError):
        return None


@contextmanager
def _folder_mutex(folder: Path) -> Iterator[None]:
    """An exclusive ``flock`` of ``folder`` (released by the kernel if this process dies);
    nothing where ``flock`` is not available."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no mutex, the hard link alone still refuses a live lock
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a file system without flock
            pass
        yield
    finally:
        os.close(fd)  # releases the flock


class RunLock:
    """Context manager: hold ``<run>/train.lock`` for the duration of the block."""

    def __init__(self, run: str | Path):
        self.path = Path(run) / LOCK_NAME
        self.held = False
        self.holder = {"pid": os.getpid(), "start": process_start(os.getpid()), "boot": _boot_id(),
                       "host": socket.gethostname(), "token": secrets.token_hex(8)}

    def _create(self) -> bool:
        """Make the lock file with this holder's content in one step; False if it exists."""
        tmp = self.path.with_name(f".{LOCK_NAME}.{self.holder['token']}")
        with open(tmp, "w") as f:
            f.write(json.dumps(self.holder) + "\n")
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(tmp, self.path)
        except FileExistsError:
            return False
        finally:
            tmp.unlink(missing_ok=True)
        return True

    def acquire(self) -> None:
        with _folder_mutex(self.path.parent):
            if self._create():
                self.held = True
                return
            holder = _read(self.path)
            same = holder is not None and holder.get("token") == self.holder["token"]
            if holder is not None and (same or holder_alive(holder)):
                pid, host = holder.get("pid"), holder.get("host")
                where = f" on host {host!r}" if host and host != self.holder["host"] else ""
                hint = (f"; if no training runs there, delete {self.path}" if where else
                        "; wait for it to finish, or choose another --run-dir")
                raise RunLockedError(
                    f"run folder {str(self.path.parent)!r} is in use by another training "
                    f"(pid {pid}{where}, lock file {self.path.name}){hint}")
            what = "names no process" if holder is None else (
                f"pid {holder['pid']} no longer runs" if not pid_alive(holder["pid"])
                else f"pid {holder['pid']} is now another process")
            print(f"note: taking over the stale lock in {self.path.parent} ({what})",
                  file=sys.stderr)
            self.path.unlink(missing_ok=True)
            if not self._create():  # cannot happen under the mutex, unless flock is missing
                raise RunLockedError(f"run folder {str(self.path.parent)!r}: could not take the "
                                     f"lock {self.path.name} (another process made it); try again")
            self.held = True

    def release(self) -> None:
        if self.held and self.path.parent.is_dir():  # (a failed new run removes its folder)
            with _folder_mutex(self.path.parent):
                holder = _read(self.path)
                if holder is not None and holder.get("token") == self.holder["token"]:
                    self.path.unlink(missing_ok=True)
        self.held = False

    def __enter__(self) -> "RunLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
