"""Decision-level camera–LiDAR fusion, one small module per step (see DESIGN.md's data flow).

:func:`fuse` runs them all: :mod:`.sync`, :mod:`.lifting`, :mod:`.matching`,
:mod:`.combination`, :mod:`.decisions` (rescue, override; :mod:`.pseudo3d` for camera-only
boxes), :mod:`.refine`; :mod:`.record` turns the result into JSON and back.
"""

from fusion_core.fusion.engine import fuse
from fusion_core.fusion.record import result_from_dict, result_to_dict

__all__ = ["fuse", "result_from_dict", "result_to_dict"]
