name: push_into_reference
description: >-
  Push the block straight into a movable reference part 100 um ahead of it (the
  pushing paper's uncontrolled alignment, Fig. 8a): the force steps from the
  block's friction to that of both parts when they touch.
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
  # The reference part: a silicon hexagon of 530 um side and 380 um height (pushing
  # paper, sec. 4.3), its flat near edge 100 um beyond the block's far edge. Its larger
  # contact carries more adhesion: together the two need about 16 uN.
  objects:
    - kind: part
      name: reference
      shape:
        regular:
          sides: 6
          side: "530 um"
      pose:
        x: "0 um"
        y: "809 um"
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

limits:
  force: "40 uN"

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
        distance: "250 um"
        speed: "0.2 mm/s"
      on:
        done: retract
    retract:
      action:
        kind: move
        distance: "100 um"
        alpha: "180 deg"
        speed: "1 mm/s"
      on:
        done: succeeded
