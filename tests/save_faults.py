"""Faults injected into a save: the ``os`` calls that write files counted, and the k-th one made
to fail or to kill its process (a child forked for it)."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

#: the system calls of a save: a kill may cut it off before any, a full disk or a failing
#: device makes the first three fail
SAVE_CALLS = ("fsync", "replace", "link", "rename", "unlink", "rmdir")


@contextmanager
def failing_call(k: int, fail, names=SAVE_CALLS):
    """Call ``fail(name)`` before the ``k``-th call of the ``os`` functions ``names`` (counted
    across all of them); the calls made, (name, first path), are in the yielded list."""
    originals = {name: getattr(os, name) for name in names}
    calls: list[tuple[str, Path]] = []

    def wrap(name):
        def call(*args, **kwargs):
            calls.append((name, Path(args[0]) if isinstance(args[0], str | Path) else Path()))
            if len(calls) == k:
                fail(name)
            return originals[name](*args, **kwargs)

        return call

    for name in names:
        setattr(os, name, wrap(name))
    try:
        yield calls
    finally:
        for name, original in originals.items():
            setattr(os, name, original)


def _kill_self(name: str):
    os.kill(os.getpid(), signal.SIGKILL)


def killed_before_call(k: int, action: Callable[[], object]) -> bool:
    """Run ``action`` in a forked child that SIGKILLs itself before its ``k``-th save call;
    whether it was killed (False: it ran to its end)."""
    pid = os.fork()
    if pid == 0:  # the child
        status = 3
        try:
            with failing_call(k, _kill_self):
                action()
            status = 0
        finally:
            os._exit(status)
    _, status = os.waitpid(pid, 0)
    if os.WIFEXITED(status):
        assert os.WEXITSTATUS(status) == 0
        return False
    assert os.WTERMSIG(status) == signal.SIGKILL
    return True
