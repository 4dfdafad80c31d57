"""Batch evaluation commands (issue 4)."""
