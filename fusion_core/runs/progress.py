"""The progress bar of per-frame work, with what the frames log printed above it.

While the bar shows, log records (a missing detections file, a dropped point) and Python
warnings, this process's and those a pool worker sent back with its frame
(:func:`fusion_core.runs.pool.map_frames`), are printed on lines of their own above the bar,
never onto its line.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm


@contextmanager
def progress_bar(total: int, desc: str, enabled: bool = True) -> Iterator[tqdm]:
    """A bar of ``total`` frames on stderr (none unless ``enabled``)."""
    with tqdm(total=total, unit="frame", desc=desc, disable=not enabled) as bar:
        with logging_redirect_tqdm():
            logging.captureWarnings(True)
            try:
                yield bar
            finally:
                logging.captureWarnings(False)
