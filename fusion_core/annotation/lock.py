"""The lock of a frame's review: one session writes it, any other reads it.

The lock file (``review/NNNNNN.lock``, JSON) names its holder: user, host, pid, since when,
and a token unique to the session. It is created with its content in one step (a temp file
hard-linked to the lock path, which fails if the lock exists), so it is never seen half written.
A lock whose holder ran on this host and whose process is gone is stale and taken over without
asking; any other lock is only taken over on request. A session checks before each save that
the lock is still its own (another may have taken it over).
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import uuid
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

from fusion_core.errors import OutputFileError


@dataclass(frozen=True, slots=True)
class LockHolder:
    """Who holds a lock: ``user``, ``host``, ``pid``, ``time`` (ISO 8601, UTC) and the
    session's ``token``."""

    user: str
    host: str
    pid: int
    time: str
    token: str

    def describe(self) -> str:
        return f"{self.user} on {self.host} (pid {self.pid}) since {self.time}"

    def is_stale(self) -> bool:
        """Whether the holder ran on this host and its process has ended."""
        if self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # alive, another user's
            return False
        return False


class FrameLock:
    """The lock at ``path``, for a session of ``user``."""

    def __init__(self, path: Path, user: str):
        self.path = Path(path)
        self.me = LockHolder(
            user,
            socket.gethostname(),
            os.getpid(),
            datetime.now(UTC).isoformat(timespec="seconds"),
            uuid.uuid4().hex,
        )

    def acquire(self, take_over: bool = False) -> LockHolder | None:
        """Take the lock: None when this session holds it now, else the other holder (who
        keeps it). A stale lock is taken over; a live one only with ``take_over``."""
        if self._create():
            return None
        holder = self.holder()
        if holder is None:  # released in between
            return None if self._create() else self.holder()
        if take_over or holder.is_stale():
            self._write(replace_existing=True)
            return None
        return holder

    def holder(self) -> LockHolder | None:
        """Who holds the lock now (None when nobody does). An unreadable lock file counts as
        held by an unknown session."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        try:
            return LockHolder(**json.loads(text))
        except (ValueError, TypeError):
            return LockHolder("unknown", "unknown", -1, "unknown", "")

    def holds(self) -> bool:
        """Whether this session holds the lock."""
        return self.holder() == self.me

    def release(self) -> None:
        """Give the lock up, if this session holds it."""
        if self.holds():
            self.path.unlink(missing_ok=True)

    def _create(self) -> bool:
        """Create the lock holding our name; False when it exists."""
        return self._write(replace_existing=False)

    def _write(self, replace_existing: bool) -> bool:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.")
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                json.dump(asdict(self.me), handle)
                handle.flush()
                os.fsync(handle.fileno())
        except OSError as error:
            raise OutputFileError(self.path, f"cannot write the lock ({error})") from None
        try:
            if replace_existing:
                os.replace(tmp, self.path)
                return True
            os.link(tmp, self.path)
            return True
        except FileExistsError:
            return False
        finally:
            Path(tmp).unlink(missing_ok=True)
