"""The command line loads the subcommand it runs alone: ``fusion-review run`` starts without the
plotting, schema and tracking-metric libraries that other subcommands import."""

from __future__ import annotations

import re
import subprocess
import sys

from waiting import TIMEOUT_S

from fusion_core.cli import SUBCOMMANDS

#: what ``fusion-review run`` never needs: other subcommands' libraries
OTHERS_LIBRARIES = ("matplotlib", "jsonschema", "trackeval", "PySide6")

LOADED_BY = """
import sys
from fusion_core.cli import main
try:
    main({argv!r})
except SystemExit:
    pass
print(" ".join(sorted(name for name in sys.modules if "." not in name)))
"""


def loaded_modules(*argv: str) -> tuple[set[str], str]:
    """The top-level modules loaded by ``fusion-review ARGV`` in a fresh interpreter, and what
    it printed before them."""
    done = subprocess.run(
        [sys.executable, "-c", LOADED_BY.format(argv=list(argv))],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=True,
    )
    *printed, modules = done.stdout.splitlines()
    return set(modules.split()), "\n".join(printed)


def test_run_loads_none_of_the_other_subcommands_libraries():
    modules, printed = loaded_modules("run", "--help")
    assert "--lidar" in printed  # the run parser, complete
    assert modules.isdisjoint(OTHERS_LIBRARIES), modules & set(OTHERS_LIBRARIES)


def test_the_top_level_help_still_lists_every_subcommand():
    _, printed = loaded_modules("--help")
    listed = re.findall(r"^    (\S+)", printed, re.MULTILINE)
    assert listed == list(SUBCOMMANDS)
