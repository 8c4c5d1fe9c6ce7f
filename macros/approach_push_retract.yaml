# Approach the near edge of the nominal part at its middle until contact, push it
# straight along +y by `push_distance`, then back off.
name: approach_push_retract
description: >-
  Approach the part's near edge at its middle until contact, push straight along +y,
  retract.
parameters:
  push_distance:
    default: "300 um"
    description: how far to push the part along +y after contact
initial: approach
states:
  approach:
    action:
      kind: approach
      edge: near
      standoff: "50 um"
      speed: "0.2 mm/s"
      max_distance: "200 um"
      until: [contact]
    on:
      contact: push
      distance: failed
  push:
    action:
      kind: move
      distance: "$push_distance"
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
