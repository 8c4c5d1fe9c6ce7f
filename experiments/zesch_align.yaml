name: zesch_align
description: >-
  The pushing paper's alignment: push the part against a movable hexagonal reference
  R and turn it flat against R's front edge, from theta0 = 4 deg (|theta0| < 10 deg).
profile: simulated
seed: 1

# What the macros may know: a 500 x 500 x 200 um silicon block of 1.1 uN at the origin.
workpiece:
  shape:
    rectangle:
      width: "500 um"
      height: "500 um"
  thickness: "200 um"
  weight: "1.1 uN"
  nominal_pose:
    x: "0 um"
    y: "0 um"
    theta: "4 deg"

# Simulation truth: the defaults written out, but for the part's supports.
scene:
  pose:
    x: "0 um"
    y: "0 um"
    theta: "4 deg"
  # Many asperities, each run its own set: the spread of the angle after central
  # pushes (paper Fig. 5b, 2-5 deg) comes from them and the friction field. With 12 it
  # is 37 deg (seeds 100-119 of zesch_central_push_spread), with 400 loaded evenly 5.2.
  supports:
    model: asperities
    count: 400
    concentration: 1.0
  friction:
    kinetic: 0.35
    static_ratio: 1.35
    ageing: 0.14
    ageing_time: "1 ms"
    adhesion: "4.9 uN"
  field:
    variation: 0.15
    correlation_length: "40 um"
    drift_time: "20 s"
    modes: 8
    jump_rate: "0.12 Hz"
    jump_size: 0.5
    roughness: 0.2
    roughness_length: "5 um"
  # The reference R: a hexagon of 530 um side (pushing paper, sec. 4.3), its flat near
  # edge 100 um beyond the block's far edge.
  objects:
    - kind: part
      name: reference
      shape:
        regular:
          sides: 6
          side: "530 um"
      pose:
        x: "0 um"
        y: "808.993 um"
        theta: "0 deg"
      weight: "6.3 uN"
      supports:
        model: asperities
        count: 12
        concentration: 4.0
        seed: 11
      friction:
        kinetic: 0.35
        static_ratio: 1.35
        ageing: 0.14
        ageing_time: "1 ms"
        adhesion: "33 uN"
  initial_dwell: "30 s"
  pusher_start: ["0 um", "-600 um"]

# The tip of the paper's rig (as in zesch_orient_table1): side pushes at alpha 30 deg
# stay inside its friction cone, -38.7 to 38.7 deg about the edge's normal.
settings:
  tip_friction: 0.8

limits:
  force: "20 uN"

run:
  use: align
