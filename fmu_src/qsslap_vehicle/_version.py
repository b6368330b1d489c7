"""qsslap's version, once: the package metadata (pyproject.toml), ``qsslap.__version__`` and the FMU read it."""

__version__ = "0.1.0"
