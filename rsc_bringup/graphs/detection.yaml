# Slip detection only: what `rsc replay` runs behind a bag player.
name: detection
use_sim_time: false
nodes:
  - package: rsc_sensing
    executable: pze_stream
    name: pze_stream
  - package: rsc_slip_detector
    executable: slip_detector
    name: slip_detector
connections:
  - /tactile/pze/features
