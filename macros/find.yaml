# find (pushing paper, sec. 4): locate the pushed edge without vision by touching it at
# three points along it. The fit (edge.x, edge.y, edge.theta, edge.extent,
# edge.touches) is what the states after it see; the run record holds it as a `probe`
# event. Fails unless all three points touched the edge.
name: find
description: >-
  Probe an edge of the nominal part at three points and fit its position, angle and
  extent.
parameters:
  side:
    default: near
    description: which edge of the nominal part (near, far, left, right)
  left:
    default: "-150 um"
    description: >-
      the first probe's offset from the edge's middle, at most 0.3 of the near edge
      (on a part smaller than 500 um)
  middle:
    default: "0 um"
    description: the second probe's offset
  right:
    default: "150 um"
    description: the third probe's offset, at most 0.3 of the near edge
  standoff:
    default: "30 um"
    description: how far before the nominal edge each probe starts and backs off to
  max_distance:
    default: "150 um"
    description: how far each probe advances looking for the edge
variables:
  lo: "-150 um"
  hi: "150 um"
initial: size
states:
  size:
    action:
      kind: set
      values:
        lo: "max(left, -0.3 * part.near_edge)"
        hi: "min(right, 0.3 * part.near_edge)"
    on:
      done: probe
  probe:
    action:
      kind: probe
      edge: "$side"
      offsets: ["$lo", "$middle", "$hi"]
      standoff: "$standoff"
      max_distance: "$max_distance"
    on:
      done:
        - when: "edge.touches >= 3"
          to: succeeded
        - to: failed
      distance: failed
