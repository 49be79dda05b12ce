"""The version of fossph: its one source (``pyproject.toml`` reads it; a leaf module, so that
anything may import it without importing the package's ``__init__``)."""

__version__ = "0.1.0"
