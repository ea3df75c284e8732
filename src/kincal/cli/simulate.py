"""``kincal simulate`` (the digital twin's measurements) and ``kincal demo`` (the paper's experiment)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import KincalInputError
from ..io.outputs import Outputs
from .app import cli
from .common import (
    FLOOR,
    KEEP_OUT,
    XACRO_ARG,
    LibraryChoice,
    Table,
    arm_space_text,
    console,
    err_console,
    fail,
    load_robot,
    note,
    parse_arm_space,
    parse_region,
)
from .iso9283 import path_kinds

__all__ = ["simulate_cmd", "demo_cmd"]


#: Random joint configurations the pose sampler may draw for one simulate run (~300 000 a second).
_MAX_DRAWS = 100_000_000


def _instruments():
    from .simulate_instruments import instrument_names

    return instrument_names()


def _plane_readings():
    from ..sim.instrument_scenes import PLANE_READINGS

    return PLANE_READINGS


_INSTRUMENT_HELP = ("the instrument observing the twin: the laser tracker (its measurements, the default) or one of "
                    "the instruments of docs/instruments.md, simulated with its own geometry")
_PLANE_READING_HELP = ("plane-contact: a distance sensor reading 0–50 mm (sensor, the default) or a touch probe's "
                       "3 mm ball (probe: one offset per plane, which leaves the arm's scale open)")


def _check_compliance(robot) -> None:
    """--compliance needs the simulator's default stiffness and masses to fit the arm: one clear line if not."""
    from ..sim.gravity import Compliance

    try:
        Compliance.for_robot(robot)
    except ValueError as exc:
        raise KincalInputError(f"--compliance: {exc}",
                               hint="simulate this arm without --compliance, or its compliance through the Python "
                                    "API (kincal.sim.simulate.Compliance with stiffness= and link_masses_kg=)"
                               ) from None


def _sampler_budget(robot, region, n_poses: int, floor_mm=0.0, keep_out=()) -> int:
    """Draws the sampler needs for ``n_poses`` in ``region``, from a pilot batch; fails before any work
    with a clear line when the region yields no or too few poses."""
    import numpy as np

    from ..robots.workspace import SamplingError, sample_poses

    pilot = 16384
    try:
        _, stats = sample_poses(robot, 1, np.random.default_rng(0), region=region, max_tries=pilot, batch=pilot,
                                return_stats=True, floor_mm=floor_mm, keep_out=keep_out)
    except SamplingError:
        raise KincalInputError(f"--region: {region.describe()} yields no valid pose of {robot.name} in {pilot} "
                               f"random configurations{arm_space_text(floor_mm, keep_out)} (out of reach, or only "
                               "near singularities)", hint="move the --region closer to the robot or enlarge it"
                               + (", lower the --floor" if floor_mm is not None else "")) from None
    except ValueError as e:  # a keep-out box on the robot's foot
        raise KincalInputError(f"--keep-out: {e}", hint="give keep-out boxes in the base frame, mm, away from the "
                                                        "robot's base") from None
    rate = stats["accepted"] / stats["tries"]
    need = int(np.ceil(2.0 * n_poses / rate)) + pilot  # 2×: the pilot has no probe offset and is a sample
    if need > _MAX_DRAWS:
        most = int((_MAX_DRAWS - pilot) * rate / 2.0)
        raise KincalInputError(f"{n_poses} poses (--poses plus --validation) in {region.describe()}: only "
                               f"{100 * rate:.2g} % of random configurations of {robot.name} land there, so with "
                               f"the sampler's 2× safety margin about {need:.3g} random draws would be needed, more "
                               f"than the limit of {_MAX_DRAWS:.0e}",
                               hint=f"ask for at most {most} poses in all, or enlarge the region")
    return max(need, 1_000_000)


@cli.command("simulate")
@click.option("--robot", required=True, help="built-in name, robot file or CAL.json")
@click.option("--poses", type=click.IntRange(1, 10_000_000), help="number of poses (not with --iso9283)")
@click.option("--seed", default=1, show_default=True, type=click.IntRange(0, None), help="random seed (≥ 0)")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--truth", type=click.Path(dir_okay=False), default=None, help="write the ground truth (JSON)")
@click.option("--region", default=None, help="cube:CX,CY,CZ,SIDE in mm (base frame), or centre/up/down/left/right;"
                                             " default the paper's 1000 mm cube at (550, 0, 550) on the TX60, "
                                             "the arm's own box on other arms (spanning a track)")
@click.option("--no-orientation", is_flag=True, help="position-only data (a single SMR)")
@click.option("--compliance", is_flag=True, help="add gravity-induced joint deflection")
@click.option("--transmission", is_flag=True, help="add joint transmission errors (gear eccentricity: 30–80 µrad first "
                                                   "harmonic per revolute joint, 5–10 µrad second harmonic)")
@click.option("--validation", type=click.IntRange(0, 10_000_000), default=0,
              help="also write this many held-out poses of the same arm to OUTPUT's '-val' sibling")
@click.option("--iso9283", is_flag=True, help="an ISO 9283 pose test run instead (pose_id, cycle columns) of the "
                                              "--region cube or the largest cube; same arm and rig as the seed's")
@click.option("--cycles", default=30, show_default=True, type=click.IntRange(2, 100_000), help="--iso9283 cycles")
@click.option("--multidirectional", is_flag=True, help="with --iso9283: the multi-directional test (vAP)")
@click.option("--path", "iso_path", type=LibraryChoice(path_kinds), default=None,
              help="with --iso9283: the tracker's stream of a test path (line or circle), --cycles times")
@click.option("--backlash-mrad", "backlash", multiple=True, metavar="J=VALUE[,J=VALUE…]",
              help="with --iso9283: joint J's backlash (lost motion), mrad: the joint lags VALUE/2 behind its "
                   "command, the side depending on the direction it arrives from; J = 1…n or 'all'; repeatable")
@click.option("--load-kg", type=float, default=None, metavar="KG",
              help="with --iso9283 --compliance: the payload the twin carries through the test, kg (its gravity "
                   "sag; the link masses stay those of the rated payload); a pose run states it in a load_kg column")
@click.option("--instrument", default="tracker", show_default=True, type=LibraryChoice(_instruments),
              help=_INSTRUMENT_HELP)
@click.option("--plane-reading", type=LibraryChoice(_plane_readings), default=None, help=_PLANE_READING_HELP)
@FLOOR
@KEEP_OUT
@XACRO_ARG
def simulate_cmd(robot, poses, seed, output, truth, region, no_orientation, compliance, transmission, validation,
                 iso9283, cycles, multidirectional, iso_path, backlash, load_kg, instrument, plane_reading, floor,
                 keep_out):
    """Simulate laser-tracker measurements of a perturbed ROBOT (the digital twin), or another instrument's.

    Every tracker pose keeps the arm above --floor (default the base plane) and out of --keep-out boxes."""
    if instrument != "tracker":
        if iso9283 or region or no_orientation or compliance or transmission or backlash or keep_out or floor != "0":
            fail(f"--instrument {instrument} takes --poses, --seed, --validation and --truth, not --iso9283, "
                 "--region, --no-orientation, --compliance, --transmission, --backlash-mrad, --floor or --keep-out "
                 "(the instrument "
                 "stands where its geometry puts it, around the arm's own box)")
        if poses is None:
            fail("missing option --poses (the number of robot poses to simulate)")
        from .simulate_instruments import simulate_instrument_files

        return simulate_instrument_files(robot, instrument, poses, seed, output, truth, validation, plane_reading)
    if plane_reading is not None:
        fail("--plane-reading is an option of --instrument plane-contact")
    floor_mm, avoid = parse_arm_space(floor, keep_out)
    if (multidirectional or iso_path) and not iso9283:
        fail(f"--{'path' if iso_path else 'multidirectional'} is an option of --iso9283")
    if multidirectional and iso_path:
        fail("--path and --multidirectional exclude each other")
    if backlash and not iso9283:
        fail("--backlash-mrad is an option of --iso9283: a joint's lost motion shows in the sequence of a test run "
             "(the poses of a calibration set have no order)")
    if load_kg is not None and not (iso9283 and compliance):
        fail("--load-kg is an option of --iso9283 --compliance: the payload of the twin's gravity model during a "
             "test (a rigid twin does not feel it)")
    if iso9283:
        if poses is not None or validation or transmission:
            fail("--iso9283 takes --cycles, not --poses, --validation or --transmission")
        from .iso9283 import simulate_run

        return simulate_run(robot, seed, output, truth, region, no_orientation, cycles, floor_mm, avoid,
                            multidirectional, iso_path, backlash, compliance, load_kg)
    if poses is None:
        fail("missing option --poses (the number of poses to simulate)")
    from ..fileio import atomic_write_text
    from ..io.measurements import write_measurements
    from ..sim.simulate import simulate_sets
    from ..sim.workspace import experiment_regions, twin_rig

    p = Path(output)
    vpath = p.with_name(p.stem + "-val" + p.suffix) if validation else None
    with Outputs(inputs=[robot]) as out:
        dest = out.file(output, "-o")
        vdest = out.file(vpath, "-o (its '-val' sibling for --validation)") if vpath else None
        tdest = out.file(truth, "--truth") if truth else None
        r = load_robot(robot)
        if compliance:
            _check_compliance(r)
        boxes = experiment_regions(r)
        reg = parse_region(region, boxes)
        sizes = [poses] + ([validation] if validation else [])
        budget = _sampler_budget(r, reg, sum(sizes), floor_mm, avoid)
        if transmission:
            from ..sim.transmission import Transmission

            transmission = Transmission.for_robot(r)
        try:
            sets, tr = simulate_sets(r, sizes, seed, region=reg, orientation=not no_orientation,
                                     compliance=compliance, transmission=transmission or None, max_tries=budget,
                                     rig=twin_rig(r, seed, boxes), floor_mm=floor_mm, keep_out=avoid)
        except ValueError as exc:  # e.g. a region the arm cannot reach
            raise KincalInputError(str(exc).split(";")[0],
                                   hint="move the --region closer to the robot or enlarge it") from None
        columns = write_measurements(dest, sets[0])
        if vdest:
            write_measurements(vdest, sets[1])
        if tdest:
            atomic_write_text(tdest, json.dumps(tr.to_dict(), indent=2) + "\n")
    replaced = {str(f) for f, was in out.published if was}

    def was_replaced(path) -> str:
        return " (replaced)" if str(Path(path).expanduser().absolute()) in replaced else ""

    kept = arm_space_text(floor_mm, avoid)
    msg = (f"wrote {poses} simulated poses of {r.name} (seed {seed}, {reg.describe()}{kept}; tracker frame) "
           f"to {output}{was_replaced(output)}")
    if vpath:
        msg += f"; {validation} held-out poses to {vpath}{was_replaced(vpath)}"
    if truth:
        msg += f"; truth to {truth}{was_replaced(truth)}"
    console.print(msg + f" — {columns}; target poses in the tracker frame", highlight=False, markup=False)
    if vpath and was_replaced(vpath):
        # A file the user never named was replaced: said as plainly as a replaced -o, on its own line.
        note(f"replaced the existing file {vpath}: --validation writes its held-out poses to -o's '-val' sibling "
             "(choose another -o to keep that file)")


@cli.command("demo")
@click.option("--seed", default=1, show_default=True, type=click.IntRange(0, None), help="random seed (≥ 0)")
@click.option("--trials", default=1, show_default=True, type=click.IntRange(1, 100_000),
              help="Monte Carlo over this many seeded twins (mean ± std)")
@click.option("--compliance", is_flag=True, help="also run with gravity compliance (non-geometric error)")
@click.option("--transmission", is_flag=True, help="also calibrate a twin with joint transmission errors, with and "
                                                   "without --transmission")
@click.option("--report", "report_dir", default="kincal-demo-report", show_default=True,
              type=click.Path(file_okay=False), help="report folder (HTML + PNG)")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(1, 256), help="local processes")
@click.option("--scheduler", default=None, help="dask.distributed scheduler address, tcp://host:port")
@click.option("--robot", default="staubli-tx60", show_default=True,
              help="built-in name or robot file: the arm of the simulated experiment (the paper's is the TX60; "
                   "other arms get sampling boxes and a tracker placement from their own workspace)")
@click.option("--instrument", default="tracker", show_default=True, type=LibraryChoice(_instruments),
              help="calibrate the twin with this instrument alone (one twin, printed, no report): before / after in "
                   "the instrument's own quantity, its noise floor and a tracker's result on the same arm")
@click.option("--poses", default=90, show_default=True, type=click.IntRange(6, 100_000),
              help="--instrument: robot poses of the instrument (and of the tracker it is compared with)")
@click.option("--plane-reading", type=LibraryChoice(_plane_readings), default=None, help=_PLANE_READING_HELP)
def demo_cmd(seed, trials, compliance, transmission, report_dir, workers, scheduler, robot, instrument, poses,
             plane_reading):
    """The seed paper's experiment (§5) on a simulated Stäubli TX60 (or --robot) + laser tracker."""
    import time

    if instrument != "tracker":
        if trials != 1 or compliance or transmission or scheduler:
            fail(f"--instrument {instrument} runs one twin: not with --trials, --compliance, --transmission or "
                 "--scheduler")
        from .simulate_instruments import demo_instrument

        demo_instrument(robot, instrument, poses, seed, plane_reading)
        return
    if plane_reading is not None:
        fail("--plane-reading is an option of --instrument plane-contact")

    t0 = time.perf_counter()
    with Outputs(inputs=[robot]) as out:
        stage = out.folder(report_dir, "--report")
        r = load_robot(robot)
        if compliance:
            _check_compliance(r)
        exp = _demo(seed, trials, compliance, workers, scheduler, r, transmission)
        from ..report import build_experiment_report

        build_experiment_report(exp, stage)
    console.print(f"report: {Path(report_dir) / 'index.html'} (whole demo {time.perf_counter() - t0:.1f} s)",
                  markup=False)


def _demo(seed, trials, compliance, workers, scheduler, robot, transmission=False) -> dict:
    from rich.console import Console as RichConsole
    from rich.progress import Progress

    from ..sim.experiment import run_experiment, summary_table

    with Progress(console=err_console.real, transient=True) as prog:
        task = prog.add_task("calibrating twins", total=trials * (2 if compliance else 1))
        done = [0]

        def tick(k, n):
            done[0] += 1
            prog.update(task, completed=done[0])

        exp = run_experiment(seed=seed, trials=trials, robot=robot, scheduler=scheduler, workers=workers,
                             progress=tick, iso9283=True)
        if compliance:
            exp_c = run_experiment(seed=seed, trials=trials, robot=robot, compliance=True, scheduler=scheduler,
                                   workers=workers, progress=tick)
            by = {m["key"]: m for m in exp_c["methods"]}
            geo = {m["key"]: m for m in exp["methods"]}["zrm-mdh"]["test"]["pos_mean"]
            exp["compliance"] = {"geometric_only": geo, "with_compliance": by["zrm-mdh"]["test"]["pos_mean"]}
    if transmission:
        from ..sim.experiment import transmission_study

        st = transmission_study(seed, robot)
        exp["transmission"] = {k: v for k, v in st.items() if k != "results"}
    if console.is_terminal():
        wide = RichConsole(width=max(console.width, 132))
        wide.print(summary_table(exp, "position"))
        wide.print(summary_table(exp, "orientation"))
    else:  # the same cells, tab-separated like every table off a terminal
        console.print(Table.from_rich(summary_table(exp, "position")))
        console.print(Table.from_rich(summary_table(exp, "orientation")))
    for s in (exp.get("skipped") or {}).values():
        console.print(f"{s['label']}: not applicable to {robot.name} — {s['reason']}", highlight=False)
    if "noise_floor" in exp:
        console.print(f"noise floor (complete model fitted from the true parameters): "
                      f"{exp['noise_floor']['pos_mean']:.4f} mm")
    paper_cpa = exp["conversion"].get("paper-zrm-mdh")
    console.print(f"exact conversion loss (zrm-mdh): {exp['conversion'].get('zrm-mdh', float('nan')):.2e} mm"
                  + (f"; paper CPA + T0: {paper_cpa:.3f} mm" if paper_cpa is not None else "")
                  + " (largest FK difference)")
    if "compensation" in exp:
        c = exp["compensation"]
        what = " (positions: fewer than six joints)" if c.get("targets") == "position" else ""
        console.print(f"compensation ({c['method']}) on the true arm at the {c['n_targets']} test targets{what}: "
                      f"{c['before']:.4f} mm with the nominal joints → {c['after']:.4f} mm compensated "
                      f"({100 * c['ok_fraction']:.0f} % of targets ok)")
    if "compliance" in exp:
        c = exp["compliance"]
        console.print(f"with gravity compliance: {c['with_compliance']:.4f} mm vs {c['geometric_only']:.4f} mm "
                      f"geometric-only — {c['with_compliance'] - c['geometric_only']:.4f} mm is non-geometric")
    if "transmission" in exp:
        t = exp["transmission"]
        console.print(f"with transmission errors (seed {t['seed']}, validation poses): {t['geometric_only']:.4f} mm "
                      f"geometric-only → {t['with_transmission']:.4f} mm with --transmission (floor "
                      f"{t['floor']:.4f} mm: {100 * t['gap_closed']:.0f} % of the gap closed); on the twin without "
                      f"them --transmission changes the error by {100 * t['null_change']:+.1f} %")
    console.print(exp.get("winner_line", ""))
    iso = exp.get("iso9283")
    if iso:
        b, a = iso["before"]["summary"], iso["after"]["summary"]
        console.print(f"ISO 9283 (P1–P5 × {iso['cycles']} cycles of the twin): AP_p up to {b['AP_p_max_mm']:.4f} mm "
                      f"before, {a['AP_p_max_mm']:.4f} mm after calibration (compensated commands); RP_l up to "
                      f"{a['RP_l_max_mm']:.4f} mm", highlight=False)
    return exp
