# orient, closed loop (micropush's): estimate the pose from the camera, and while its
# angle is more than `tolerance` from 0, side-push as orient_paper does by `gain` of the
# dy the angle calls for, back off, let the camera look again (a few frames at rest)
# and repeat; at most 12 pushes. Each push is sized and aimed from the latest estimate
# (position and angle), so a push that turned the part too little or too far, or moved
# it sideways, is corrected by the next; a push that took off less than half of the
# angle makes the next ones half as long again (up to 4 times). The pushing angle is
# kept inside the tip's friction cone on the edge as the estimate has it.
name: orient
description: >-
  Turn the part to theta = 0 within a tolerance: estimate the pose from the camera,
  side-push by the dy the angle calls for, back off, look again.
parameters:
  d:
    default: "200 um"
    description: >-
      the contact offset of the side pushes from the edge's middle, at most 0.4 of the near edge (on a part smaller than 500 um)
  alpha:
    default: "30 deg"
    description: the pushing angle, mirrored for a part turned the other way
  tolerance:
    default: "0.5 deg"
    description: how close to theta = 0 the probed angle must come
  gain:
    default: 1.0
    description: the share of dy = d sin(theta) each push goes
  speed:
    default: "0.2 mm/s"
    description: the push speed
variables:
  offset: "200 um"
  angle: "0 deg"
  dy: "1 um"
  last_turn: "-1 deg"
  boost: 1.0
initial: look
states:
  estimate:
    max_visits: 13
    action:
      kind: estimate
      source: camera
    on:
      done:
        - when: "abs(pose.theta) <= tolerance"
          to: succeeded
        - to: plan
      failed: failed
  plan:
    action:
      kind: set
      values:
        boost: "min(4, boost * 1.5) if last_turn > 0 and abs(pose.theta) > 0.5 * last_turn else boost"
        last_turn: "abs(pose.theta)"
        offset: "-min(d, 0.4 * part.near_edge) if pose.theta > 0 else min(d, 0.4 * part.near_edge)"
        angle: "max(-alpha, -pose.theta - 0.95 * atan(tip.friction)) if pose.theta > 0 else min(alpha, -pose.theta + 0.95 * atan(tip.friction))"
        dy: "max(gain * boost * abs(min(d, 0.4 * part.near_edge) * sin(pose.theta)), 1 * um)"
    on:
      done: push
  push:
    max_visits: 12
    action:
      kind: push
      edge: near
      offset: "$offset"
      alpha: "$angle"
      dy: "$dy"
      speed: "$speed"
      standoff: "50 um"
      max_distance: "200 um"
    on:
      done: back
      distance: failed
  back:
    action:
      kind: move
      distance: "50 um"
      alpha: "180 deg"
      speed: "1 mm/s"
    on:
      done: look
  look:
    max_visits: 13
    action:
      kind: wait
      duration: "200 ms"
    on:
      done: estimate
