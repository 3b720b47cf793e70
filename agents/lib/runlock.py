"""One writer per run folder: a lock file holding the pid of the process that trains into it.

Two trainings into one folder would overwrite each other's model, normaliser and logs while both
exit 0. :class:`RunLock` creates ``<run>/train.lock`` atomically (``O_CREAT | O_EXCL``); a second
process finds it and is refused with the pid of the first. A lock left by a process that no longer
runs (killed, machine rebooted) is taken over with a note.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["LOCK_NAME", "RunLock", "RunLockedError", "pid_alive"]

LOCK_NAME = "train.lock"


class RunLockedError(RuntimeError):
    """The run folder is in use by another live process (the message names its pid)."""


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


class RunLock:
    """Context manager: hold ``<run>/train.lock`` for the duration of the block."""

    def __init__(self, run: str | Path):
        self.path = Path(run) / LOCK_NAME
        self.held = False

    def acquire(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    text = self.path.read_text().strip()
                    pid = int(text.split()[0])
                except (OSError, ValueError, IndexError):
                    pid = -1
                if pid == os.getpid() or pid_alive(pid):
                    raise RunLockedError(
                        f"run folder {str(self.path.parent)!r} is in use by another training "
                        f"(pid {pid}, lock file {self.path.name}); wait for it to finish, or choose "
                        f"another --run-dir") from None
                print(f"note: taking over the stale lock of pid {pid} (no longer running) in "
                      f"{self.path.parent}", file=sys.stderr)
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            self.held = True
            return
        raise RunLockedError(f"run folder {str(self.path.parent)!r}: could not take the lock "
                             f"{self.path.name} (another process keeps making it); try again")

    def release(self) -> None:
        if self.held:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass
            self.held = False

    def __enter__(self) -> "RunLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
