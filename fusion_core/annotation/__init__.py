"""Review sessions: corrections of fused labels, their undo, review files and exports (no Qt).

:class:`~.session.ReviewSession` is the model of one frame's review; the corrections are in
:mod:`.operations`, the file format in :mod:`.review_file`, batch corrections in :mod:`.script`.
"""
