"""Find the sample pack (KITTI frames in ``kitti/``, ONNX models in ``models/``).

Resolution order of :func:`sample_root`:

1. the folder in ``$FUSION_REVIEW_DATA``;
2. ``../shared`` next to the project root, when it exists;
3. a cache folder (``$XDG_CACHE_HOME/fusion-review``, else ``~/.cache/fusion-review``) filled
   from the public sources in ``resources/sample_manifest.csv``, every file checked against the
   manifest's size and sha256. A file that fails the check is deleted and reported with
   :class:`~fusion_core.errors.ChecksumError`.
"""

from __future__ import annotations

import csv
import hashlib
import os
import sys
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from tqdm import tqdm

from fusion_core.errors import ChecksumError, DatasetError
from fusion_core.kitti import KittiDataset

PROJECT_ROOT = Path(__file__).resolve().parents[1]
MANIFEST_PATH = PROJECT_ROOT / "resources" / "sample_manifest.csv"
DATA_ENV = "FUSION_REVIEW_DATA"

#: ``fetch(url, destination, progress)`` writes the URL's bytes to ``destination`` and calls
#: ``progress(byte_count)`` as they arrive.
Fetch = Callable[[str, Path, Callable[[int], object]], None]


@dataclass(frozen=True, slots=True)
class ManifestEntry:
    """One sample file: path relative to the pack, size in bytes, sha256, public source URL.

    ``crlf``: the source stores the (text) file with CRLF line ends; the pack's copy has LF.
    ``url`` is empty where no public source holds the same bytes.
    """

    path: str
    size: int
    sha256: str
    url: str
    crlf: bool = False


def read_manifest(path: str | Path = MANIFEST_PATH) -> list[ManifestEntry]:
    """The entries of a sample manifest CSV (path, bytes, sha256, url, line_ends)."""
    with open(path, newline="", encoding="utf-8") as handle:
        return [
            ManifestEntry(
                row["path"],
                int(row["bytes"]),
                row["sha256"],
                row["url"],
                row["line_ends"] == "crlf",
            )
            for row in csv.DictReader(handle)
        ]


def sha256_of(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def verify_file(path: str | Path, size: int, sha256: str) -> Path:
    """Check a file's size and sha256; :class:`ChecksumError` naming the file if they differ."""
    path = Path(path)
    if not path.is_file():
        raise ChecksumError(path, "missing sample file")
    actual_size = path.stat().st_size
    if actual_size != size:
        raise ChecksumError(path, f"expected {size} bytes, got {actual_size}")
    actual = sha256_of(path)
    if actual != sha256:
        raise ChecksumError(path, f"sha256 {actual} does not match the manifest's {sha256}")
    return path


def cache_dir() -> Path:
    """Where downloaded samples go: ``$XDG_CACHE_HOME/fusion-review`` or ``~/.cache/...``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "fusion-review"


def urllib_fetch(url: str, destination: Path, progress: Callable[[int], object]) -> None:
    """Download ``url`` to ``destination`` with urllib (the default :data:`Fetch`)."""
    try:
        with urllib.request.urlopen(url, timeout=60) as response, open(destination, "wb") as out:
            while chunk := response.read(1 << 16):
                out.write(chunk)
                progress(len(chunk))
    except (urllib.error.URLError, TimeoutError) as exc:
        raise DatasetError(
            f"{url}: download failed ({exc}); set {DATA_ENV} to a local copy of the sample pack"
        ) from None


def fill_cache(
    root: Path, entries: list[ManifestEntry], fetch: Fetch = urllib_fetch, show_progress=True
) -> Path:
    """Make ``root`` hold every downloadable manifest file, verified; returns ``root``.

    Files already there and intact are kept; others are fetched, converted to LF line ends
    where the manifest says the source uses CRLF, and verified. A file that fails is deleted
    and raises :class:`ChecksumError`. Entries without a URL are skipped with a warning.
    """
    todo = []
    for entry in entries:
        target = root / entry.path
        if not entry.url:
            if not target.is_file():
                print(f"fusion-review: warning: no public source for {entry.path}", file=sys.stderr)
            continue
        try:
            verify_file(target, entry.size, entry.sha256)
        except ChecksumError:
            todo.append(entry)
    with tqdm(
        total=sum(e.size for e in todo),
        unit="B",
        unit_scale=True,
        disable=not show_progress,
        desc="sample pack",
    ) as bar:
        for entry in todo:
            _download(root / entry.path, entry, fetch, bar.update)
    return root


def _download(target: Path, entry: ManifestEntry, fetch: Fetch, progress) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.part")
    try:
        fetch(entry.url, partial, progress)
        if entry.crlf:
            partial.write_bytes(partial.read_bytes().replace(b"\r\n", b"\n"))
        verify_file(partial, entry.size, entry.sha256)
    except ChecksumError as error:
        partial.unlink(missing_ok=True)
        raise ChecksumError(
            target, f"download from {entry.url} is corrupt: {error.problem}"
        ) from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, target)


def sample_root(fetch: Fetch = urllib_fetch) -> Path:
    """The sample pack folder (``kitti/``, ``models/``), found as the module docstring says.

    ``fetch`` downloads one file when the cache must be filled (see :data:`Fetch`).
    """
    return local_sample_root() or _filled_cache(cache_dir(), fetch)


def local_sample_root() -> Path | None:
    """The sample pack when it is on this machine (rules 1 and 2 of the module docstring),
    without downloading anything; None when it is not."""
    if os.environ.get(DATA_ENV):
        root = Path(os.environ[DATA_ENV])
        if not root.is_dir():
            raise DatasetError(f"{root}: ${DATA_ENV} names no folder")
        return root
    shared = PROJECT_ROOT.parent / "shared"
    return shared if shared.is_dir() else None


@cache
def _filled_cache(root: Path, fetch: Fetch) -> Path:
    """The download cache, checked (and filled) once per process."""
    return fill_cache(root, read_manifest(), fetch)


def sample_dataset(split: str | Path | None = None) -> KittiDataset:
    """The sample KITTI frames (``sample_root()/"kitti"``), optionally restricted to a split."""
    return KittiDataset(sample_root() / "kitti", split=split)
