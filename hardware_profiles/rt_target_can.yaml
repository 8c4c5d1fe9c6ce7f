# A dSPACE-like realtime target reached over CAN: the target runs the fast loop (servo,
# detectors, force limit, the end of guarded moves) and streams every sample; the host
# commands and listens. The message set is micropush_rt.dbc (shipped with micropush).
# This profile points at `micropush emulate rt-target` on this machine (socketcand on
# 127.0.0.1:29536); a lab copies it and sets its own interface and channel.
name: rt_target_can
kind: rt
description: >-
  Realtime target over CAN (socketcand on 127.0.0.1:29536, where `micropush emulate
  rt-target` listens): device-side guards one sample after the event, telemetry of
  force and both stage positions at 1 kHz, heartbeats both ways.

# The target's loop rate, and so the telemetry's: one sample is two 8-byte frames, a
# quarter of a 1 Mbit/s bus at 1 kHz (a 10 kHz loop would need ten times the bus).
sample_rate: "1 kHz"
block: "50 ms"

# The target stops the stage itself, one sample after the sample of the event.
guard:
  site: device
  latency: "1 ms"
  link_latency: "1 ms"

can:
  interface: socketcand
  host: "127.0.0.1"
  port: 29536
  channel: can0
  bitrate: 1000000

# Each side sends a heartbeat every 5 ms; 15 ms without one and the target stops motion
# (the host aborts the run): motion stops within 20 ms of a lost link.
heartbeat:
  period: "5 ms"
  timeout: "15 ms"

# What the target's force chain states about itself: the detectors' levels follow it.
# The bandwidth is the anti-alias filter below half the 1 kHz loop rate.
sensor:
  noise_rms: "0.05 uN"
  bandwidth: "400 Hz"
  stiffness: "8 N/m"
  offset_drift: "0.01 uN/s**0.5"

# A vision system on the same bus sends the part's pose estimate at the camera's rate.
vision:
  frame_rate: "30 Hz"

connect_timeout: "2 s"

# The physical settings an experiment may give this target (the emulator takes them
# before a run starts; a real target takes none unless its lab says so).
experiment_settings:
  tip_friction: [0.1, 2.5]
