"""Drivers of the scenes in the repository's cases/ folder (one module per case)."""
