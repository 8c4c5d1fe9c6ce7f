# align as the pushing paper does it (sec. 4): push the part straight towards the
# movable reference R until the obstacle event (the force rising against R), then
# alternate orienting pushes left and right of the middle, each until the obstacle
# event again: a push off centre turns the part about its contact with R until its far
# edge lies flat against R's front edge, where the force rises and the push ends. The
# obstacle detector ends every push early, so the force on R stays low and R stays put.
name: align_paper
description: >-
  Push the part against a movable reference until the obstacle event, then alternate
  left and right orienting pushes, each until the obstacle event, for a fixed number of
  rounds.
parameters:
  left:
    default: "-200 um"
    description: the contact offset of the left orienting pushes, at most 0.4 of the near edge
  right:
    default: "200 um"
    description: the contact offset of the right orienting pushes, at most 0.4 of the near edge
  reach:
    default: "600 um"
    description: how far the first push may go looking for the reference
  step:
    default: "40 um"
    description: the longest orienting push
  rounds:
    default: 3
    description: how many left-and-right pairs of orienting pushes
variables:
  done_rounds: 0
  lo: "-200 um"
  hi: "200 um"
initial: size
states:
  size:
    action:
      kind: set
      values:
        lo: "max(left, -0.4 * part.near_edge)"
        hi: "min(right, 0.4 * part.near_edge)"
    on:
      done: meet
  meet:
    action:
      kind: push
      edge: near
      travel: "$reach"
      until: [obstacle, loss_of_object]
    on:
      obstacle: back_left
      done: failed
      distance: failed
      loss_of_object: failed
  back_left:
    action: {kind: move, distance: "30 um", alpha: "180 deg", speed: "1 mm/s"}
    on: {done: left}
  left:
    action:
      kind: push
      edge: near
      offset: "$lo"
      travel: "$step"
      until: [obstacle]
    on:
      obstacle: back_right
      done: back_right
      distance: failed
  back_right:
    action: {kind: move, distance: "30 um", alpha: "180 deg", speed: "1 mm/s"}
    on: {done: right}
  right:
    action:
      kind: push
      edge: near
      offset: "$hi"
      travel: "$step"
      until: [obstacle]
    on:
      obstacle: count
      done: count
      distance: failed
  count:
    action:
      kind: set
      values: {done_rounds: "done_rounds + 1"}
    on:
      done:
        - when: "done_rounds < rounds"
          to: back_left
        - to: retreat
  retreat:
    action: {kind: move, distance: "30 um", alpha: "180 deg", speed: "1 mm/s"}
    on: {done: succeeded}
