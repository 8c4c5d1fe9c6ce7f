name: stream_zigzag
description: >-
  Tare, then stream a zigzag in free air: 0.2 mm/s at 45 deg and at 135 deg in turn
  (to the right, and up and down along the sensitive axis), 33 ms each, for 2 s, as one
  streamed move under the armed guard (the stage turns without stopping and the contact
  detector stays armed), then stop. The steered push and teleoperation move the same
  way; micropush bench stream measures how soon each profile follows each change.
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

# The tip starts 350 um in front of the part's near edge and moves 283 um to the right
# within +-3 um of its start along y: the zigzag touches nothing.
scene:
  pose:
    x: "0 um"
    y: "0 um"
    theta: "0 deg"
  pusher_start: ["0 um", "-600 um"]

limits:
  force: "20 uN"

run:
  initial: tare
  states:
    tare:
      action:
        kind: tare
      on:
        done: zigzag
    zigzag:
      action:
        kind: stream
        alphas: ["45 deg", "135 deg"]
        speed: "0.2 mm/s"
        every: "33 ms"
        duration: "2 s"
        reach: "400 um"
        timeout: "100 ms"
        until: [contact]
      on:
        done: succeeded
        contact: failed
