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
    description: the first probe's offset from the edge's middle
  middle:
    default: "0 um"
    description: the second probe's offset
  right:
    default: "150 um"
    description: the third probe's offset
  standoff:
    default: "30 um"
    description: how far before the nominal edge each probe starts and backs off to
  max_distance:
    default: "150 um"
    description: how far each probe advances looking for the edge
initial: probe
states:
  probe:
    action:
      kind: probe
      edge: "$side"
      offsets: ["$left", "$middle", "$right"]
      standoff: "$standoff"
      max_distance: "$max_distance"
    on:
      done:
        - when: "edge.touches >= 3"
          to: succeeded
        - to: failed
      distance: failed
