"""The batch QA report: every frame of a run rendered, evaluated and written as offline HTML.

:func:`build_report` is what ``fusion-review report`` runs; see :mod:`.layout` for the files.
"""

from fusion_core.report.builder import Report, build_report

__all__ = ["Report", "build_report"]
