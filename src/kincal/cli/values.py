"""Command-line numbers: the shared parser (:mod:`kincal.units`) and a finite float range for click.

numpy is not imported here: every command module imports this one when ``kincal --help`` starts.
"""

from __future__ import annotations

import math

import click

from ..units import ANGLE_LIMIT_DEG, LENGTH_LIMIT_MM, number_list

__all__ = ["LENGTH_LIMIT_MM", "ANGLE_LIMIT_DEG", "FiniteFloatRange", "number_list"]


class FiniteFloatRange(click.FloatRange):
    """``click.FloatRange`` that also refuses ``nan`` (every comparison with it is false, so the plain
    range lets it through) and infinities."""

    name = "finite float range"

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return rv
