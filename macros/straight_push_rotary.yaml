# straight_push_rotary, micropush's with the rotation stage: push the part along +y to
# the goal y with its angle near 0, the angle turned out by the rotation stage under the
# substrate rather than by side pushes. Each round estimates the pose from the camera
# at rest; within the tolerances it ends; an angle beyond `reorient` is turned out
# (the stage turns the substrate, and the part on it, by minus the angle); otherwise a
# central push of the remaining distance, at most `step` and `near` of what remains
# close to the goal. A point pusher on one edge has no torque of its own; the stage
# gives the missing degree of freedom. Three rounds in a row without progress, a part
# pushed past the goal, or a loss of the object end it failed.
name: straight_push_rotary
description: >-
  Push the part along +y to goal_y with theta near 0: camera estimate, central pushes of
  at most one step, the angle turned out by the rotation stage.
parameters:
  goal_y:
    default: "300 um"
    description: where the part's centre should end along y
  step:
    default: "100 um"
    description: the longest central push
  near:
    default: 0.8
    description: the share of the remaining distance a push goes (so it does not overshoot)
  tolerance_y:
    default: "3 um"
    description: how close to goal_y counts as there
  tolerance_theta:
    default: "0.5 deg"
    description: how close to theta = 0 counts as there
  reorient:
    default: "0.25 deg"
    description: an angle beyond this is turned out by the stage before the next push
  speed:
    default: "0.2 mm/s"
    description: the speed of every push
variables:
  turn: "0 deg"
  dy: "1 um"
  last_y: "-1 m"
  stalls: 0
initial: look
states:
  look:
    max_visits: 40
    action:
      kind: wait
      duration: "200 ms"
    on:
      done: estimate
  estimate:
    action:
      kind: estimate
      source: camera
    on:
      done:
        - when: "abs(pose.y - goal_y) <= tolerance_y and abs(pose.theta) <= tolerance_theta"
          to: succeeded
        - when: "stalls >= 3 or pose.y - goal_y > tolerance_y"
          to: failed
        - when: "abs(pose.theta) > reorient"
          to: plan_turn
        - to: central
      failed: failed
  plan_turn:
    action:
      kind: set
      values:
        turn: "-pose.theta"
    on:
      done: turn
  turn:
    max_visits: 20
    action:
      kind: rotate
      angle: "$turn"
    on:
      done: look
  central:
    action:
      kind: set
      values:
        stalls: "stalls + 1 if pose.y - last_y < 1 * um else 0"
        last_y: "pose.y"
        dy: "max(min(step, near * (goal_y - pose.y)), 1 * um)"
    on:
      done: push
  push:
    action:
      kind: push
      edge: near
      dy: "$dy"
      speed: "$speed"
      standoff: "50 um"
      max_distance: "200 um"
      until: [loss_of_object]
    on:
      done: back
      distance: failed
      loss_of_object: failed
  back:
    action:
      kind: move
      distance: "30 um"
      alpha: "180 deg"
      speed: "1 mm/s"
    on:
      done: look
