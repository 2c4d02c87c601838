"""Review sessions: corrections of fused labels, their undo, review files and exports (no Qt)."""
