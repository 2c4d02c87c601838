"""A check run as another user, for the tests of what file modes refuse a colleague: a forked
child that, run as root, drops to ``nobody`` (root reads and writes whatever the modes say)."""

from __future__ import annotations

import os
import shutil
import tempfile
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

NOBODY = 65534


def as_other_user(check: Callable[[], object]) -> None:
    """Run ``check`` in a forked child as another user; AssertionError (with the child's
    traceback on stderr) unless it returned."""
    pid = os.fork()
    if pid == 0:
        status = 1
        try:
            if os.geteuid() == 0:
                os.setgroups([])
                os.setgid(NOBODY)
                os.setuid(NOBODY)
            check()
            status = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(status)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, "the check as another user failed"


@contextmanager
def shared_folder() -> Iterator[Path]:
    """A folder another user may enter and read (not write): outside pytest's private tmp."""
    folder = Path(tempfile.mkdtemp(prefix="fusion-review-shared-"))
    folder.chmod(0o755)
    try:
        yield folder
    finally:
        for path in (folder, *folder.rglob("*")):
            if path.is_dir() and not path.is_symlink():
                path.chmod(0o755)
        shutil.rmtree(folder)


def make_read_only(root: Path) -> None:
    """Take the write permission off ``root`` and every folder in it (for a user not root, who
    is then refused as another user would be)."""
    for path in (root, *root.rglob("*")):
        if path.is_dir() and not path.is_symlink():
            path.chmod(0o555)
