"""Decision-level camera–LiDAR fusion, one small module per step (see DESIGN.md's data flow).

:func:`fuse` (:mod:`.engine`) runs them all on one frame: :mod:`.sync` (points in view, ground
removed), :mod:`.lifting` (a mask's points → a 3D centre, with :mod:`.clustering`'s DBSCAN),
:mod:`.matching`, :mod:`.combination`, :mod:`.decisions` (rescue, judged by :mod:`.visibility`;
override, with :mod:`.growth` and :mod:`.pseudo3d`; sizes from :mod:`.priors`), :mod:`.refine`.
"""

from fusion_core.fusion.engine import fuse

__all__ = ["fuse"]
