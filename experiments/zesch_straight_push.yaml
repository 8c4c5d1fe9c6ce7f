name: zesch_straight_push
description: >-
  The pushing paper's straight push: from theta0 = 10 deg (|theta0| < 30 deg) to y =
  0.5 mm and theta = 0, without vision (re-probing the edge between steps).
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
    theta: "10 deg"

# Simulation truth: the defaults written out, but for the part's supports.
scene:
  pose:
    x: "0 um"
    y: "0 um"
    theta: "10 deg"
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
  initial_dwell: "30 s"
  pusher_start: ["0 um", "-600 um"]

# The tip of the paper's rig (as in zesch_orient_table1): side pushes at alpha 30 deg
# stay inside its friction cone, -38.7 to 38.7 deg about the edge's normal.
settings:
  tip_friction: 0.8

limits:
  force: "20 uN"

# Judged on the camera's estimate (the macro itself never looks); the pushes steer y and
# theta, not x, so the position tolerance allows for the sideways drift.
goal:
  x: "0 um"
  y: "500 um"
  tolerance_position: "100 um"
  tolerance_angle: "2 deg"

run:
  use: straight_push_paper
  with:
    goal_y: "500 um"
