"""The package version (one place; imported by the modules that stamp files)."""

__version__ = "0.1.0"
