# straight_push as the pushing paper does it (sec. 4): push the part along +y to the goal
# y with its angle near 0, without vision. Each round probes the near edge at three
# points (find) and estimates the angle and the position across the edge from them;
# within the tolerances it ends; an angle beyond `reorient` gets a side push as orient
# makes it (dy = d sin theta); otherwise a central push of the remaining distance, at
# most `step` and `near` of what remains close to the goal, so it does not overshoot.
# The paper's limits: central pushes while |theta| <= 6 deg, done within 7 um and 2 deg.
# Three rounds in a row without progress, or a loss of the object, end it failed.
name: straight_push_paper
description: >-
  Push the part along +y to goal_y with theta near 0, without vision: re-probe the edge
  each round, central pushes of at most one step, side pushes beyond 6 deg.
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
    default: "7 um"
    description: how close to goal_y counts as there
  tolerance_theta:
    default: "2 deg"
    description: how close to theta = 0 counts as there
  reorient:
    default: "6 deg"
    description: an angle beyond this gets a side push before the next central push
  d:
    default: "200 um"
    description: >-
      the contact offset of the side pushes, at most 0.4 of the near edge (on a part smaller than 500 um)
  alpha:
    default: "30 deg"
    description: the pushing angle of the side pushes, mirrored for theta > 0
  speed:
    default: "0.2 mm/s"
    description: the speed of every push
variables:
  offset: "0 um"
  angle: "0 deg"
  dy: "1 um"
  last_y: "-1 m"
  stalls: 0
initial: look
states:
  look:
    max_visits: 40
    use: find
    on:
      succeeded: estimate
      failed: failed
  estimate:
    action:
      kind: estimate
      source: probe
    on:
      done:
        - when: "abs(pose.y - goal_y) <= tolerance_y and abs(pose.theta) <= tolerance_theta"
          to: succeeded
        - when: "stalls >= 3"
          to: failed
        - when: "abs(pose.theta) > reorient or goal_y - pose.y <= tolerance_y"
          to: side
        - to: central
      failed: failed
  central:
    action:
      kind: set
      values:
        stalls: "stalls + 1 if pose.y - last_y < 1 * um else 0"
        last_y: "pose.y"
        offset: "0 um"
        angle: "0 deg"
        dy: "max(min(step, near * (goal_y - pose.y)), 1 * um)"
    on:
      done: push
  side:
    action:
      kind: set
      values:
        offset: "-min(d, 0.4 * part.near_edge) if pose.theta > 0 else min(d, 0.4 * part.near_edge)"
        angle: "-alpha if pose.theta > 0 else alpha"
        dy: "max(abs(min(d, 0.4 * part.near_edge) * sin(pose.theta)), 1 * um)"
    on:
      done: push
  push:
    action:
      kind: push
      edge: near
      offset: "$offset"
      alpha: "$angle"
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
