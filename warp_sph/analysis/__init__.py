"""Exact and reference solutions used for validation (numpy only, no Warp)."""
