# Three-finger grasp of a thin rod on the PROXIMAL pads (the planar 2-vs-1 grasp of
# tri_asym_10N moved down to the first phalanges).
# The rod's axis is world x (= traction axis). Fingers 1 and 3 are turned by their palm
# rotations (f1_rot = -pi/2, f3_rot = +pi/2) so that their pads face +y; finger 2 faces
# -y; finger 4 stays straight (its pads face +y from y = -0.04, 40 mm away from the rod).
# Proximal pad centres sit 25 mm above the knuckle axis (z = 0.012 + 0.025 = 0.037).
# Geometry (straight fingers, q = 0 except the rotations): rod centre (0, 0.02, 0.037),
# radius 0.0095; pad crests at y = 0.010 (fingers 1, 3) and y = 0.030 (finger 2): 0.5 mm
# gaps that the j1 flexions close (the proximal pad moves 25 mm x angle). The rod spans
# z 0.0275-0.0465, below the intermediate phalanges (z >= 0.062) and above the palm.
# Finger 2 alone on the +y side balances fingers 1 and 3 (targets 10 N vs 5 N + 5 N);
# mu = 0.5 holds up to 0.5 * 20 N = 10 N along the rod.
name: tri_proximal
description: Three-finger (1, 2, 3) proximal-pad grasp of a 9.5 mm rod, traction along its axis.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
object:
  shape: cylinder
  radius: 0.0095
  length: 0.2
  mass: 0.08
  friction: 0.5
  position: [0.0, 0.02, 0.037]
  axis: x
hand:
  q0: {f1_rot: -1.5707963, f3_rot: 1.5707963}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_proximal, target_force: 5.0, approach: {f1_j1: 0.05}}
    - {finger: 2, pad: f2_proximal, target_force: 10.0, approach: {f2_j1: 0.05}}
    - {finger: 3, pad: f3_proximal, target_force: 5.0, approach: {f3_j1: 0.05}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [1.0, 0.0, 0.0]
  damping: 100.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 3.0], [1.0, 3.0], [1.05, 14.0], [10.0, 14.0]]
