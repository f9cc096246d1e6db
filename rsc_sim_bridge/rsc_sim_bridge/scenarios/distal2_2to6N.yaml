# (c) Two-finger distal grasp, traction 2 N then 6 N (the paper's Fig. "2 N to 6 N").
# Fingers 1 and 3 hold the rod (axis = traction axis = world y) on their distal pads at
# 4 N each; mu = 0.6 holds up to 2 * 0.6 * 4 = 4.8 N: 2 N holds, 6 N slips under
# tau_base alone.
name: distal2_2to6N
description: Two-finger distal grasp of a rod, traction 2 N then a ramp to 6 N.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
random:
  t_step: [0.9, 1.1]          # [s] start of the 2 N -> 6 N ramp
  rise: [0.1, 0.3]            # [s] ramp duration
object:
  shape: cylinder
  radius: 0.029
  length: 0.12
  mass: 0.1
  friction: 0.6
  position: [0.0, 0.0, 0.112]  # centre at the height of the distal pads
  axis: y
hand:
  q0: {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_distal, target_force: 4.0, approach: {f1_j1: 0.06}}
    - {finger: 3, pad: f3_distal, target_force: 4.0, approach: {f3_j1: 0.06}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [0.0, 1.0, 0.0]
  damping: 100.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 2.0], ["=t_step", 2.0], ["=t_step + rise", 6.0], [10.0, 6.0]]
