format: kincal-robot/1
name: puma560
manufacturer: Unimation
model: PUMA 560
description: Classic 6-axis arm, standard-DH model of Corke's Robotics Toolbox (pedestal included), lengths in metres
source: |
  Kinematic table of the Puma560 model in Peter Corke's Robotics Toolbox for Python,
  roboticstoolbox/models/DH/Puma560.py (github.com/petercorke/robotics-toolbox-python; the
  values below are those of the PyPI release roboticstoolbox-python 1.1.1, whose model includes
  the pedestal), standard DH with zero offsets:
  d = 26.45 in = 0.67183 m (mounting surface to shoulder axis), 0, 0.15005, 0.4318, 0, 0 m;
  a = 0, 0.4318, 0.0203, 0, 0, 0 m; alpha = 90, 0, -90, 90, -90, 0 deg. Joint limits from the same
  file's qlim: ±160, ±110, ±135, ±266, ±100, ±266 deg (the toolbox cites Wang & Chen, IEEE Trans.
  Robotics and Automation 7(4), 1991). The toolbox takes its kinematic parameters from Corke &
  Armstrong-Helouvry, "A search for consensus among model parameters reported for the PUMA 560
  robot", ICRA 1994. Releases differ in the limits: roboticstoolbox-python 1.5.0 uses
  qlim J2 [-45, 225], J3 [-225, 45], J4 [-110, 170] deg (as did an older file with d1 = 0.672 m);
  kincal keeps the 1.1.1 values above (tests/robots/test_reference_rtb.py accepts either set). The MATLAB
  toolbox's mdl_puma560 has
  d1 = 0 (no pedestal), so its z coordinates are 0.67183 m lower.
  No payload/reach/repeatability metadata: I found no checkable source for them.
  FK check at q = 0: flange at (0.4521, -0.15005, 1.10363) m (z = 0.4318 m without the pedestal).
convention: dh
units: {length: m, angle: deg}
base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
tool: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
joints:
  - name: J1
    type: revolute
    limits: [-160, 160]
    theta: 0
    d: 0.67183
    a: 0
    alpha: 90
  - name: J2
    type: revolute
    limits: [-110, 110]
    theta: 0
    d: 0
    a: 0.4318
    alpha: 0
  - name: J3
    type: revolute
    limits: [-135, 135]
    theta: 0
    d: 0.15005
    a: 0.0203
    alpha: -90
  - name: J4
    type: revolute
    limits: [-266, 266]
    theta: 0
    d: 0.4318
    a: 0
    alpha: 90
  - name: J5
    type: revolute
    limits: [-100, 100]
    theta: 0
    d: 0
    a: 0
    alpha: -90
  - name: J6
    type: revolute
    limits: [-266, 266]
    theta: 0
    d: 0
    a: 0
    alpha: 0
