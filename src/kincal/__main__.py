"""``python -m kincal`` runs the command line."""

import sys

try:
    from .cli import run
except KeyboardInterrupt:  # Ctrl-C while the commands load: interrupted, nothing was written
    sys.exit(130)

run()
