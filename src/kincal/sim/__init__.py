"""The digital twin: perturbed arms (geometry, gravity, transmission), the tracker rig and its noise,
the ground truth, the paper's experiment.

* the true arm: geometric errors (:func:`perturb_model`), gravity compliance (:class:`Compliance`),
  joint transmission error (:class:`Transmission`), joint backlash along a test run's sequence
  (:class:`Backlash`), CAD-like dynamics (:func:`cad_dynamics`);
* the rig: where the tracker and the probe are and how noisy they are (:class:`Rig`), placed for
  any arm (:func:`twin_rig`, :func:`experiment_regions`);
* the ground truth and its measurements (:class:`Truth`, :func:`measure`);
* :mod:`kincal.sim.instruments` — the same twin observed by a ballbar, a length bar, planes,
  cones or a camera (:func:`simulate_instrument`; :func:`instrument_trial` fits and scores them;
  :func:`instrument_counts` counts what each determines of an arm);
* :mod:`kincal.sim.simulate` — simulated calibration data sets (:func:`simulate_sets`); the module
  is listed here as itself, because it also defines a function ``simulate``
  (``from kincal.sim.simulate import simulate``);
* :mod:`kincal.sim.tree` — a kinematic tree's twin: a true tree (:func:`perturb_tree`), its frames
  measured (:func:`measure_frame`), the tree fit against each chain alone (:func:`tree_trial`);
* the seed paper's experiment (:func:`run_experiment`), compensation checked on the true arm
  (:func:`compensation_trial`), the twin in a cell with a world frame from reference nests
  (:func:`world_trial`), and simulated ISO 9283 runs (:func:`simulate_iso9283`).

The names load on first use (PEP 562): a command that simulates one data set does not load the
experiment and ISO 9283 machinery.
"""

from __future__ import annotations

from .._lazy import lazy_face

_HOMES = {
    # the true arm
    "GeometricErrors": "errors",
    "perturb_model": "errors",
    "perturb_tree": "tree",
    "measure_frame": "tree",
    "tree_trial": "tree",
    "STANDARD_GRAVITY": "gravity",
    "DEFAULT_MASS_PER_PAYLOAD": "gravity",
    "DEFAULT_STIFFNESS_NM_PER_RAD": "gravity",
    "Compliance": "gravity",
    "gravity_torques": "gravity",
    "gravity_deflection": "gravity",
    "DEFAULT_TRANSMISSION_URAD": "transmission",
    "DEFAULT_TRANSMISSION_PHASE_DEG": "transmission",
    "Transmission": "transmission",
    "Backlash": "backlash",
    "MAX_BACKLASH_RAD": "backlash",
    "cad_dynamics": "dynamics",
    # the rig and where it stands
    "Rig": "rig",
    "random_rig": "rig",
    "PAPER_ROBOT": "workspace",
    "ExperimentRegions": "workspace",
    "carrier_joints": "workspace",
    "experiment_regions": "workspace",
    "experiment_rig": "workspace",
    "twin_rig": "workspace",
    # ground truth and simulated data sets
    "Truth": "truth",
    "measure": "truth",
    "truth_to_dict": "truth",
    "truth_from_dict": "truth",
    "simulate_sets": "simulate",
    "seed_sequence": "simulate",
    # other instruments than the tracker
    "SIMULATORS": "instruments",
    "SIMULATED_INSTRUMENTS": "instruments",
    "instrument_twin": "instruments",
    "simulate_instrument": "instruments",
    "held_out_error": "instruments",
    "instrument_trial": "experiment",
    "instrument_counts": "identifiability",
    # experiments
    "PAPER": "experiment",
    "run_trial": "experiment",
    "run_experiment": "experiment",
    "summary_table": "experiment",
    "transmission_study": "experiment",
    "true_model_at_commanded": "experiment",
    "edge_joints": "compensation",
    "score_compensation": "compensation",
    "compensation_trial": "compensation",
    "world_trial": "world",
    "IsoSimulation": "iso9283",
    "measure_iso9283": "iso9283",
    "simulate_iso9283": "iso9283",
    "simulated_evaluation": "iso9283",
    "DEFAULT_REPEATABILITY_MM": "iso9283",
    "TRACKER_SHORT_TERM_SIGMA_MM": "iso9283",
}
# Listed as itself: it defines the function ``simulate`` too, which must not hide the module.
_MODULES = ("simulate",)
__all__ = [*_MODULES, *sorted(_HOMES)]
__getattr__, __dir__ = lazy_face(__name__, _HOMES, globals(), _MODULES)
