"""Atomic file writes (a temp file in the target's folder, then ``os.replace``), folders put in
place whole (:func:`atomic_folder`), and reading the JSON object files we write.

A write goes where a plain ``open(path, "w")`` would write: through symbolic links to the file
they name, in place into a FIFO or a character device (``/dev/stdout``, a terminal), and with
the mode ``open`` would give (an existing file keeps its mode, a new one gets 0666 less the
umask). Only a regular file is replaced atomically; a directory, socket or block device at the
destination is refused, never replaced.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fusion_core.errors import InputFileError, OutputFileError

#: the folder of a process's open file descriptors (what /dev/stdout and /dev/fd/N link to)
_DESCRIPTOR_FOLDER = re.compile(r"/proc/(self|\d+)/fd")
_NEW_FILE_MODE = 0o666  # less the umask, as open() creates files
_SYMLINK_LIMIT = 40


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one.

    A symbolic link is followed (its target is replaced, the link stays); a FIFO, a character
    device or an open descriptor (``/dev/stdout``) is written in place, as it cannot be replaced.
    Raises :class:`OutputFileError` naming ``path`` when it cannot be written, or when a
    directory, socket or block device stands there.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputFileError(
            path, f"cannot create its folder {error.filename} ({error.strerror or error})"
        ) from None
    try:
        existing = path.stat()
    except FileNotFoundError:
        existing = None
    except OSError as error:
        raise _write_error(path, error) from None
    if existing is not None and (not stat.S_ISREG(existing.st_mode) or _names_descriptor(path)):
        _write_in_place(path, existing, data)
    else:
        target = Path(os.path.realpath(path))
        mode = None if existing is None else stat.S_IMODE(existing.st_mode)
        _replace_atomically(path, target, data, mode)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically. A lone surrogate (what Python makes of
    bytes that are not UTF-8, e.g. in ``$USER``), which UTF-8 cannot hold, is written as its
    escape ``\\udcff``."""
    return atomic_write_bytes(path, text.encode("utf-8", errors="backslashreplace"))


@contextmanager
def atomic_folder(target: str | Path) -> Iterator[Path]:
    """A new temp folder beside ``target`` for the ``with`` block to fill; when the block ends
    without error it is renamed to ``target``, replacing whatever ``target`` held entirely, so
    that readers see the old folder or the whole new one, never a mix (an old folder is renamed
    aside first and removed after: a crash between the two renames leaves it beside, as
    ``.NAME.RANDOM.old``, and no ``target``). When the block raises, the temp folder is removed
    and ``target`` is untouched. :class:`OutputFileError` naming ``target`` when it cannot be."""
    target = Path(target)
    staged = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
    try:
        staged.mkdir(parents=True)
    except OSError as error:
        raise _write_error(target, error) from None
    old = target.parent / f".{target.name}.{secrets.token_hex(4)}.old"
    try:
        yield staged
        if target.is_symlink() or target.exists():
            if not target.is_dir() or target.is_symlink():
                raise OutputFileError(target, "is not a folder: it is not replaced")
            os.rename(target, old)
        os.rename(staged, target)
    except BaseException as error:
        if old.exists() and not target.exists():  # the new one could not take its place
            os.rename(old, target)
        shutil.rmtree(staged, ignore_errors=True)
        if isinstance(error, OSError):
            raise _write_error(target, error) from None
        raise
    shutil.rmtree(old, ignore_errors=True)


def _replace_atomically(path: Path, target: Path, data: bytes, mode: int | None) -> None:
    """``data`` into a temp file beside ``target``, then renamed over it; ``mode`` that of the
    file replaced (None: a new file, 0666 less the umask)."""
    fd, tmp = _create_temp_file(path, target)
    try:
        with os.fdopen(fd, "wb") as handle:
            if mode is not None:
                os.fchmod(handle.fileno(), mode)
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException as error:
        tmp.unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise _write_error(path, error) from None
        raise


def _create_temp_file(path: Path, target: Path) -> tuple[int, Path]:
    """A new, empty ``.NAME.RANDOM.tmp`` beside ``target``, open for writing, created as
    ``open`` creates a file (so that the umask applies), and its descriptor."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, flags, _NEW_FILE_MODE), tmp
        except FileExistsError:
            continue
        except OSError as error:
            raise _write_error(path, error) from None
    raise OutputFileError(path, f"cannot create a temp file in {target.parent}")


def _write_in_place(path: Path, existing: os.stat_result, data: bytes) -> None:
    """``data`` written into the FIFO, character device or descriptor at ``path``."""
    kind = existing.st_mode
    if not (stat.S_ISREG(kind) or stat.S_ISFIFO(kind) or stat.S_ISCHR(kind)):
        raise OutputFileError(path, f"is a {_kind_name(kind)}, not a file: it is not replaced")
    try:
        with open(path, "wb") as handle:
            handle.write(data)
    except OSError as error:
        raise _write_error(path, error) from None


def _names_descriptor(path: Path) -> bool:
    """Whether ``path`` leads, through symbolic links, to a process's open file descriptor
    (``/dev/stdout``, ``/dev/fd/1``): replacing the file behind it would lose what the
    descriptor's holder writes."""
    current = Path(os.path.abspath(path))
    for _ in range(_SYMLINK_LIMIT):
        if _DESCRIPTOR_FOLDER.fullmatch(os.path.realpath(current.parent)):
            return True
        if not current.is_symlink():
            return False
        current = Path(os.path.abspath(current.parent / os.readlink(current)))
    return False


def _kind_name(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "directory"
    if stat.S_ISSOCK(mode):
        return "socket"
    if stat.S_ISBLK(mode):
        return "block device"
    return "special file"


def _write_error(path: Path, error: OSError) -> OutputFileError:
    return OutputFileError(path, f"cannot write the file ({error.strerror or error})")


def read_json_object(path: str | Path, error: type[InputFileError] = InputFileError) -> dict:
    """The JSON object in the UTF-8 file ``path`` (a byte order mark is skipped); ``error`` (an
    :class:`InputFileError`) naming the file, and the line for bad JSON, when it cannot be read,
    nests deeper than Python's recursion limit, or holds no object."""
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError) as reason:
        raise error(path, f"cannot read it: {reason}") from None
    except json.JSONDecodeError as reason:
        raise error(path, f"not JSON: {reason.msg}", line=reason.lineno) from None
    except RecursionError:
        raise error(path, "not JSON we read: nested too deep") from None
    if not isinstance(document, dict):
        raise error(path, f"expected a JSON object, found a {type(document).__name__}")
    return document
