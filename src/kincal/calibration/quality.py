"""Fit quality checks: a bad calibration is never reported as a quiet success.

:func:`check_fit` looks at a finished :class:`~kincal.calibration.result.Calibration`
and returns one :class:`QualityWarning` per problem found; the pipeline stores them on the
result (``res.warnings``) and in ``CAL.json``, ``kincal calibrate`` prints each as one line and
``--strict`` turns any of them into exit status 3. Where the evidence allows, the warnings name
the likely cause — tracker positions in the wrong length unit, joint values in the wrong angle
unit, the wrong robot — with the numbers that show it.

Thresholds (:class:`Thresholds`) and why
----------------------------------------
σ0 > 3
    σ0 is the RMS of the weighted residuals per degree of freedom: 1 when the model explains the
    data down to the stated noise. With ≥ 30 redundant rows its sampling spread is below 0.15,
    so 3 cannot be chance: the residuals are 3× the assumed σ (the model is incomplete, the arm
    has errors the model lacks, or the stated noise is 3× too optimistic), and every parameter
    standard deviation in the result is 3× too small. Clean simulated calibrations of every
    built-in arm give 0.99–1.17 (pose and position-only, several seeds).
lengths: 5 mm + 0.5 % of the reach
    Manufacturing and assembly put real link lengths and axis offsets within ~0.01–0.3 mm of the
    drawing (Qiao et al. 2021, Table 3; the simulator's default σ is 0.15 mm); even a rebuilt arm
    is within a millimetre or two. The limit is 8.4 mm for the TX60 (670 mm reach) and 14 mm for
    the ABB IRB 1600; clean simulated calibrations change no length by more than 1 mm.
axis directions: 2°
    Axis direction errors of real arms are 0.1–2 mrad (0.006–0.1°); 2° (35 mrad) is ~20× the
    largest. Clean simulated calibrations: below 0.07°.
joint zeros: 3°
    Mastering errors are ~0.5 mrad; 3° exceeds any mastering, but not an encoder that slipped a
    motor revolution (that is worth the warning too). Clean simulated calibrations: below 0.1°.
conversion: 1 µm, 1 µrad
    kincal's exact conversions lose ~1e-12 mm; anything above 1 µm is a lossy conversion. A loss
    above the length limit (the paper's CPA on the UR5e, ABB, Puma: 0.3–1 m) is refused.

misfit: the calibrated model misses the data by more than the length limit (RMS)
    The fit may move every parameter, so a calibrated arm that still misses the measured
    positions by more than all of a real arm's geometric errors together explains nothing —
    unmodelled compliance, thermal drift and transmission errors of real arms leave tenths of a
    millimetre. Clean simulated calibrations leave 0.02–0.05 mm.

A fit kincal does not trust
---------------------------
Some warnings say the *input* is wrong, not that the arm is mediocre: ``length-unit``,
``angle-unit`` and ``wrong-robot`` (a named cause: the data are of another unit or another arm)
and ``misfit``. :data:`UNTRUSTED_CODES` lists them and :func:`untrusted` picks them out;
``kincal calibrate`` then writes nothing and exits with status 3 unless ``--accept-bad-fit``.
σ0 alone is not among them: it is measured against the *stated* noise, so a file whose
``sigma_p`` is ten times too optimistic gives σ0 ≈ 10 for a good calibration.

A stacked fit (instrument files, a kinematic tree; :func:`block_misfit`) has the same rule per
file: ``block-misfit`` when a file misses the calibrated arm both by more than
:data:`BLOCK_MISFIT_SIGMA0` = 30 times its stated σ *and* by more than a real arm's errors
(RMS per residual row above ``Thresholds.misfit_mm`` = 5 mm — for a tracker's 3 position rows
a position RMS of 8.7 mm, the single chain's limit for a 700 mm arm — or above
``Thresholds.axis_rad`` = 2° for rotation rows; rows in other units, a camera's pixels, are
judged by σ alone only through the ``sigma0`` warning). Both are needed: a real arm's
unmodelled errors give σ0 of a few (3–7 measured: σ 10× too optimistic, soft arms), but a
level short of the complete model by choice (``--level registration`` leaving 2 mrad joint
zeros) against a 0.01 mm σ gave σ0 = 61 and 128 at only 0.6 and 1.3 mm, which is a mediocre
model, not a wrong input; and a real arm measured by a coarse instrument may miss by more than
5 mm within a few σ (TIAGo's head camera on FIGAROH's public sessions: 10.3 mm / 40 mrad at σ0
5.2, docs/trees.md). A
wrong input misses by both (two-arm tree, 30 poses per file, second file wrong: in metres σ0
213 and 958 at 11 and 48 mm; two joint columns swapped 122 and 812 at 6.1 and 41 mm) —
the wrong file drags the fit, so its partner is named too.

Diagnosis of causes, run only when the nominal arm with its best rig frames misses the data by
more than the length limit (RMS), as each of these causes makes it do: the scale of the measured
point cloud relative to the nominal arm's (a factor near 0.001 is metres written as mm, 1/25.4
inches, ...), the nominal arm's rig-fit residual with the joint values reinterpreted in the other
angle unit, and the same residual for each built-in robot with the same joint types.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import KincalInputError, StrictQualityError
from ..kinematics.convert import PARALLEL_THRESHOLD_RAD, spread_samples, to_hayati_mdh
from ..kinematics.models import KinematicModel
from ..kinematics.transforms import inv_T
from ..measurements import Measurements
from ..robots import builtin_names, load_robot
from .identify import ERROR_MODEL_REGISTRY, Weights, fit_rig
from .joint_errors import JOINT_ERROR_REGISTRY
from .levels import DEFAULT_LEVEL
from .methods import METHOD_REGISTRY

__all__ = [
    "QualityWarning",
    "StrictQualityError",
    "Thresholds",
    "GeometryChange",
    "check_fit",
    "geometry_change",
    "workspace_scale",
    "arm_reach",
    "complete_count",
    "UNTRUSTED_CODES",
    "BLOCK_MISFIT_SIGMA0",
    "block_misfit",
    "untrusted",
]

#: Warning codes that say the input is wrong (another length or angle unit, another robot, data
#: the calibrated arm does not explain): a fit kincal does not trust (module docstring).
UNTRUSTED_CODES = ("length-unit", "angle-unit", "wrong-robot", "misfit", "block-misfit")
#: A stacked fit's file whose weighted residual RMS is above this *and* whose residuals exceed a real
#: arm's errors is a ``block-misfit`` (:func:`block_misfit`; the module docstring says why 30).
BLOCK_MISFIT_SIGMA0 = 30.0


def untrusted(warnings) -> list:
    """The warnings among ``warnings`` (:class:`QualityWarning`) that make a fit one kincal does
    not trust: a wrong input rather than a mediocre arm (:data:`UNTRUSTED_CODES`)."""
    return [w for w in warnings if w.code in UNTRUSTED_CODES]


def block_misfit(contribution: dict, thresholds: Thresholds | None = None) -> str | None:
    """How a stacked fit's file misses the calibrated arm beyond its σ and a real arm's errors, or None.

    ``contribution``: :func:`kincal.calibration.observe.block_contribution`'s dict (``sigma0``,
    ``rms_after`` per unit). A file is a ``block-misfit`` when its σ0 exceeds
    :data:`BLOCK_MISFIT_SIGMA0` and its RMS in mm exceeds ``misfit_mm`` or in rad ``axis_rad``
    (module docstring); the text names the RMS that does.
    """
    th = thresholds or Thresholds()
    if not contribution["sigma0"] > BLOCK_MISFIT_SIGMA0:
        return None
    rms = contribution.get("rms_after") or {}
    if rms.get("mm", 0.0) > th.misfit_mm:
        return f"{rms['mm']:.3g} mm RMS (a real arm's errors: below {th.misfit_mm:.3g} mm)"
    if rms.get("rad", 0.0) > th.axis_rad:
        return f"{np.rad2deg(rms['rad']):.3g}° RMS (a real arm's errors: below {np.rad2deg(th.axis_rad):.3g}°)"
    return None


@dataclass(frozen=True)
class QualityWarning:
    """One problem with a calibration.

    Attributes
    ----------
    code : str
        Stable identifier: ``not-converged``, ``sigma0``, ``geometry``, ``misfit``,
        ``length-unit``, ``angle-unit``, ``wrong-robot``, ``block-misfit``, ``incomplete-model``,
        ``conversion-loss``, ``joint-limits``, ``outliers``.
    message : str
        One line: what is wrong, the numbers that show it, what is likely the cause and what
        to check.
    """

    code: str
    message: str

    def __str__(self) -> str:
        return f"[{self.code}] {self.message}"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Thresholds:
    """Limits of a plausible calibration; see the module docstring for the physics behind them.

    Attributes
    ----------
    sigma0 : a-posteriori σ of unit weight above which the fit is flagged.
    length_mm, length_reach_fraction : a length moved by more than
        ``length_mm + length_reach_fraction · reach`` is flagged, mm.
    axis_rad : largest plausible change of an axis direction (twist / tilt), rad.
    zero_rad : largest plausible change of a revolute joint zero, rad.
    conversion_mm, conversion_rad : largest acceptable FK loss of a model conversion.
    transmission_rad : largest plausible first-harmonic transmission error of a joint, rad: a
        gear's eccentricity is tens of µrad; a strain-wave gear's whole transmission error is
        about 1 arc-minute (0.3 mrad).
    misfit_mm, misfit_reach_fraction : a calibrated arm that still misses the measured positions by
        more than ``misfit_mm + misfit_reach_fraction · reach`` (RMS) is a ``misfit``, mm.
    """

    sigma0: float = 3.0
    length_mm: float = 5.0
    length_reach_fraction: float = 0.005
    axis_rad: float = float(np.deg2rad(2.0))
    zero_rad: float = float(np.deg2rad(3.0))
    conversion_mm: float = 1e-3
    conversion_rad: float = 1e-6
    transmission_rad: float = 2e-3
    misfit_mm: float = 5.0
    misfit_reach_fraction: float = 0.005

    def length_limit(self, reach_mm: float) -> float:
        """Largest plausible length change for an arm of ``reach_mm``, mm."""
        return self.length_mm + self.length_reach_fraction * reach_mm

    def misfit_limit(self, reach_mm: float) -> float:
        """Largest position RMS (mm) a calibrated arm of ``reach_mm`` may leave: all of a real arm's
        errors together (by default the same 5 mm + 0.5 % of the reach as :meth:`length_limit`)."""
        return self.misfit_mm + self.misfit_reach_fraction * reach_mm


def complete_count(joint_types, error_model: str) -> int:
    """Parameters of a complete, minimal model: N = 4R + 2P + 6 (3 fewer for position-only data)."""
    jt = tuple(joint_types)
    # Without orientation rows the target's orientation in the flange (3 coordinates) is not determined.
    undetermined = 0 if ERROR_MODEL_REGISTRY[error_model].orientation else 3
    return 4 * jt.count("R") + 2 * jt.count("P") + 6 - undetermined


def arm_reach(model: KinematicModel, limits: np.ndarray | None = None, n: int = 1000) -> float:
    """Largest distance from joint 1's axis point to the flange over ``n`` evenly spread configurations, mm."""
    lim = (np.array([[-np.pi, np.pi] if t == "R" else [0.0, 0.0] for t in model.joint_types])
           if limits is None else np.asarray(limits, float))
    q = spread_samples(lim[:, 0], lim[:, 1], n)
    flange = model.with_frames(tool=np.eye(4)).fk(q)[:, :3, 3]
    p1 = model.joint_axes()[0][0]
    return float(np.linalg.norm(flange - p1, axis=1).max())


@dataclass(frozen=True)
class GeometryChange:
    """Largest change of an arm's geometry from nominal, per kind, with the parameter it is in.

    Compared as Hayati-MDH tables of links 1 … n−1 in the robot base frame (the last link is the
    flange, which only ``flange_T_target`` sees). Lengths (``d``, ``a``) in mm, axis directions
    (``alpha``, ``beta``) and revolute joint zeros (``theta``) in rad.
    """

    length_mm: float
    length_name: str
    axis_rad: float
    axis_name: str
    zero_rad: float
    zero_name: str


def geometry_change(nominal: KinematicModel, identified: KinematicModel) -> GeometryChange:
    """Largest length, axis-direction and joint-zero change of ``identified`` from ``nominal``.

    Both models must share the base frame (the robot base); their tools are ignored.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # near-parallel-axes notes of the conversion do not matter here
        ref = to_hayati_mdh(nominal.with_frames(tool=np.eye(4)))
        ident = to_hayati_mdh(identified.with_frames(tool=np.eye(4)), reference=ref)
    n = nominal.n_joints
    # A prismatic axis parallel to the next axis has no DH common normal: a few µrad of tilt put
    # its foot metres away, so θ_i, d_i, a_i (where and how long the normal is), θ_{i+1} and
    # d_{i+1} (the normal's foot on the next axis) are arbitrary, and none is a geometric change.
    # What is geometric there is where the next axis lies: compared directly, as the distance of
    # the nominal axis line's point from the identified line (both at q = 0, robot base frame).
    p0, u = nominal.joint_axes()
    pairs = [i for i in range(1, n) if nominal.joint_types[i - 1] == "P"
             and np.arccos(min(1.0, abs(u[i - 1] @ u[i]))) < PARALLEL_THRESHOLD_RAD]
    free = {f"{k}{i + j}" for i in pairs for k, j in (("theta", 0), ("d", 0), ("a", 0), ("theta", 1), ("d", 1))}
    best = {"length": (0.0, ""), "axis": (0.0, ""), "zero": (0.0, "")}
    if pairs:
        p1, u1 = identified.with_frames(tool=np.eye(4)).joint_axes()
        for i in pairs:
            off = p0[i] - p1[i]
            d = float(np.linalg.norm(off - (off @ u1[i]) * u1[i]))
            if not np.isfinite(d):
                d = np.inf
            if d > best["length"][0]:
                best["length"] = (d, f"joint {i + 1}'s axis line")
    for name, unit, v0, v1 in zip(ref.param_names, ref.param_units, ref.params, ident.params):
        stem = name.rstrip("0123456789")
        idx = name[len(stem):]
        if not idx or int(idx) >= n or name in free:  # base/tool, the flange link, undefined angles
            continue
        if unit == "rad":
            d = abs(float(np.angle(np.exp(1j * (v1 - v0)))))
            kind = "zero" if stem == "theta" and nominal.joint_types[int(idx) - 1] == "R" else "axis"
        else:
            d = abs(float(v1 - v0))
            kind = "length"
        if not np.isfinite(d):
            d = np.inf
        if d > best[kind][0]:
            best[kind] = (d, name)
    return GeometryChange(best["length"][0], best["length"][1], best["axis"][0], best["axis"][1],
                          best["zero"][0], best["zero"][1])


def workspace_scale(model: KinematicModel, meas: Measurements) -> float:
    """Scale of the measured target cloud relative to ``model``'s flange cloud at the same joints.

    The least-squares similarity scale (Umeyama) between the two point clouds, independent of
    the unknown tracker frame. The target's offset from the flange (~0.1 m) biases it by a few
    percent at most; a unit error shows as a factor (0.001: metres written as mm).
    """
    P = model.with_frames(tool=np.eye(4)).fk(meas.q)[:, :3, 3]
    Q = np.asarray(meas.position, float)
    P, Q = P - P.mean(0), Q - Q.mean(0)
    var_p = float(np.sum(P * P))
    if var_p <= 0.0:
        return float("nan")
    U, s, Vt = np.linalg.svd(P.T @ Q)
    sign = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return float((s[0] + s[1] + sign * s[2]) / var_p)


#: Length-unit mix-ups, as the scale factor they put on the measured cloud.
_UNIT_FACTORS = (
    (1e-3, "tracker positions in metres written as mm (or a robot file in µm)"),
    (1e-1, "tracker positions in cm written as mm"),
    (1 / 25.4, "tracker positions in inches written as mm"),
    (1e3, "a robot file with lengths in metres read as mm (or tracker positions in µm)"),
    (10.0, "a robot file with lengths in cm read as mm"),
    (25.4, "a robot file with lengths in inches read as mm"),
)


def _rig_rms(model: KinematicModel, meas: Measurements, weights, error_model: str) -> float:
    """Position RMS (mm) of ``model`` with its best rig frames; inf if the fit fails."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, fitted = fit_rig(model, meas, weights, error_model, max_iter=30)
        e = meas.position - fitted.fk(meas.q)[:, :3, 3]
    except (ValueError, np.linalg.LinAlgError, KincalInputError):
        return float("inf")
    rms = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    return rms if np.isfinite(rms) else float("inf")


#: Poses the diagnosis of causes uses at most (evenly spaced through the data).
_DIAGNOSIS_POSES = 2000


def _diagnose(robot, meas: Measurements, weights, error_model: str, rms_nominal: float,
              plausible_mm: float) -> list[QualityWarning]:
    """Named causes of a calibration far from nominal, where the data show them.

    A length-unit factor in the workspace scale is decisive by itself. Otherwise an alternative
    explanation (other angle unit, another built-in arm) is named only if it makes the nominal
    arm fit within ``plausible_mm`` RMS and 10× better than as given.
    """
    if meas.n_poses > _DIAGNOSIS_POSES:  # the evidence is as clear on an even subset, and far cheaper
        idx = np.linspace(0, meas.n_poses - 1, _DIAGNOSIS_POSES).astype(int)
        meas, weights = meas.subset(idx), Weights(weights.sigma_p[idx], weights.sigma_r[idx])
    s = workspace_scale(robot.model, meas)
    scale_off = bool(np.isfinite(s) and s > 0 and abs(np.log(s)) > np.log(1.25))
    if scale_off:
        f, what = min(_UNIT_FACTORS, key=lambda fw: abs(np.log(s / fw[0])))
        if abs(np.log(s / f)) < np.log(1.15):
            return [QualityWarning("length-unit", f"the measured workspace is {s:.4g}× the size of the nominal "
                                                  f"{robot.name}'s: this looks like {what} — convert the positions "
                                                  "to mm")]

    def better(alt):
        return alt < plausible_mm and alt < 0.1 * rms_nominal

    out = []
    rev = np.array([t == "R" for t in robot.model.joint_types])
    if rev.any():
        q_controller = robot.to_controller_joints(meas.q)  # the unit mix-up happens in the file's values
        for factor, what, opt in ((np.pi / 180.0, "degrees read as radians", "deg"),
                                  (180.0 / np.pi, "radians read as degrees", "rad")):
            q = q_controller.copy()
            q[:, rev] *= factor
            alt = _rig_rms(robot.model, replace(meas, q=robot.to_model_joints(q)), weights, error_model)
            if better(alt):
                out.append(QualityWarning("angle-unit", f"the joint values look like {what}: the nominal "
                                                        f"{robot.name} fits them with {alt:.3g} mm RMS when "
                                                        f"reinterpreted, {rms_nominal:.3g} mm as read — check "
                                                        f"the unit of the q columns (--angle-unit {opt})"))
                break

    fits = []
    for name in builtin_names():
        other = load_robot(name)
        if name == robot.name or tuple(other.model.joint_types) != tuple(robot.model.joint_types):
            continue
        fits.append((_rig_rms(other.model, meas, weights, error_model), name))
    if fits and better(min(fits)[0]):
        alt, name = min(fits)
        out.append(QualityWarning("wrong-robot", f"the data fit the built-in {name} with {alt:.3g} mm RMS, "
                                                 f"the nominal {robot.name} only with {rms_nominal:.3g} mm — "
                                                 "check --robot"))
    if not out and scale_off:
        out.append(QualityWarning("length-unit", f"the measured workspace is {s:.3g}× the size of the nominal "
                                                 f"{robot.name}'s — check the unit of x,y,z and --robot"))
    return out


def _noise_text(meas: Measurements, weights, error_model: str) -> str:
    def describe(values, column, unit, fmt):
        v = np.asarray(values, float)
        src = (f"from the file's {column} column" if getattr(meas, column) is not None
               else f"kincal's default, the file has no {column} column")
        val = f"{np.median(v):{fmt}}" if np.ptp(v) == 0 else f"median {np.median(v):{fmt}}"
        return f"{column} {val} {unit} {src}"

    text = describe(weights.sigma_p, "sigma_p", "mm", ".3g")
    if ERROR_MODEL_REGISTRY[error_model].orientation:
        text += ", " + describe(weights.sigma_r, "sigma_r", "rad", ".2g")
    return text


def check_fit(res, meas: Measurements, weights=None, thresholds: Thresholds | None = None) -> list[QualityWarning]:
    """All quality warnings of the calibration ``res`` fitted to ``meas`` (empty: nothing found).

    Parameters
    ----------
    res : Calibration
        From :func:`kincal.calibration.calibrate.calibrate`.
    meas : Measurements
        The poses it was fitted to.
    weights : Weights, optional
        The weights it used (default: from ``meas``, as the pipeline does).
    thresholds : Thresholds, optional

    Raises
    ------
    KincalInputError
        When the conversion of the identified model (``paper-zrm-mdh``'s CPA) loses more than
        the whole calibration changed: the converted model is then further from the identified
        arm than the uncalibrated nominal, which is no calibration (exit status 2, no output).
    """
    th = thresholds or Thresholds()
    weights = weights or Weights.from_measurements(meas)
    robot, fit, an = res.nominal_robot, res.fit, res.analysis
    error_model = res.options.get("error_model") or an.error_model
    out: list[QualityWarning] = []

    if not fit.converged:
        out.append(QualityWarning("not-converged", f"the identification did not converge ({fit.message}); the "
                                                   "parameters are not a least-squares solution — check the data "
                                                   "for outliers and the --robot, or raise --max-iter"))

    reach = arm_reach(robot.model, robot.limits)
    # Conversion first: a gross loss is an error, not a warning.
    if res.conversion_discrepancy is not None:
        dp, dr = res.conversion_discrepancy
        if dp > th.conversion_mm or dr > th.conversion_rad:
            limit = th.length_limit(reach)
            if dp > limit:
                raise KincalInputError(f"method {res.method}: its conversion to {res.model.convention} moves the "
                                       f"tool by up to {dp:.4g} mm from the identified arm over {robot.name}'s joint "
                                       f"range, more than any real arm differs from its nominal ({limit:.3g} mm): "
                                       "the paper's CPA conversion only suits arms like the TX60 it was designed for",
                                       hint="use --method zrm-mdh (exact conversion)")
            out.append(QualityWarning("conversion-loss", f"the conversion to {res.model.convention} moves the tool "
                                                         f"by up to {dp:.3g} mm / {dr:.3g} rad from the identified "
                                                         "arm over the joint range — use --method zrm-mdh for an "
                                                         "exact conversion"))

    geometry = getattr(res.identified_model, "geometry", res.identified_model)  # a JointErrorModel's rigid arm
    robot_frame = geometry.with_frames(base=inv_T(res.tracker_T_base) @ geometry.base)
    try:
        g = geometry_change(robot.model, robot_frame)
    except (ValueError, np.linalg.LinAlgError):
        g = GeometryChange(np.inf, "the link table", np.inf, "the link table", np.inf, "the link table")
    moved = []
    if g.length_mm > th.length_limit(reach):
        moved.append(f"{g.length_name} by {g.length_mm:.4g} mm")
    if g.axis_rad > th.axis_rad:
        moved.append(f"{g.axis_name} by {np.rad2deg(g.axis_rad):.3g}°")
    if g.zero_rad > th.zero_rad:
        moved.append(f"{g.zero_name} by {np.rad2deg(g.zero_rad):.3g}°")
    high_sigma = fit.sigma0 > th.sigma0
    if high_sigma:
        out.append(QualityWarning("sigma0", f"σ0 = {fit.sigma0:.3g}: the residuals are {fit.sigma0:.3g}× the assumed "
                                            f"noise ({_noise_text(meas, weights, error_model)}): the model does "
                                            "not explain the data (incomplete model, outliers, thermal, compliance or "
                                            "transmission errors) or the stated noise is too optimistic"))
    if moved:
        out.append(QualityWarning("geometry", f"the identified geometry moved further from the nominal {robot.name} "
                                              f"than a real arm's errors ({'; '.join(moved)}; limits "
                                              f"{th.length_limit(reach):.3g} mm, {np.rad2deg(th.axis_rad):.3g}°, "
                                              f"{np.rad2deg(th.zero_rad):.3g}°) — check the length and angle units "
                                              "and --robot"))
    rms_after = float(res.fit_stats.get("after", {}).get("pos_rms", np.nan)) if res.fit_stats else np.nan
    if rms_after > th.misfit_limit(reach):
        out.append(QualityWarning("misfit", f"the calibrated arm still misses the measured positions by "
                                            f"{rms_after:.4g} mm RMS, more than all of a real arm's errors "
                                            f"({th.misfit_limit(reach):.3g} mm): these do not look like "
                                            f"measurements of the {robot.name} in mm — check the units of x,y,z "
                                            "and q, the joint columns and --robot"))
    rms_nominal = float(res.fit_stats.get("before", {}).get("pos_rms", np.nan)) if res.fit_stats else np.nan
    if not np.isfinite(rms_nominal):
        rms_nominal = _rig_rms(res.before, meas, weights, error_model)
    # Every cause the diagnosis can name (length unit, angle unit, robot) leaves the nominal arm far
    # from the data; when it fits within a real arm's error there is nothing to find.
    if rms_nominal > th.length_limit(reach):
        out.extend(_diagnose(robot, meas, weights, error_model, rms_nominal, th.length_limit(reach)))

    for kind in getattr(res.identified_model, "kinds", ()):  # the joint-error terms' own checks
        check = JOINT_ERROR_REGISTRY[kind].checks
        if check is not None:
            out.extend(check(res, th))
    expected = complete_count(robot.model.joint_types, error_model)
    # Joint-error coordinates (compliance, transmission) do not make an incomplete geometry complete.
    extra = set(getattr(res.identified_model, "joint_error_names", ()))
    geo_rank = an.rank - sum(n in extra for n in an.kept)
    # A level short of the complete model (registration, joint-offsets) is incomplete by choice; so is
    # --level auto's choice (a simpler level, or the coordinates its test drops).
    ms = res.options.get("model_selection")
    level = res.options.get("level", DEFAULT_LEVEL)
    if ms is not None and (ms["chosen"] in (DEFAULT_LEVEL, "reduced") or ms["chosen"].startswith(("map-", "ard-"))):
        level, geo_rank = DEFAULT_LEVEL, geo_rank + len(ms["dropped"])
    if geo_rank < expected and level == DEFAULT_LEVEL:
        why = _incomplete_reason(res, expected)
        out.append(QualityWarning("incomplete-model", f"rank {geo_rank} is below the complete-model count "
                                                      f"N = {expected} for {robot.name} ({why})"))

    q_controller = robot.to_controller_joints(meas.q)  # limits are on the controller's joints
    outside = robot.limit_violation(q_controller)
    if outside is not None:
        i, j, n_out, text, hint = outside
        where = f"{meas.source}, " if meas.source else ""
        out.append(QualityWarning("joint-limits", f"{where}{meas.label(i)}, column q{j + 1}: {text} ({n_out} pose(s) "
                                                  f"outside) — {hint} and --robot"))
    if fit.outlier_rows:
        label = {int(row): meas.label(i) for i, row in enumerate(meas.rows)}  # "line 12 (P07)" where named
        rows = ", ".join(label.get(row, f"line {row}")[5:] for row in fit.outlier_rows[:10])
        rows += " …" if len(fit.outlier_rows) > 10 else ""
        where = f" of {meas.source}" if meas.source else ""
        robust = res.options.get("loss", "linear") != "linear"
        out.append(QualityWarning("outliers", f"outlier poses at lines {rows}{where} ({len(fit.outlier_rows)} of "
                                              f"{meas.n_poses}) — check them" +
                                              ("; the robust loss down-weights them" if robust
                                               else ", or fit with a robust --loss")))
    return out


def _incomplete_reason(res, expected: int) -> str:
    method, an = METHOD_REGISTRY[res.method], res.analysis
    if method.paper:
        return "the paper's variant identifies the geometry only, with the rig frames fixed"
    n_fixed = len(res.options.get("fixed") or ())
    if n_fixed and expected - an.rank <= n_fixed:
        return f"{n_fixed} coordinate(s) fixed by --fix"
    if method.convention == "dh":
        return "standard DH cannot represent errors of (nearly) parallel axes — use zrm, hayati-mdh or poe"
    model = res.nominal_robot.model
    u = model.joint_axes()[1]
    prismatic_parallel = [i + 1 for i in range(model.n_joints - 1) if model.joint_types[i] == "P"
                          and np.arccos(min(1.0, abs(u[i] @ u[i + 1]))) < PARALLEL_THRESHOLD_RAD]
    if method.convention == "hayati-mdh" and prismatic_parallel:
        j = prismatic_parallel[0]
        return (f"joint {j} is prismatic and parallel to joint {j + 1}: Hayati MDH has no β for a prismatic joint, "
                "so it cannot represent that pair's tilt — use zrm, zrm-mdh or poe")
    return "the poses do not excite every parameter — spread them over more of the workspace and joint range"
