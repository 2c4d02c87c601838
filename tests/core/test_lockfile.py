"""Lock files: one winner among processes taking over a stale lock at once, the umask's mode,
and another user's unreadable lock reported as held by an unknown holder."""

from __future__ import annotations

import errno
import fcntl
import multiprocessing
import os
import stat
import tempfile
from dataclasses import replace
from pathlib import Path

import pytest
from waiting import TIMEOUT_S

from fusion_core.lockfile import GUARD, LockFile

RACERS, TRIALS = 4, 20
NOBODY = 65534


def _dead_pid() -> int:
    """The pid of a process of ours that has ended (and been reaped)."""
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid


def _stale_lock(path: Path, dead_pid: int) -> None:
    """A lock at ``path`` whose holder ran on this host and has ended (process ``dead_pid``)."""
    dead = LockFile(path, "dead")
    dead.me = replace(dead.me, pid=dead_pid)
    assert dead.acquire() is None


def _racer(folder: Path, barrier, results, index: int) -> None:
    """A racer (a forked child), trial after trial: wait for the others, take the trial's lock;
    put (trial, racer, told it holds the lock, still holds it once every racer decided)."""
    for trial in range(TRIALS):
        lock = LockFile(folder / f"{trial}.lock", f"racer{index}")
        barrier.wait(timeout=TIMEOUT_S)
        won = lock.acquire() is None
        barrier.wait(timeout=TIMEOUT_S)
        results.put((trial, index, won, lock.holds()))


def _no_folder_flock(flock):
    """``fcntl.flock`` as on NFS, which cannot lock a folder (EBADF)."""

    def nfs_flock(fd, operation):
        if stat.S_ISDIR(os.fstat(fd).st_mode):
            raise OSError(errno.EBADF, os.strerror(errno.EBADF))
        return flock(fd, operation)

    return nfs_flock


@pytest.mark.parametrize("folders_lock", [True, False], ids=["local", "nfs"])
def test_one_of_many_processes_taking_over_a_stale_lock_wins(tmp_path, monkeypatch, folders_lock):
    if not folders_lock:  # the racers fork with it: they lock the guard file instead
        monkeypatch.setattr(fcntl, "flock", _no_folder_flock(fcntl.flock))
    context = multiprocessing.get_context("fork")
    barrier, results = context.Barrier(RACERS + 1), context.Queue()
    racers = [
        context.Process(target=_racer, args=(tmp_path, barrier, results, i)) for i in range(RACERS)
    ]
    for racer in racers:
        racer.start()
    dead_pid = _dead_pid()
    for trial in range(TRIALS):
        _stale_lock(tmp_path / f"{trial}.lock", dead_pid)
        barrier.wait(timeout=TIMEOUT_S)  # the racers go
        barrier.wait(timeout=TIMEOUT_S)  # they have decided
    outcomes = [results.get(timeout=TIMEOUT_S) for _ in range(RACERS * TRIALS)]
    for racer in racers:
        racer.join(timeout=TIMEOUT_S)
    for trial in range(TRIALS):
        told = sorted(i for t, i, won, _ in outcomes if t == trial and won)
        assert len(told) == 1, f"trial {trial}: racers {told} were all told they hold the lock"
        assert (trial, told[0], True, True) in outcomes  # and the winner still holds it
        holder = LockFile(tmp_path / f"{trial}.lock", "reader").holder()
        assert holder.user == f"racer{told[0]}"
    assert (tmp_path / GUARD).exists() is not folders_lock


def test_a_lock_file_has_the_mode_the_umask_gives(tmp_path):
    for umask, mode in ((0o002, 0o664), (0o022, 0o644), (0o077, 0o600)):
        previous = os.umask(umask)
        try:
            lock = LockFile(tmp_path / f"{umask:o}.lock", "alice")
            assert lock.acquire() is None
        finally:
            os.umask(previous)
        assert stat.S_IMODE(lock.path.stat().st_mode) == mode


def test_a_lock_another_user_cannot_read_is_held_by_an_unknown_holder():
    """Alice's lock, mode 0600 (her umask), read by bob: held, by someone bob cannot name."""
    with tempfile.TemporaryDirectory() as folder:
        os.chmod(folder, 0o777)  # a group-shared folder: bob may write beside it
        path = Path(folder) / "000008.lock"
        assert LockFile(path, "alice").acquire() is None
        os.chmod(path, 0o600 if os.geteuid() == 0 else 0)
        pid = os.fork()
        if pid == 0:  # bob
            status = 1
            try:
                if os.geteuid() == 0:
                    os.setgid(NOBODY)
                    os.setuid(NOBODY)
                holder = LockFile(path, "bob").acquire()
                if holder is not None and "an unknown holder" in holder.describe():
                    status = 0
            finally:
                os._exit(status)
        _, status = os.waitpid(pid, 0)
        assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
        path.chmod(0o600)  # readable again by alice, were she not root
        assert LockFile(path, "reader").holder().user == "alice"  # still alice's
