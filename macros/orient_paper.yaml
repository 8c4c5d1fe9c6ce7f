# orient as the pushing paper does it (sec. 4): find the edge's angle theta once, then
# one side push at |d| from the edge's middle, on the side that turns the part towards
# theta = 0, along alpha (mirrored for theta > 0), by dy = |d sin(theta)| along +y
# (dx = dy tan(alpha)). Open loop: it does not look again. The part's nominal pose is
# the prior; the probe's estimate (its angle, and its position across the edge) is what
# the push aims by.
name: orient_paper
description: >-
  Turn the part towards theta = 0 with one side push sized from the probed angle
  (dy = d sin theta), open loop.
parameters:
  d:
    default: "200 um"
    description: >-
      the contact offset of the side push from the edge's middle, at most 0.4 of the near edge (on a part smaller than 500 um)
  alpha:
    default: "30 deg"
    description: the pushing angle, mirrored for a part turned the other way
  speed:
    default: "0.2 mm/s"
    description: the push speed
variables:
  offset: "200 um"
  angle: "0 deg"
  dy: "1 um"
initial: find
states:
  find:
    use: find
    on:
      succeeded: estimate
      failed: failed
  estimate:
    action:
      kind: estimate
      source: probe
    on:
      done: plan
      failed: failed
  plan:
    action:
      kind: set
      values:
        offset: "-min(d, 0.4 * part.near_edge) if edge.theta > 0 else min(d, 0.4 * part.near_edge)"
        angle: "-alpha if edge.theta > 0 else alpha"
        dy: "max(abs(min(d, 0.4 * part.near_edge) * sin(edge.theta)), 1 * um)"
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
      done: succeeded
