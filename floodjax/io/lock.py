"""A lock on an output directory, so that two processes never write the same results.

:func:`lock_directory` creates ``<directory>/floodjax.lock``: a JSON file with the owner's
process id, host name, process start time, start time of the lock and command line. It
is created complete and atomically (written to a temporary file, ``fsync``-ed, then
hard-linked to its name, which fails if the name exists), so a reader never sees a
half-written lock.

**Policy: a second process refuses (by default) or waits.** With ``wait=0`` (the
default) a directory locked by a live process raises :class:`LockError` at once, naming
the owner; with ``wait=SECONDS`` the caller polls until the lock is released or the
time is up (``wait=math.inf``: until released). Nothing is ever computed twice: the
second process either stops before it starts or resumes after the first has finished
(a resumable scan then finds every chunk done).

**Stale locks** are taken over with a ``RuntimeWarning`` saying whose lock it was:

- on the same host, when the owner's process no longer exists (killed with ``kill -9``,
  a crash, a power loss), or when its process id now belongs to another process (the
  process start time recorded in the lock differs, Linux ``/proc``);
- on another host (a shared file system), when the lock has not been refreshed for
  `stale_after` seconds (default :data:`STALE_AFTER_S`, 6 hours): the holder refreshes
  the lock's modification time with :meth:`DirectoryLock.refresh` (the scan driver does
  so after every chunk), so only a lock whose owner stopped long ago is stale;
- a lock file that cannot be read (damaged by something other than floodjax) is stale.

The take-over renames the stale file away and checks that the file moved is the one
judged stale before removing it, so two processes racing for a stale lock do not both
win.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sys
import time
import uuid
import warnings
from pathlib import Path
from typing import Optional, Union

__all__ = ["DirectoryLock", "LOCK_NAME", "LockError", "STALE_AFTER_S", "lock_directory"]

#: the lock file's name inside the locked directory
LOCK_NAME = "floodjax.lock"
#: seconds without a refresh after which a lock held on another host is stale
STALE_AFTER_S = 6 * 3600.0
#: seconds between two looks at a lock while waiting for it
POLL_S = 0.2


class LockError(RuntimeError):
    """The directory is locked by another live process (the message names it).

    ``path`` holds the lock file and ``owner`` its content (a dict, possibly empty)."""

    def __init__(self, path, owner: dict, problem: str):
        self.path = Path(path)
        self.owner = owner
        super().__init__(problem)


def _proc_start(pid: int) -> Optional[str]:
    """The start time of process `pid` in clock ticks since boot (Linux), else None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) may hold spaces and parentheses: split after the last ')'
    fields = stat.rpartition(")")[2].split()
    return fields[19] if len(fields) > 19 else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    except OSError:
        return False
    return True


def _describe(owner: dict) -> str:
    if not owner:
        return "an unreadable lock"
    cmd = " ".join(owner.get("command") or [])[:120]
    return (f"process {owner.get('pid')} on host {owner.get('host')!r}, started {owner.get('started')}"
            + (f" ({cmd})" if cmd else ""))


def _read(path: Path) -> Optional[dict]:
    """The lock's content; None when there is no lock; {} when it cannot be read."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        obj = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return obj if isinstance(obj, dict) and isinstance(obj.get("token"), str) else {}


def _stale_reason(path: Path, owner: dict, stale_after: float) -> Optional[str]:
    """Why the lock `owner` (read from `path`) is stale, or None if its owner may be alive."""
    if not owner:
        return "the lock file is damaged or foreign"
    pid, host = owner.get("pid"), owner.get("host")
    if host == socket.gethostname() and isinstance(pid, int):
        if not _alive(pid):
            return f"process {pid} no longer exists"
        start = owner.get("pid_start")
        now = _proc_start(pid)
        if start is not None and now is not None and start != now:
            return f"process id {pid} now belongs to another process"
        return None
    try:
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return None
    if age > stale_after:
        return f"it was last refreshed {age / 3600:.1f} h ago (more than {stale_after / 3600:.3g} h) on host {host!r}"
    return None


class DirectoryLock:
    """A held lock on a directory (from :func:`lock_directory`); a context manager.

    ``path``: the lock file; ``token``: this holder's identity in it."""

    def __init__(self, path: Path, token: str):
        self.path = path
        self.token = token

    def held(self) -> bool:
        """Whether the lock file on disk is still this holder's."""
        owner = _read(self.path)
        return bool(owner) and owner.get("token") == self.token

    def refresh(self) -> None:
        """Touch the lock file (its age is the heartbeat seen from other hosts)."""
        try:
            os.utime(self.path)
        except OSError:
            pass

    def release(self) -> None:
        """Remove the lock file if it is still this holder's (safe to call twice)."""
        if self.held():
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def __enter__(self) -> "DirectoryLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _create(path: Path, content: dict) -> bool:
    """Create the lock file with `content`, complete, if there is none; False if there is."""
    tmp = path.with_name(f".{path.name}.{content['token']}.tmp")
    data = json.dumps(content, indent=1).encode()
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    try:
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    except OSError:  # a file system without hard links: exclusive create instead
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        return True
    finally:
        try:
            tmp.unlink()
        except OSError:
            pass


def _take_over(path: Path, owner: dict, reason: str) -> None:
    """Move the stale lock `owner` out of the way (only if it is still that one)."""
    moved = path.with_name(f".{path.name}.stale.{uuid.uuid4().hex}")
    try:
        os.rename(path, moved)
    except FileNotFoundError:
        return
    now = _read(moved)
    if (now or {}).get("token") != (owner or {}).get("token"):
        # someone replaced the stale lock in between: put theirs back (if the name is free)
        try:
            os.link(moved, path)
        except OSError:
            pass
    else:
        warnings.warn(f"{path.parent}: taking over the stale lock of {_describe(owner)}: {reason}",
                      RuntimeWarning, stacklevel=4)
    try:
        moved.unlink()
    except OSError:
        pass


def lock_directory(
    directory: Union[str, Path],
    *,
    wait: float = 0.0,
    stale_after: float = STALE_AFTER_S,
) -> DirectoryLock:
    """Lock `directory` (created if missing) for this process: see the module docstring.

    **Arguments**

    - `directory`: the output directory.
    - `wait`: seconds to wait for a lock held by a live process (0: refuse at once;
      ``math.inf``: wait until it is released).
    - `stale_after`: seconds without a refresh after which a lock held on another host
      is stale (default 6 h).

    **Returns** the held :class:`DirectoryLock` (release it, or use ``with``).

    **Raises** :class:`LockError` naming the owner when a live process holds the lock
    (after `wait` seconds); ``ValueError`` for a negative or NaN `wait` or a
    non-positive `stale_after`; :class:`~floodjax.io.WriteError` (an ``OSError``) when
    the directory cannot be created or written.
    """
    if isinstance(wait, bool) or not isinstance(wait, (int, float)) or math.isnan(wait) or wait < 0:
        raise ValueError(f"wait must be a number of seconds >= 0 (math.inf: no limit), got {wait!r}")
    if (isinstance(stale_after, bool) or not isinstance(stale_after, (int, float))
            or not stale_after > 0 or math.isnan(stale_after)):
        raise ValueError(f"stale_after must be a number of seconds > 0, got {stale_after!r}")
    from .npz import WriteError

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise WriteError(e.errno, f"cannot create the output directory {directory} ({e.strerror or e})") from e
    path = directory / LOCK_NAME
    content = {
        "format": "floodjax.lock",
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "pid_start": _proc_start(os.getpid()),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "command": list(sys.argv),
        "token": uuid.uuid4().hex,
    }
    deadline = time.monotonic() + wait
    told = False
    while True:
        try:
            if _create(path, content):
                return DirectoryLock(path, content["token"])
        except OSError as e:
            raise WriteError(e.errno, f"cannot create the lock file {path} ({e.strerror or e})") from e
        owner = _read(path)
        if owner is None:  # released in between
            continue
        reason = _stale_reason(path, owner, stale_after)
        if reason is not None:
            _take_over(path, owner, reason)
            continue
        if time.monotonic() >= deadline:
            waited = f" after waiting {wait:g} s" if wait > 0 else ""
            raise LockError(
                path, owner,
                f"{directory} is in use by {_describe(owner)} (lock file {path}){waited}; wait for it to finish "
                "(or give a wait time), or use another output directory. If that process is gone, the lock is "
                "taken over automatically",
            )
        if not told:
            print(f"floodjax: waiting for {directory}, in use by {_describe(owner)}", file=sys.stderr, flush=True)
            told = True
        time.sleep(min(POLL_S, max(0.0, deadline - time.monotonic())))
