"""Figures drawn with matplotlib (Agg, files only)."""
