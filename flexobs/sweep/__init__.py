"""Measured region of attraction: many observer runs against one plant run, in parallel."""
