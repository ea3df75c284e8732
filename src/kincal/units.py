"""Numbers a user types (``--tool``, ``--tracker``, ``--target``, ``--seed-joints`` ...), parsed one way.

One parser for every comma-separated value, so that each refuses the same things with the same
kind of line: text that is not numbers, the wrong count, non-finite values, and magnitudes no robot
cell has (``1e308`` would pass ``isfinite`` and overflow later, in a writer, as a traceback).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import KincalInputError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["LENGTH_LIMIT_MM", "ANGLE_LIMIT_DEG", "LENGTH_UNITS", "number_list"]

#: Length units a file's positions may be given in, as millimetres per unit (kincal works in mm).
LENGTH_UNITS = {"mm": 1.0, "m": 1000.0}

#: Largest length accepted on the command line, mm: 100 m is beyond any robot cell (as for --region).
LENGTH_LIMIT_MM = 1e5
#: Largest angle accepted on the command line, deg: a few turns cover every joint range.
ANGLE_LIMIT_DEG = 3600.0


def number_list(text: str, count: int | None, option: str, limits, example: str | None = None) -> np.ndarray:
    """Parse ``text`` as ``count`` comma-separated finite numbers, each within its limit.

    Parameters
    ----------
    text : str
        What the user typed, e.g. ``"2500,0,1200"``.
    count : int or None
        How many numbers are required (None: any count).
    option : str
        The option's name, for the error line.
    limits : float or sequence of (float, str)
        The largest magnitude allowed, with its unit: one ``(limit, unit)`` pair for all values, or
        one pair per value.
    example : str, optional
        A valid value shown in the hint.

    Raises
    ------
    KincalInputError
        Naming the option and what to give instead.
    """
    import numpy as np  # here, not at import: the command line loads this module on every start

    hint = f"give {count or 'the'} comma-separated numbers" + (f", e.g. {option} {example}" if example else "")
    try:
        values = np.array([float(p.strip()) for p in str(text).split(",")])
    except ValueError:
        raise KincalInputError(f"{option}: {text!r} is not a comma-separated list of numbers", hint=hint) from None
    if count is not None and len(values) != count:
        raise KincalInputError(f"{option}: expected {count} values, got {len(values)}", hint=hint)
    if not np.all(np.isfinite(values)):
        raise KincalInputError(f"{option}: {text!r}: values must be finite numbers", hint=hint)
    per_value = [limits] * len(values) if isinstance(limits[0], (int, float)) else list(limits)
    for k, (v, (limit, unit)) in enumerate(zip(values, per_value, strict=False)):
        if abs(v) > limit:
            raise KincalInputError(f"{option}: value {k + 1} ({v:g} {unit}) is beyond {limit:g} {unit}",
                                   hint=f"check the units ({unit}); " + hint)
    return values
