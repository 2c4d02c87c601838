"""Decision-level camera–LiDAR fusion, one small module per step (data flow: docs/architecture.md).

:func:`fuse` (:mod:`.engine`) runs them all on one frame: :mod:`.points_in_view` (their pixels,
ground removed), :mod:`.lifting` (a mask's points → a 3D centre, with :mod:`.clustering`'s
DBSCAN), :mod:`.matching`, :mod:`.combination`, :mod:`.decisions` (rescue, judged by
:mod:`.visibility`; override, with :mod:`.growth` and :mod:`.pseudo3d`; sizes from
:mod:`.priors`), :mod:`.refine`. :class:`FrameFusion` decides single inputs the same way (for a
review's corrections).
"""

from fusion_core.fusion.engine import FrameFusion, fuse, unless_overlapping

__all__ = ["FrameFusion", "fuse", "unless_overlapping"]
