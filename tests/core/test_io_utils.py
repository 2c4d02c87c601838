"""Atomic writes go where a plain ``open(path, "w")`` would, with the mode it would give."""

from __future__ import annotations

import os
import stat
from contextlib import contextmanager

import pytest

from fusion_core.errors import OutputFileError
from fusion_core.io_utils import atomic_write_text


@contextmanager
def umask(mask: int):
    previous = os.umask(mask)
    try:
        yield
    finally:
        os.umask(previous)


def leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_a_symlink_is_written_through_to_its_target(tmp_path):
    (tmp_path / "store").mkdir()
    target = tmp_path / "store" / "labels.json"
    target.write_text("old\n")
    link = tmp_path / "l.json"
    link.symlink_to(target)
    atomic_write_text(link, "new\n")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new\n"
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "store") == []


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "l.json"
    link.symlink_to("made.json")
    atomic_write_text(link, "new\n")
    assert link.is_symlink() and (tmp_path / "made.json").read_text() == "new\n"


def test_a_fifo_is_written_in_place(tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader waits, so open() won't block
    try:
        atomic_write_text(fifo, "through the pipe\n")
        received = os.read(reader, 100)
    finally:
        os.close(reader)
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert received == b"through the pipe\n"
    assert leftovers(tmp_path) == []


def test_a_character_device_is_written_in_place():
    controller, terminal = os.openpty()
    try:
        atomic_write_text(os.ttyname(terminal), "to the terminal\n")
        assert os.read(controller, 100).replace(b"\r\n", b"\n") == b"to the terminal\n"
        assert stat.S_ISCHR(os.stat(os.ttyname(terminal)).st_mode)
    finally:
        os.close(controller)
        os.close(terminal)


def test_an_open_descriptor_is_written_in_place_not_replaced(tmp_path):
    # `--json /dev/stdout > out.json`: the shell's descriptor must see what we write
    out = tmp_path / "out.json"
    with out.open("w") as handle:
        atomic_write_text(f"/proc/self/fd/{handle.fileno()}", "{}\n")
        assert os.fstat(handle.fileno()).st_ino == out.stat().st_ino
    assert out.read_text() == "{}\n"


def test_a_directory_at_the_destination_is_refused_and_kept(tmp_path):
    folder = tmp_path / "report.json"
    folder.mkdir()
    (folder / "kept.txt").write_text("mine")
    with pytest.raises(OutputFileError, match=r"report\.json: is a directory"):
        atomic_write_text(folder, "{}\n")
    assert (folder / "kept.txt").read_text() == "mine"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_a_new_file_gets_the_mode_open_gives_under_the_umask(tmp_path, mask):
    with umask(mask):
        atomic_write_text(tmp_path / "ours.txt", "x")
        (tmp_path / "plain.txt").write_text("x")
    mode = stat.S_IMODE((tmp_path / "ours.txt").stat().st_mode)
    assert mode == stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == 0o666 & ~mask


def test_a_replaced_file_keeps_its_mode(tmp_path):
    path = tmp_path / "shared.txt"
    path.write_text("old")
    path.chmod(0o640)
    with umask(0o077):
        atomic_write_text(path, "new")
    assert path.read_text() == "new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
