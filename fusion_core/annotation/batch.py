"""Several frames' review files written as one: after any failure or crash, all or none.

:func:`commit` stages every frame's new file in ``review/.batch-HOST-PID-TOKEN/NNNNNN.json``
(each written and fsynced), then writes the batch's commit record, that folder's name with
``.json``, atomically — the one step that commits the batch — then renames each staged file
over its frame's file and removes the folder and the record. A writer that dies before the
record exists leaves staged files no reader takes: the batch is rolled back, and the next
session of any frame removes them. One that dies after leaves a committed batch, which every
reader already sees whole (:func:`current`) and the next session of each frame completes
(:func:`settle`). The writer holds every frame's lock throughout, so no two batches stage one
frame at a time.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import stat
from contextlib import suppress
from pathlib import Path

from fusion_core.errors import OutputFileError
from fusion_core.io_utils import atomic_write_text

_PREFIX = ".batch-"


def commit(files: dict[Path, str]) -> None:
    """Write ``files`` (review file path → its new text; all in one folder) as one batch.

    Raises :class:`OutputFileError` naming the file that failed and saying which way the batch
    went: nothing written (rolled back), or committed and to be completed when each frame's
    review is next opened.
    """
    if not files:
        return
    folder = next(iter(files)).parent
    token = f"{socket.gethostname()}-{os.getpid()}-{secrets.token_hex(4)}"
    staged_dir, record = folder / f"{_PREFIX}{token}", folder / f"{_PREFIX}{token}.json"
    try:
        for path, text in files.items():
            atomic_write_text(staged_dir / path.name, text)
            with suppress(FileNotFoundError):  # a file replaced keeps its mode
                os.chmod(staged_dir / path.name, stat.S_IMODE(path.stat().st_mode))
        _fsync_folder(staged_dir)
        atomic_write_text(record, json.dumps({"frames": sorted(p.stem for p in files)}) + "\n")
    except (OSError, OutputFileError) as error:
        shutil.rmtree(staged_dir, ignore_errors=True)
        where = getattr(error, "path", staged_dir)
        problem = getattr(error, "problem", None) or error.strerror or str(error)
        raise OutputFileError(where, f"{problem}; nothing was applied") from None
    path = folder
    try:
        _fsync_folder(folder)  # the record is durable before any file is replaced
        for path in files:
            os.replace(staged_dir / path.name, path)
    except (OSError, OutputFileError) as error:
        raise OutputFileError(
            path,
            f"cannot put it in place ({getattr(error, 'problem', None) or error}); the batch is "
            f"committed ({record}) and is completed when the frame's review is next opened",
        ) from None
    _remove_if_done(staged_dir, record)


def current(path: Path) -> Path:
    """The file that holds the review ``path`` as it stands: the staged file of a committed
    batch not yet put in place, else ``path`` itself."""
    for staged in path.parent.glob(f"{_PREFIX}*/{path.name}"):
        if staged.parent.with_name(f"{staged.parent.name}.json").is_file():
            return staged
    return path


def settle(path: Path) -> None:
    """Complete what batches left of the review ``path``, holding its lock: a committed batch's
    staged file is put in place; an uncommitted batch whose writer (its folder names the host and
    pid) has died is removed whole."""
    for staged_dir in path.parent.glob(f"{_PREFIX}*"):
        record = staged_dir.with_name(f"{staged_dir.name}.json")
        if not staged_dir.is_dir():
            if staged_dir.suffix == ".json" and not staged_dir.with_suffix("").exists():
                staged_dir.unlink(missing_ok=True)  # a record whose batch is all in place
            continue
        if record.is_file():
            if (staged_dir / path.name).is_file():
                os.replace(staged_dir / path.name, path)
            _remove_if_done(staged_dir, record)
        elif not _writer_alive(staged_dir.name):
            shutil.rmtree(staged_dir, ignore_errors=True)
            for leftover in path.parent.glob(f".{record.name}.*.tmp"):  # the record, cut off
                leftover.unlink(missing_ok=True)


def _writer_alive(name: str) -> bool:
    """Whether the writer of the batch folder ``name`` may still be at work (it is, or it ran on
    another host, or the name is not ours)."""
    try:
        host, pid, _ = name.removeprefix(_PREFIX).rsplit("-", 2)
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return host != socket.gethostname()
    except (ValueError, OSError):  # alive, another user's; or another name
        return True
    return True


def _remove_if_done(staged_dir: Path, record: Path) -> None:
    """Remove a batch's folder and commit record once no staged file is left in it."""
    try:
        staged_dir.rmdir()
    except FileNotFoundError:
        pass
    except OSError:  # other frames' files not yet in place
        return
    record.unlink(missing_ok=True)


def _fsync_folder(folder: Path) -> None:
    """Make the names created in ``folder`` durable (the files' data is fsynced already)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
