"""Sample pack resolution, the manifest, and the checksum checks of the download cache."""

from __future__ import annotations

import shutil

import pytest

from fusion_core import samples
from fusion_core.errors import ChecksumError, DatasetError
from fusion_core.samples import (
    ManifestEntry,
    fill_cache,
    read_manifest,
    sample_dataset,
    sample_root,
    verify_file,
)


@pytest.fixture(scope="module")
def manifest():
    return read_manifest()


def copying_fetch(shared_root, entries, corrupt=()):
    """A fake download serving the entries' files from ``shared_root`` (CRLF where the real
    source has CRLF), flipping a byte of the files named in ``corrupt``; records the paths."""
    by_url = {e.url: e for e in entries}
    fetched = []

    def fetch(url, destination, progress):
        entry = by_url[url]
        data = (shared_root / entry.path).read_bytes()
        if entry.crlf:
            data = data.replace(b"\n", b"\r\n")
        if entry.path in corrupt:
            data = bytes([data[0] ^ 1]) + data[1:]
        destination.write_bytes(data)
        progress(len(data))
        fetched.append(entry.path)

    return fetch, fetched


def pick(manifest, *suffixes):
    return [next(e for e in manifest if e.path.endswith(s)) for s in suffixes]


@pytest.fixture
def entries(manifest):
    """Three small files: an LF calib, a CRLF-sourced label, a scan."""
    chosen = pick(manifest, "calib/000000.txt", "label_2/000008.txt", "velodyne/000031.bin")
    assert [e.crlf for e in chosen] == [False, True, False]
    return chosen


def test_manifest_describes_every_file_of_the_local_pack(manifest, shared_root):
    listed = {e.path for e in manifest}
    on_disk = {
        str(p.relative_to(shared_root))
        for folder in ("kitti/training", "models")
        for p in (shared_root / folder).rglob("*")
        if p.is_file() and p.name != "SOURCES.csv"
    }
    assert on_disk <= listed
    for entry in manifest:
        verify_file(shared_root / entry.path, entry.size, entry.sha256)
        assert entry.url.startswith("https://raw.githubusercontent.com/") or entry.path.endswith(
            "yolov8n-seg-640.onnx"
        )
        assert not entry.crlf or entry.path.endswith(".txt")
    assert any(e.crlf for e in manifest)


def test_env_variable_wins(monkeypatch, shared_root, tmp_path):
    monkeypatch.setenv("FUSION_REVIEW_DATA", str(tmp_path))
    assert sample_root() == tmp_path
    monkeypatch.setenv("FUSION_REVIEW_DATA", str(tmp_path / "absent"))
    with pytest.raises(DatasetError, match="FUSION_REVIEW_DATA"):
        sample_root()


def test_shared_next_to_the_project_is_found(monkeypatch, shared_root):
    monkeypatch.delenv("FUSION_REVIEW_DATA", raising=False)
    root = sample_root()
    assert root == samples.PROJECT_ROOT.parent / "shared"
    assert (root / "kitti" / "training" / "calib" / "000000.txt").is_file()


def test_sample_dataset_is_the_shared_kitti(monkeypatch, shared_root):
    monkeypatch.setenv("FUSION_REVIEW_DATA", str(shared_root))
    assert len(sample_dataset()) == 33
    assert len(sample_dataset("val")) == 16


def test_corrupted_file_fails_verification(shared_root, tmp_path, manifest):
    (entry,) = pick(manifest, "velodyne/000008.bin")
    copy = tmp_path / "000008.bin"
    data = bytearray((shared_root / entry.path).read_bytes())
    data[len(data) // 2] ^= 0xFF
    copy.write_bytes(bytes(data))
    with pytest.raises(ChecksumError) as error:
        verify_file(copy, entry.size, entry.sha256)
    assert str(copy) in str(error.value) and entry.sha256 in str(error.value)
    copy.write_bytes(bytes(data[:-16]))
    with pytest.raises(ChecksumError, match=f"expected {entry.size} bytes, got {entry.size - 16}"):
        verify_file(copy, entry.size, entry.sha256)


def test_cache_is_filled_verified_and_reused(shared_root, tmp_path, entries):
    fetch, fetched = copying_fetch(shared_root, entries)
    fill_cache(tmp_path, entries, fetch, show_progress=False)
    for entry in entries:
        verify_file(tmp_path / entry.path, entry.size, entry.sha256)
    assert sorted(fetched) == sorted(e.path for e in entries)
    fetched.clear()
    fill_cache(tmp_path, entries, fetch, show_progress=False)
    assert fetched == []


def test_corrupt_download_is_reported_and_not_kept(shared_root, tmp_path, entries):
    bad = entries[2].path
    fetch, _ = copying_fetch(shared_root, entries, corrupt={bad})
    with pytest.raises(ChecksumError) as error:
        fill_cache(tmp_path, entries, fetch, show_progress=False)
    assert str(tmp_path / bad) in str(error.value) and "sha256" in str(error.value)
    assert not (tmp_path / bad).exists()
    assert not list((tmp_path / bad).parent.glob(".*.part"))


def test_corrupted_cached_file_is_replaced(shared_root, tmp_path, entries):
    fetch, fetched = copying_fetch(shared_root, entries)
    fill_cache(tmp_path, entries, fetch, show_progress=False)
    target = tmp_path / entries[0].path
    target.write_text(target.read_text().replace("7.07", "7.08", 1))
    fetched.clear()
    fill_cache(tmp_path, entries, fetch, show_progress=False)
    assert fetched == [entries[0].path]
    verify_file(target, entries[0].size, entries[0].sha256)


def test_entries_without_a_source_are_skipped(tmp_path, capsys):
    entry = ManifestEntry("models/unpublished.onnx", 10, "0" * 64, "")
    fill_cache(tmp_path, [entry], fetch=None, show_progress=False)
    assert "no public source for models/unpublished.onnx" in capsys.readouterr().err


def test_without_shared_the_cache_is_used(monkeypatch, shared_root, tmp_path, entries):
    monkeypatch.delenv("FUSION_REVIEW_DATA", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(samples, "PROJECT_ROOT", tmp_path / "project")
    monkeypatch.setattr(samples, "read_manifest", lambda: entries)
    fetch, fetched = copying_fetch(shared_root, entries)
    root = sample_root(fetch)
    assert root == tmp_path / "cache" / "fusion-review"
    assert sorted(fetched) == sorted(e.path for e in entries)
    shutil.rmtree(root)
