"""The one time limit of every test that waits: on a condition, a child process, a window.

A test waits on the condition it needs (never a fixed sleep) and fails once this limit has
passed without it. The limit is set for the slowest machine the suite is meant for: this 2-core
machine running the suite beside another CPU-bound job, where a whole run of the fault tests'
frames can take a minute; a real hang still fails within minutes.
``FUSION_REVIEW_TEST_TIMEOUT_S`` sets another.
"""

from __future__ import annotations

import os

#: seconds a test waits for what it waits on before it fails
TIMEOUT_S = float(os.environ.get("FUSION_REVIEW_TEST_TIMEOUT_S", "300"))
