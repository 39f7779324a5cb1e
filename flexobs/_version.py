"""The version of flexobs, in one place that every layer may import."""

__version__ = "0.2.0.dev0"
