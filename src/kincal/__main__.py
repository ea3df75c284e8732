"""``python -m kincal`` runs the command line."""

import signal
import sys

# While the commands load, Ctrl-C is only recorded: a KeyboardInterrupt raised inside the import
# machinery can be swallowed ("Exception ignored in ... _get_module_lock"), and the command would
# then run to its end as if never interrupted. Once loaded, an interrupted start exits 130 with
# nothing written; otherwise the command's own handlers (kincal.cli.app.main) take over.
_interrupted: list[int] = []
if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a SIGINT the parent ignores stays ignored
    signal.signal(signal.SIGINT, lambda signum, frame: _interrupted.append(signum))
    from .cli import run

    if _interrupted:
        sys.exit(130)
    signal.signal(signal.SIGINT, signal.default_int_handler)
else:
    from .cli import run

run()
