"""Atomic file writes (a temp file in the target's folder, then ``os.replace``), and reading
the JSON object files we write."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from fusion_core.errors import InputFileError, OutputFileError


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one.

    Raises :class:`OutputFileError` naming ``path`` when it cannot be written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputFileError(
            path, f"cannot create its folder {error.filename} ({error.strerror or error})"
        ) from None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise _write_error(path, error) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise _write_error(path, error) from None
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _write_error(path: Path, error: OSError) -> OutputFileError:
    return OutputFileError(path, f"cannot write the file ({error.strerror or error})")


def read_json_object(path: str | Path, error: type[InputFileError] = InputFileError) -> dict:
    """The JSON object in the file ``path``; ``error`` (an :class:`InputFileError`) naming the
    file, and the line for bad JSON, when it cannot be read or holds no object."""
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as reason:
        raise error(path, f"cannot read it: {reason}") from None
    except json.JSONDecodeError as reason:
        raise error(path, f"not JSON: {reason.msg}", line=reason.lineno) from None
    if not isinstance(document, dict):
        raise error(path, f"expected a JSON object, found a {type(document).__name__}")
    return document
