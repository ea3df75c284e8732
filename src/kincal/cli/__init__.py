"""Command-line interface: a thin shell over the Python API.

``app`` holds the command group, the entry point and the core commands; each further command
family lives in a module of its own here and registers itself on import.
"""

from . import compensate as _compensate  # noqa: F401  (registers `kincal compensate`)
from . import export as _export  # noqa: F401  (registers `kincal export`)
from . import filter as _filter  # noqa: F401  (registers `kincal filter`)
from . import iso9283 as _iso9283  # noqa: F401  (registers `kincal iso9283`)
from . import plan as _plan  # noqa: F401  (registers `kincal plan`, `kincal accuracy`)
from .app import cli, main, run

__all__ = ["cli", "main", "run"]
