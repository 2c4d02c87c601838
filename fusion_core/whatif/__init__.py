"""A finished run decided again under other settings (``fusion-review whatif``) and the
margins of its decisions (``fusion-review queue``), Qt-free: :mod:`.redecide`, :mod:`.sweep`,
:mod:`.plots`, :mod:`.surface`, :mod:`.margins`."""
