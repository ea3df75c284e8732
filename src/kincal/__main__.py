"""``python -m kincal`` runs the command line."""

from .cli import run

run()
