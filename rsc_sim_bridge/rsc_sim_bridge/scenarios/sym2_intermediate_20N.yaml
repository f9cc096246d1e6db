# (b) Symmetric two-finger grasp on the intermediate phalanges under a 20 N load.
# Fingers 1 and 3 (facing each other along x) hold a rod whose axis is the traction
# axis (world y); fingers 2 and 4 are curled out of the way under the rod. Under tau_base
# alone (9 N per pad, mu = 0.8: holds up to 2 * 0.8 * 9 = 14.4 N) the 20 N load slips;
# a reactive controller must raise the grip above 12.5 N per pad.
name: sym2_intermediate_20N
description: Symmetric 2-finger intermediate-phalanx grasp of a rod, traction 5 N then 20 N.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
random:
  t_step: [0.9, 1.1]          # [s] time of the load step
  rise: [0.03, 0.08]          # [s] rise time of the load step
object:
  shape: cylinder
  radius: 0.029               # [m] rod radius: 1 mm clearance to each straight finger
  length: 0.12
  mass: 0.15
  friction: 0.8
  position: [0.0, 0.0, 0.0795] # centre at the height of the intermediate pads
  axis: y
hand:
  q0: {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: 9.0, approach: {f1_j1: 0.08}}
    - {finger: 3, pad: f3_intermediate, target_force: 9.0, approach: {f3_j1: 0.08}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [0.0, 1.0, 0.0]
  damping: 150.0              # [N s/m] slide drag (motor back-EMF and guide friction)
  stroke: 0.05                # [m] slide travel before the end stop
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 5.0], ["=t_step", 5.0], ["=t_step + rise", 20.0], [10.0, 20.0]]
