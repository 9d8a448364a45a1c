"""The assetkit version (a leaf module: anything may import it without importing the package API)."""

__version__ = "0.1.0"
