"""Identification: residuals, identifiability, Levenberg–Marquardt, the calibration pipeline.

From measurements of a robot (:class:`kincal.measurements.Measurements`) to the identified model:

* :mod:`kincal.calibration.calibrate` — the pipeline (register the rig, analyse, identify,
  convert, validate) and the :class:`CalibrationResult` it returns. The module is listed here as
  itself, because its main function is also called ``calibrate``:
  ``from kincal.calibration.calibrate import calibrate``; its other names are here too;
* :mod:`kincal.calibration.identify` — error models, residuals and their Jacobian,
  identifiability (:func:`analyze`), :func:`levenberg_marquardt`, rig registration;
* :mod:`kincal.calibration.methods` — the calibration methods (:data:`METHOD_REGISTRY`);
* joint-error terms beyond geometry, each registering itself in :data:`JOINT_ERROR_REGISTRY`
  (:mod:`kincal.calibration.joint_errors`): gravity compliance
  (:mod:`kincal.calibration.compliance`) and transmission harmonics
  (:mod:`kincal.calibration.transmission`), with backward elimination of the insignificant
  coefficients (:mod:`kincal.calibration.selection`);
* :mod:`kincal.calibration.quality` — the checks of a fit and of the change of geometry;
* :mod:`kincal.calibration.uncertainty` — parameter covariance and predicted accuracy;
* :mod:`kincal.calibration.plan` — choosing the poses to measure;
* :mod:`kincal.calibration.pipeline` — :func:`run_calibration`, the command line's entry point.
"""

# The built-in joint-error terms register themselves (joint_errors.JOINT_ERROR_REGISTRY), in this order.
from . import compliance, transmission  # noqa: F401

# isort: split
from . import calibrate  # the module, listed as itself (see above)
from .calibrate import compliance_cv_check, cross_validate, joint_error_cv_check, minimum_poses, validate
from .compliance import (
    FORM_CHOICES,
    STANDARD_GRAVITY,
    ComplianceModel,
    GravityBodies,
    GravityTerm,
    bodies_from_dynamics,
    information_criteria,
    lumped_bodies,
    parse_mass,
)
from .identify import (
    ERROR_MODEL_REGISTRY,
    ERROR_MODELS,
    LOSSES,
    ConvergenceError,
    ErrorModel,
    FitResult,
    Identifiability,
    Weights,
    analyze,
    column_scale,
    error_statistics,
    fit_rig,
    get_error_model,
    identification_jacobian,
    levenberg_marquardt,
    observability_indices,
    register_rig,
    residuals,
)
from .joint_errors import JOINT_ERROR_REGISTRY, TERM_KINDS, JointErrorKind, JointErrorModel, term_type
from .methods import METHOD_REGISTRY, METHODS, Method
from .pipeline import run_calibration
from .plan import (
    CRITERIA,
    SHORTLIST,
    TARGET_ACCEPTANCE_DEG,
    Plan,
    Tracker,
    candidate_poses,
    design_measurements,
    i_optimal_bound,
    plan_poses,
    select_poses,
)
from .quality import (
    GeometryChange,
    QualityWarning,
    Thresholds,
    arm_reach,
    check_fit,
    complete_count,
    geometry_change,
    workspace_scale,
)
from .registry import Names, Registry
from .result import UNDETERMINED_BY_POSITIONS, CalibrationResult, coordinate_values
from .selection import Dropped, Elimination, backward_elimination, critical_t
from .transmission import (
    SUPPORT_LIMIT_URAD,
    TransmissionTerm,
    amplitude_phase,
    harmonic_names,
    harmonic_table,
    transmission_term,
    unsupported_harmonics,
)
from .uncertainty import (
    ParameterCovariance,
    accuracy_map,
    covariance_to_dict,
    expected_norm,
    from_calibration,
    pose_covariance,
    predicted_mean_error,
    predicted_sigma,
)

__all__ = [
    # the pipeline (the module ``calibrate`` listed as itself) and its result
    "calibrate", "compliance_cv_check", "cross_validate", "joint_error_cv_check", "minimum_poses", "validate",
    "CalibrationResult", "UNDETERMINED_BY_POSITIONS", "coordinate_values", "run_calibration",
    # methods and registries
    "METHODS", "METHOD_REGISTRY", "Method", "Names", "Registry",
    # identification
    "ERROR_MODELS", "ERROR_MODEL_REGISTRY", "ErrorModel", "get_error_model", "LOSSES", "Weights", "residuals",
    "identification_jacobian", "Identifiability", "analyze", "column_scale", "observability_indices", "FitResult",
    "levenberg_marquardt", "register_rig", "fit_rig", "error_statistics", "ConvergenceError",
    # joint-error terms
    "JOINT_ERROR_REGISTRY", "JointErrorKind", "JointErrorModel", "TERM_KINDS", "term_type",
    "FORM_CHOICES", "STANDARD_GRAVITY", "ComplianceModel", "GravityBodies", "GravityTerm", "bodies_from_dynamics",
    "information_criteria", "lumped_bodies", "parse_mass",
    "SUPPORT_LIMIT_URAD", "TransmissionTerm", "amplitude_phase", "harmonic_names", "harmonic_table",
    "transmission_term", "unsupported_harmonics",
    "Dropped", "Elimination", "backward_elimination", "critical_t",
    # quality
    "GeometryChange", "QualityWarning", "Thresholds", "arm_reach", "check_fit", "complete_count", "geometry_change",
    "workspace_scale",
    # uncertainty
    "ParameterCovariance", "accuracy_map", "covariance_to_dict", "expected_norm", "from_calibration",
    "pose_covariance", "predicted_mean_error", "predicted_sigma",
    # planning
    "CRITERIA", "SHORTLIST", "TARGET_ACCEPTANCE_DEG", "Plan", "Tracker", "candidate_poses", "design_measurements",
    "i_optimal_bound", "plan_poses", "select_poses",
]
