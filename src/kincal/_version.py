"""The version of kincal: one place, read by the package, the build (pyproject.toml) and every file kincal writes."""

__version__ = "0.1.0"
