# The default profile: the embedded quasi-static simulator in deterministic virtual time.
# Every number is written out; each block says where its values come from.
name: simulated
kind: simulated
description: >-
  Simulated AFM-cantilever pusher, force sensor, xy stages and top-view camera,
  calibrated against the silicon-block pushing experiments.

# Rates: force, stages and detectors run at the sample rate. The runtime hands samples
# around in blocks of `block` seconds. Virtual time runs as fast as it can (`pacing: wall`
# paces it to the wall clock).
sample_rate: "10 kHz"
block: "50 ms"
pacing: virtual

# Where guarded moves stop. `device`: the rig's fast loop stops the stage itself, like the
# dSPACE DS1103 of the COF-estimation paper (sec. III): the detectors run in the sample's
# task and the stop goes out with the next sample's setpoint, 1 sample (0.1 ms) later.
# `host`: the host finds the event at the end of the block it read, and its stop command
# reaches the stage 1 ms later (a command round trip to a controller on the lab network).
guard:
  site: device
  latency: "0.1 ms"
  link_latency: "1 ms"

# How the runtime carries out actions: the two tares of an approach, the least speed of
# the move to its start, when a move times out (twice its planned duration plus 1 s), and
# how long an unchanged force reading may last before it is a sensor fault, and how much
# more noise than the sensor states a tare may find before it is reported.
runtime:
  approach_tare: "20 ms"
  positioning_speed: "1 mm/s"
  move_timeout_factor: 2.0
  move_timeout_margin: "1 s"
  fault_stall: "10 ms"
  noise_warning: 3.0

# Pushing paper = alignment of microparts by force-controlled pushing; COF-estimation
# paper = force feedback pushing scheme (centre of friction, teleoperation).

# Piezoresistive AFM cantilever: 8 N/m along its sensitive direction (pushing paper,
# sec. 2). The lateral stiffness is a modelling choice (a 150 x 50 x 3 um beam is far
# stiffer sideways; torsion of the beam makes the tip softer). Tip friction mu_c 0.25 is
# the silicon tip on a silicon part of the COF-estimation paper (sec. II); the pushing
# paper bounds mu_c by 0.5-2.5 from its orienting pushes, and an experiment may set it
# there (`settings: tip_friction` in an experiment, within tip_friction_range). With 0.25
# the default part needs 0.57 of the central force 0.2 mm off centre (paper: about half).
# The slip damping is a modelling choice for the part's release: a damper along the
# contact normal on the part's motion relative to the pusher, acting only while the part
# slips, so a steady push is not slowed by it at any speed.
pusher:
  stiffness: "8 N/m"
  lateral_stiffness: "80 N/m"
  tip_friction: 0.25
  tip_friction_range: [0.1, 2.5]
  slip_damping: 0.15

# Strain-gauge amplifier chain: 0.27 V/uN, RMS noise below 0.1 uN, 2 kHz bandwidth
# (pushing paper, sec. 2). ADC resolution and range are those of a typical 16-bit,
# +-10 V DAQ input; offset and its drift model the zero error removed by a tare.
sensor:
  sensitivity: "0.27 V/uN"
  noise_rms: "0.05 uN"
  bandwidth: "2 kHz"
  adc_bits: 16
  adc_range: "10 V"
  offset: "0.3 uN"
  offset_drift: "0.01 uN/s**0.5"

# Stages: x is the stepper-motor micrometer stage (resolution 0.6 um, backlash 7 um,
# pushing paper, sec. 2), read by counting motor steps; y is a fine piezo stage read by
# its position sensor (10 nm, no backlash, like the PI P-611 stages of the COF-estimation
# paper, sec. III). Resolution and backlash apply to the setpoint; the carriage follows
# it through a closed-loop response: 100 Hz for the piezo stage (a settling time of a few
# milliseconds, far below its mechanical resonance), 50 Hz for the screw-driven stage, so
# a 0.6 um step reaches the tip over some 10 ms instead of within one sample. Moves speed
# up and stops slow down at `acceleration`: 1 m/s**2 for the piezo stage (a stop from
# 0.2 mm/s takes 0.2 ms and 20 nm), 20 mm/s**2 for the stepper (2 mm/s in 0.1 s). Speeds,
# accelerations, bandwidths and travel are modelling choices.
stages:
  x:
    resolution: "0.6 um"
    backlash: "7 um"
    max_speed: "2 mm/s"
    acceleration: "20 mm/s**2"
    bandwidth: "50 Hz"
    readout: steps
    travel: ["-5 mm", "5 mm"]
  y:
    resolution: "0.01 um"
    backlash: "0 um"
    max_speed: "2 mm/s"
    acceleration: "1 m/s**2"
    bandwidth: "100 Hz"
    readout: sensor
    travel: ["-5 mm", "5 mm"]

# Top-view camera: 30 Hz frames (COF-estimation paper, sec. III and V-D); pixel
# size on the substrate and pixel noise are those of a stereo microscope at mid zoom.
camera:
  frame_rate: "30 Hz"
  pixel_size: "2 um"
  pixel_noise: 0.3

# A rotation stage under the substrate, off: with `enabled: true` the rig gains the
# `rotation` capability and the `rotate` action turns the substrate, and the parts on
# it, about `axis`. A motorised microscope stage's figures; modelling choices.
rotation_stage:
  enabled: false
  axis: ["0 um", "0 um"]
  speed: "10 deg/s"
  resolution: "0.001 deg"
  error: "0.002 deg"

# Part-to-part and part-to-wall contacts: a stiff penalty contact with silicon-on-silicon
# friction; modelling choices, not measured values.
contacts:
  object_stiffness: "50 N/m"
  object_friction: 0.3

# Safety limits always in force: 20 uN stays well above the 5.8 uN break-away peak of
# the pushing paper yet far below what breaks the cantilever; travel is the stage range.
limits:
  force: "20 uN"
  travel:
    x: ["-5 mm", "5 mm"]
    y: ["-5 mm", "5 mm"]

# The zero between tares: the tared force is followed with a 0.5 s low-pass while it
# stays within 0.15 uN (3x the sensor noise) of the zero, so the offset drift is taken
# out and contact forces never are; a load growing slowly enough to be followed (below
# 0.3 uN/s) is followed by at most 2 uN (nearly 5 times the 0.42 uN that the sensor's
# 0.01 uN/sqrt(s) drifts in 30 min without a tare).
# The force limit always sees the force less the tare only.
baseline:
  track: true
  tau: "0.5 s"
  band: "0.15 uN"
  limit: "2 uN"

# Event detectors: the defaults (`micropush schema profile` shows them, and every run
# writes them out in its profile.yaml). They follow what the rig states and measures,
# not one operating point: their levels are k_sigma times the noise each tare measures
# (through their filter) plus k_zero times the zero's possible drift, at least a floor;
# their filter, hold and arming follow each move's speed and force rate (the
# stiffness above times the speed); the obstacle detector compares the force with the
# push's own slip peaks and reads the rhythm of its stick-slip. Chosen on seeds 0-19
# (the rhythm and plateau rules on 1000-1039, the tare's noise floor and the peaks'
# spread net of the noise on 1000-2039) of `micropush bench detectors --conditions`.
# A `detectors:` map here replaces them, one detector per name.
