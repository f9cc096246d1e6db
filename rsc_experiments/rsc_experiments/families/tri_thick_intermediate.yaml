# Three-finger planar grasp of a rod of radius 15 mm on the intermediate pads (the
# 2-vs-1 grasp of tri_asym_10N on a thicker rod).
# The rod's axis is world x (= traction axis). Fingers 1 and 3 are turned by their palm
# rotations (f1_rot = -pi/2, f3_rot = +pi/2) so that their pads face +y, crests at
# y = 0.010; finger 2 faces -y and leans back at the knuckle (j1 = -0.2218 rad) and in at
# the middle joint (j2 = +0.2218 rad): its intermediate phalanx is vertical again with the
# crest at y = 0.030 + 0.050 sin 0.2218 = 0.041. Rod centre (0, 0.0255, 0.0795) (height of
# the intermediate pads of fingers 1 and 3; finger 2's pad centre is 1.2 mm lower),
# radius 0.015: 0.5 mm gaps that the j1 flexions close. Vertical pads keep the contact
# normals horizontal (+-y), so the three forces balance (targets 10 N vs 5 N + 5 N).
# Finger 4 is curled out of the way. mu = 0.5 holds up to 0.5 * 20 N = 10 N.
name: tri_thick_intermediate
description: Three-finger (1, 2, 3) intermediate-pad grasp of a 15 mm rod, traction along its axis.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
object:
  shape: cylinder
  radius: 0.015
  length: 0.2
  mass: 0.12
  friction: 0.5
  position: [0.0, 0.0255, 0.0795]
  axis: x
hand:
  q0: {f1_rot: -1.5707963, f3_rot: 1.5707963, f2_j1: -0.2218, f2_j2: 0.2218,
       f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: 5.0, approach: {f1_j1: 0.05}}
    - {finger: 2, pad: f2_intermediate, target_force: 10.0, approach: {f2_j1: 0.05}}
    - {finger: 3, pad: f3_intermediate, target_force: 5.0, approach: {f3_j1: 0.05}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [1.0, 0.0, 0.0]
  damping: 100.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 3.0], [1.0, 3.0], [1.05, 14.0], [10.0, 14.0]]
