"""ISO 9283:1998 pose performance tests: the test cube and its plan, the characteristics, the evaluation.

``metrics`` holds the standard's formulas as pure functions over arrays, ``plan`` the test cube and
the cycle sequence, ``evaluate`` the grouping of a measured run into clusters and its before /
after evaluation. docs/iso9283.md gives every definition with its clause.
"""

from .evaluate import (
    JOINT_SPREAD_LIMIT_DEG,
    SPREAD_LIMIT_MM,
    IsoRun,
    check_run,
    evaluate_model,
    evaluate_run,
    evaluate_with_calibration,
    nominal_in_tracker,
    read_run,
)
from .metrics import (
    MIN_CYCLES,
    DistanceCharacteristics,
    PoseCharacteristics,
    distance_characteristics,
    multidirectional_variation,
    orientation_angles,
    pose_characteristics,
    repeatability_factor,
)
from .plan import (
    CORNER_SIGNS,
    DISTANCE_PAIR,
    POSITION_CORNERS,
    SEQUENCE,
    Cube,
    Plan,
    cube_from_spec,
    largest_cube,
    make_plan,
    reach_positions,
)

__all__ = [
    # plan
    "CORNER_SIGNS", "DISTANCE_PAIR", "POSITION_CORNERS", "SEQUENCE", "Cube", "Plan", "cube_from_spec", "largest_cube",
    "make_plan", "reach_positions",
    # metrics
    "MIN_CYCLES", "DistanceCharacteristics", "PoseCharacteristics", "distance_characteristics",
    "multidirectional_variation", "orientation_angles", "pose_characteristics", "repeatability_factor",
    # evaluation
    "JOINT_SPREAD_LIMIT_DEG", "SPREAD_LIMIT_MM", "IsoRun", "check_run", "evaluate_model", "evaluate_run",
    "evaluate_with_calibration", "nominal_in_tracker", "read_run",
]
