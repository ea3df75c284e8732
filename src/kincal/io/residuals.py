"""The per-pose residual CSV of a calibration (``kincal calibrate --residuals``)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..fileio import atomic_write_text

__all__ = ["write_residuals"]


def write_residuals(path: str | Path, table: dict) -> None:
    """Write the columns of :func:`~kincal.calibration.calibrate.residual_table` as a plain CSV, atomically.

    Header row first, no comment lines; lengths in mm and angles in mrad with 6 decimals (1 nm,
    1 nrad), so the file is read by any CSV reader (``pandas.read_csv``).
    """
    names = list(table)
    n = len(table[names[0]]) if names else 0
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")  # quotes a pose name that holds a comma
    w.writerow(names)
    for i in range(n):
        w.writerow([f"{v:.6f}" if isinstance(v, float) else v for v in (table[k][i] for k in names)])
    atomic_write_text(path, buf.getvalue())
