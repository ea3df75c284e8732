"""Three-SMR measurement files: three reflector positions per pose, turned into target frames."""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.kinematics.transforms import frame_from_three_points, matrix_to_quat, triangle_min_angle
from kincal.measurements import Measurements

from .columns import (
    check_angle_unit,
    joint_columns,
    joint_values_to_internal,
    require_data_rows,
    required_columns,
    resolve_joint_types,
    simple_columns,
)
from .table import gc_paused, parse_groups, read_table

__all__ = ["SMR_MIN_ANGLE_DEG", "read_three_smr"]

#: Smallest accepted interior angle (degrees) of a three-SMR triangle.
SMR_MIN_ANGLE_DEG = 5.0


@gc_paused()
def read_three_smr(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    joint_names=None,
) -> Measurements:
    """Read poses measured with three SMRs on the flange.

    The CSV file (or ``.xlsx`` workbook) has the joint columns ``q1 … qN``
    (degrees for revolute, mm for prismatic joints) and the three reflector
    positions ``p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z`` in mm in the
    tracker frame.  Each triple defines the target frame:

    * origin at p1,
    * x axis from p1 toward p2,
    * z axis along the plane normal (p2 − p1) × (p3 − p1),
    * y axis = z × x.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    n_joints : int, optional
        Required number of joints; inferred from the file if omitted.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types; also fixes `n_joints`.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns.
    joint_names : JointNames or sequence of str, optional
        The robot's joint names: ``q_<joint name>`` columns are then read instead of ``q1 … qN``
        (:func:`kincal.io.columns.joint_columns`, as tracker measurement files take them).

    Returns
    -------
    Measurements
        Full-pose measurements: position = p1 (mm, tracker frame),
        quaternion = orientation of the target frame in the tracker frame;
        ``names`` from an optional ``name`` column.

    Raises
    ------
    KincalInputError
        On any problem with the file, or if the three positions of a pose
        are (nearly) collinear: the smallest angle of their triangle must be
        at least 5°.
    ValueError
        If `n_joints`, `joint_types` or `angle_unit` are invalid.
    """
    n_joints, joint_types = resolve_joint_types(n_joints, joint_types)
    check_angle_unit(angle_unit)
    table = read_table(path)
    columns = simple_columns(table)
    joint_cols = joint_columns(table, columns, n_joints, None, joint_names)
    joint_types = joint_types or ("R",) * len(joint_cols)
    smr_cols = required_columns(table, columns, tuple(f"p{i}{axis}" for i in (1, 2, 3) for axis in "xyz"))
    require_data_rows(table)
    q, smr = parse_groups(table, table.records, joint_cols, smr_cols)
    q = joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    points = smr.reshape(-1, 3, 3)  # pose, reflector, coordinate
    p1, p2, p3 = points[:, 0], points[:, 1], points[:, 2]
    smallest = triangle_min_angle(p1, p2, p3)
    bad = np.flatnonzero(~(np.degrees(smallest) >= SMR_MIN_ANGLE_DEG))
    if bad.size:
        i = bad[0]
        raise KincalInputError(
            f"the three SMR positions are collinear or nearly so: the smallest angle of their triangle is "
            f"{np.degrees(smallest[i]):.2f}°, at least {SMR_MIN_ANGLE_DEG:g}° is needed",
            file=table.file,
            row=table.records[i][0],
            hint="check p1, p2 and p3 on this line; the reflectors must span a triangle",
        )
    rotation = frame_from_three_points(p1, p2, p3)
    name_col = columns.get("name")
    return Measurements(
        q=q,
        position=p1,
        quaternion=matrix_to_quat(rotation),
        rows=[line for line, _ in table.records],
        source=table.file,
        joint_types=joint_types,
        names=None if name_col is None else [fields[name_col.index] for _, fields in table.records],
    )
