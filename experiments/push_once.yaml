name: push_once
description: >-
  Approach the part's near edge at its middle until contact, push 300 um along +y,
  retract.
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
    theta: "0 deg"

# Simulation truth, the defaults written out.
scene:
  pose:
    x: "0 um"
    y: "0 um"
    theta: "0 deg"
  supports:
    model: asperities
    count: 12
    concentration: 4.0
    seed: 7  # the same support set every run; without a seed each run draws its own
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

limits:
  force: "20 uN"

# Judged on the camera's estimate. One open-loop central push cannot hold the part's
# angle (central pushing is unstable, the pushing paper's Fig. 5): the tolerances are what
# a single 300 um push promises, not what a closed-loop straight push reaches.
goal:
  x: "0 um"
  y: "300 um"
  tolerance_position: "25 um"
  tolerance_angle: "5 deg"

run:
  initial: tare
  states:
    tare:
      action:
        kind: tare
      on:
        done: approach
    approach:
      action:
        kind: approach
        edge: near
        standoff: "50 um"
        speed: "0.2 mm/s"
        max_distance: "200 um"
      on:
        contact: push
        distance: failed
    push:
      action:
        kind: move
        distance: "300 um"
        alpha: "0 deg"
        speed: "0.2 mm/s"
        until: [loss_of_object]
      on:
        done: retract
        loss_of_object: failed
    retract:
      action:
        kind: move
        distance: "100 um"
        alpha: "180 deg"
        speed: "1 mm/s"
      on:
        done: succeeded
