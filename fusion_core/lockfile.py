"""Lock files: one holder writes what a lock guards, any other reads it, waits or is refused.

A lock file (JSON) names its holder: user, host, pid, since when, its command line, what it
does (``purpose``, which a second writer compares with its own) and a token unique to the
holder. It is created with its content in one step (a temp file hard-linked to the lock path,
which fails if the lock exists), so it is never seen half written, with the mode of any new file
(0666 less the umask: a group-shared folder's colleagues read who holds it). A lock whose holder
ran on this host and whose process is gone is stale and taken over without asking; any other
lock is only taken over on request. A take-over, and a release, happen under an exclusive
``flock`` of the lock's folder (on NFS, of a guard file ``.lock-guard`` beside the locks), which
the kernel drops when its process dies: of several processes taking over one stale lock at
once, exactly one wins, and the others see it as the live holder. Its users: a frame's review
(``review/NNNNNN.lock``, checked by the session before each save: another may have taken it
over) and a run or report folder as a whole (``run.lock``, held by one ``fusion-review run`` or
``report`` at a time).
"""

from __future__ import annotations

import fcntl
import getpass
import json
import os
import secrets
import shlex
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

from fusion_core.errors import FolderInUseError, OutputFileError


@dataclass(frozen=True, slots=True)
class LockHolder:
    """Who holds a lock: ``user``, ``host``, ``pid``, ``time`` (ISO 8601, UTC), the holder's
    ``token``, its ``command`` line and its ``purpose`` (what it does; empty when the lock's
    users need not compare it)."""

    user: str
    host: str
    pid: int
    time: str
    token: str
    command: str = ""
    purpose: str = ""

    def describe(self) -> str:
        if self.pid == UNKNOWN.pid:
            return "an unknown holder (the lock file cannot be read)"
        command = f", running `{self.command}`" if self.command else ""
        return f"{self.user} on {self.host} (pid {self.pid}) since {self.time}{command}"

    def is_stale(self) -> bool:
        """Whether the holder ran on this host and its process has ended (its pid is free, or
        now another process's, one started after the lock was taken)."""
        if self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # alive, another user's
            pass
        started = _process_start(self.pid)
        try:
            taken = datetime.fromisoformat(self.time).timestamp()
        except ValueError:
            return False
        return started is not None and started > taken + 1.0  # the time is to the second


#: the file beside the locks whose ``flock`` guards their take-overs and releases where the
#: folder itself cannot be locked
GUARD = ".lock-guard"
#: the holder of a lock file that cannot be read or parsed
UNKNOWN = LockHolder("unknown", "unknown", -1, "unknown", "")
NEW_FILE_MODE = 0o666


class LockFile:
    """The lock at ``path``, for a holder ``user`` running ``command`` to do ``purpose``."""

    #: the holder this lock replaced on its last take-over (None: it was free, or not taken)
    replaced: LockHolder | None

    def __init__(self, path: Path, user: str, command: str = "", purpose: str = ""):
        self.replaced = None
        self.path = Path(path)
        self.me = LockHolder(
            user,
            socket.gethostname(),
            os.getpid(),
            datetime.now(UTC).isoformat(timespec="seconds"),
            uuid.uuid4().hex,
            command,
            purpose,
        )

    def acquire(self, take_over: bool = False) -> LockHolder | None:
        """Take the lock: None when this holder holds it now, else the other holder (who
        keeps it). A stale lock is taken over; a live one only with ``take_over``
        (:attr:`replaced` then names the holder replaced)."""
        self.replaced = None
        if self._create():
            return None
        with self._folder_locked():
            # decided again under the folder's lock: another taker may have won meanwhile
            holder = self.holder()
            if holder is None:  # released in between
                return None if self._create() else self.holder()
            if holder == self.me:
                return None
            if take_over or holder.is_stale():
                self._write(replace_existing=True)
                self.replaced = holder
                # where no flock guards it, of two takers the last to write holds it
                return None if self.holds() else self.holder()
            return holder

    def holder(self) -> LockHolder | None:
        """Who holds the lock now (None when nobody does). An unreadable lock file counts as
        held by an unknown holder."""
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError:  # another user's, not readable by us
            return UNKNOWN
        try:
            return LockHolder(**json.loads(data))
        except (ValueError, TypeError, RecursionError):
            return UNKNOWN

    def holds(self) -> bool:
        """Whether this holder holds the lock."""
        return self.holder() == self.me

    def release(self) -> None:
        """Give the lock up, if this holder holds it."""
        if not self.holds():
            return
        with self._folder_locked():
            if self.holds():  # not taken over since
                self.path.unlink(missing_ok=True)

    @contextmanager
    def _folder_locked(self) -> Iterator[None]:
        """An exclusive ``flock`` for a take-over or a release: of the lock's folder, or where
        the file system cannot lock a folder (NFS), of its :data:`GUARD` file. It waits for
        another process's and is dropped by the kernel if this process dies; where neither can
        be locked, the step goes unguarded."""
        try:
            folder = os.open(self.path.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError as error:
            raise OutputFileError(self.path, f"cannot lock its folder ({error})") from None
        descriptors = [folder]
        try:
            if not _flock(folder):
                guard = _open_guard(self.path.parent / GUARD)
                if guard is not None:
                    descriptors.append(guard)
                    _flock(guard)
            yield
        finally:
            for fd in descriptors:
                os.close(fd)  # drops the flock

    def _create(self) -> bool:
        """Create the lock holding our name; False when it exists."""
        return self._write(replace_existing=False)

    def _write(self, replace_existing: bool) -> bool:
        tmp = self.path.parent / f".{self.path.name}.{secrets.token_hex(4)}.tmp"
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(tmp, flags, NEW_FILE_MODE)  # less the umask, as open() creates files
        except OSError as error:
            raise OutputFileError(self.path, f"cannot write the lock ({error})") from None
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                json.dump(asdict(self.me), handle)
                handle.flush()
                os.fsync(handle.fileno())
        except OSError as error:
            tmp.unlink(missing_ok=True)
            raise OutputFileError(self.path, f"cannot write the lock ({error})") from None
        try:
            if replace_existing:
                os.replace(tmp, self.path)
                return True
            os.link(tmp, self.path)
            return True
        except FileExistsError:
            return False
        except OSError as error:
            raise OutputFileError(self.path, f"cannot write the lock ({error})") from None
        finally:
            tmp.unlink(missing_ok=True)


@contextmanager
def folder_lock(
    path: Path,
    purpose: str,
    what: str,
    on_wait: Callable[[LockHolder], None] | None = None,
    poll_s: float = 0.5,
) -> Iterator[LockFile]:
    """Hold the lock ``path`` of a folder while the ``with`` block writes it.

    A live holder with the same ``purpose`` (the same setup: its writes are ours) is waited
    for, ``on_wait`` told once; one with another purpose is refused with
    :class:`FolderInUseError` (``what`` names the folder's kind in its message). A stale lock
    is taken over.
    """
    command = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    lock = LockFile(path, _user(), command, purpose)
    while (holder := lock.acquire()) is not None:
        if holder.purpose != purpose:
            raise FolderInUseError(
                path,
                f"{what} is being written by {holder.describe()} with another setup; wait for "
                "it to end or choose another folder",
            )
        if on_wait is not None:
            on_wait(holder)
            on_wait = None
        time.sleep(poll_s)
    try:
        yield lock
    finally:
        lock.release()


def _flock(fd: int) -> bool:
    """Lock ``fd`` exclusively (waiting for another holder); False where its file system cannot."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:
        return False
    return True


def _open_guard(path: Path) -> int | None:
    """The guard file ``path``, open for writing (made as a new file is) or, where another user
    made it, for reading; None when it cannot be opened."""
    cloexec = getattr(os, "O_CLOEXEC", 0)
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | cloexec, NEW_FILE_MODE)
    except PermissionError:
        with suppress(OSError):
            return os.open(path, os.O_RDONLY | cloexec)
    except OSError:
        pass
    return None


def _process_start(pid: int) -> float | None:
    """When process ``pid`` started (Unix time), where ``/proc`` tells (Linux), else None."""
    try:
        # the fields after the command's closing parenthesis start at the third: the start
        # time, in clock ticks since boot, is the 22nd
        ticks = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])
        boot = next(
            float(line.split()[1])
            for line in Path("/proc/stat").read_text().splitlines()
            if line.startswith("btime ")
        )
    except (OSError, IndexError, ValueError, StopIteration):
        return None
    return boot + ticks / os.sysconf("SC_CLK_TCK")


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no name for this uid (a container)
        return str(os.getuid())
