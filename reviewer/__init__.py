"""The PySide6 reviewer application; it only calls fusion_core."""
