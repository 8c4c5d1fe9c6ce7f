# align, micropush's: the paper's contact-driven alignment, aimed by the camera and
# ended by force. The meeting push goes to the middle of the part's near edge as the
# camera sees it, until the obstacle event: a corner of the part has met the reference
# R. A slow press at the middle of the near edge then turns the part about the corner
# that touches R (it cannot come off R: the press drives the part into it) until the
# other corner touches too; the part can turn no further, the force rises, and the
# press ends at `press_force`, well below what moves R. The part lies flat once
# `confirm` presses in a row ended at that force (a press that ran its whole travel
# turned the part without flattening it, and starts the count again). The camera aims
# each press; its angle is too noisy to say "flat", but not to see a part that jammed
# on its corner (the press reached its force without turning it): that part gets its
# next press off the middle on the lagging side, where the longer lever turns it.
name: align
description: >-
  Push the part against a movable reference until the obstacle event, then turn it
  flat against the reference by slow presses, aimed by the camera and ended at a force
  that does not move the reference.
parameters:
  d:
    default: "150 um"
    description: >-
      the contact offset of a press on the lagging side, for a part the camera sees
      turned by more than `rough` after a press that ended at press_force (jammed on
      its corner: the longer lever turns it); at most 0.3 of the near edge
  rough:
    default: "0.5 deg"
    description: >-
      how far from the reference's angle the camera may see a part that lies flat
      (well above the camera's noise, far below a jammed part's turn)
  reference_theta:
    default: "0 deg"
    description: the angle of the reference's front edge, as the plan knows it
  reach:
    default: "600 um"
    description: how far the meeting push may go looking for the reference
  step:
    default: "80 um"
    description: the longest press
  speed:
    default: "0.2 mm/s"
    description: the meeting push's speed
  slow:
    default: "20 um/s"
    description: the presses' speed
  press_force:
    default: "8 uN"
    description: the force that ends a press (R breaks away near 18 uN)
  meet_force:
    default: "10 uN"
    description: the force that ends the meeting push if the obstacle event has not
  presses:
    default: 8
    description: the most presses
  confirm:
    default: 2
    description: how many presses in a row must end at press_force
variables:
  offset: "0 um"
  done_presses: 0
  in_row: 0
initial: look
states:
  look:
    action: {kind: wait, duration: "200 ms"}
    on: {done: aim}
  aim:
    action: {kind: estimate, source: camera}
    on: {done: meet, failed: failed}
  meet:
    action:
      kind: push
      edge: near
      travel: "$reach"
      speed: "$speed"
      max_force: "$meet_force"
      until: [obstacle, loss_of_object]
    on:
      obstacle: back
      pressed: back
      done: failed
      distance: failed
      loss_of_object: failed
  back:
    max_visits: 8
    action: {kind: move, distance: "30 um", alpha: "180 deg", speed: "1 mm/s"}
    on: {done: settle}
  settle:
    max_visits: 8
    action: {kind: wait, duration: "200 ms"}
    on: {done: estimate}
  estimate:
    action: {kind: estimate, source: camera}
    on:
      done:
        - when: "in_row >= confirm and abs(pose.theta - reference_theta) < rough"
          to: succeeded
        - when: "done_presses >= presses"
          to: failed
        - to: plan
      failed: failed
  plan:
    action:
      kind: set
      values:
        offset: "0 if abs(pose.theta - reference_theta) < rough else (-1 if pose.theta > reference_theta else 1) * min(d, 0.3 * part.near_edge)"
        in_row: "in_row if abs(pose.theta - reference_theta) < rough else 0"
        done_presses: "done_presses + 1"
    on: {done: press}
  press:
    action:
      kind: push
      edge: near
      offset: "$offset"
      travel: "$step"
      speed: "$slow"
      max_force: "$press_force"
      until: [loss_of_object]
    on:
      pressed: held
      done: slid
      distance: failed
      loss_of_object: failed
  held:
    action:
      kind: set
      values: {in_row: "in_row + 1"}
    on: {done: back}
  slid:
    action:
      kind: set
      values: {in_row: 0}
    on: {done: back}
