"""Which process owns a file, a folder or a worker, and what to do once it is dead.

A ``kill -9`` runs no cleanup. So everything a process leaves behind while it
works carries its owner (pid and host): the next process can tell debris of a
dead owner from work in progress and remove it, a report can show a dead
``running`` record as killed, and a lock names who holds it. Pool workers
watch their parent and exit with it.
"""
from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from trajpred.errors import TrajpredError

#: Linux prctl option: the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1


def owned_name(stem: str) -> str:
    """``stem`` tagged with this process: ``<stem>_<pid>@<host>``."""
    return f"{stem}_{os.getpid()}@{socket.gethostname()}"


def owner_of(name: str, stem: str) -> tuple[int, str] | None:
    """(pid, host) of a name made by :func:`owned_name` with ``stem``, else None."""
    if not name.startswith(f"{stem}_"):
        return None
    pid, sep, host = name[len(stem) + 1:].partition("@")
    return (int(pid), host) if sep and pid.isdigit() and host else None


def owner_is_gone(pid: object, host: object) -> bool:
    """Whether process ``pid`` of this host no longer exists (another host's: never known, False)."""
    if not isinstance(pid, int) or isinstance(pid, bool) or host != socket.gethostname():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # e.g. EPERM: the pid exists, owned by someone else
        return False
    return False


def dead_owners_debris(folder: Path, stem: str) -> list[Path]:
    """Entries of ``folder`` named by :func:`owned_name` with ``stem`` whose owner is dead."""
    if not folder.is_dir():
        return []
    found = []
    for path in folder.iterdir():
        owner = owner_of(path.name, stem)
        if owner is not None and owner_is_gone(*owner):
            found.append(path)
    return sorted(found)


@contextlib.contextmanager
def exclusive(lock_path: Path, *, busy: str) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_path`` for the block, or refuse at once.

    The lock file records its holder, so the refusal names it. The kernel drops
    the lock when the holder dies, however it dies: a killed owner never blocks.

    Raises:
        TrajpredError: ``busy`` plus the holder, when another process holds it.
    """
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown process"
            raise TrajpredError(f"{busy} (held by {holder}, lock {lock_path})") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        try:
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fcntl.flock(fh, fcntl.LOCK_UN)


def exit_with_parent(parent_pid: int) -> None:
    """Pool-worker initializer: end this worker when ``parent_pid`` dies, even by ``kill -9``.

    Linux delivers SIGKILL on the parent's death (prctl); elsewhere a daemon
    thread polls the parent. Either way an orphaned worker does not keep a core
    busy preprocessing for nobody.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        armed = False
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    if armed:
        return

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
