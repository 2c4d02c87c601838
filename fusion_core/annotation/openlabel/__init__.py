"""ASAM OpenLABEL 1.0 JSON of labelled frames (docs/formats.md, "ASAM OpenLABEL 1.0"), one
module per job: :mod:`.export` (``write_openlabel``), :mod:`.checks` (``check_openlabel``, what
the schema cannot check, and ``validate_openlabel``, the schema) and :mod:`.imports`
(``read_openlabel``); :mod:`.format` holds what they share: the geometry's rounding and the
readers of the document's values."""
