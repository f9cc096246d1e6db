# (d) Asymmetric three-finger planar grasp of a cylinder, 10 N traction.
# The rod's axis is world x (= traction axis). Fingers 1 and 3 are turned by their palm
# rotations (f1_rot = -pi/2, f3_rot = +pi/2) so that both face +y; finger 2 faces -y;
# finger 4 is curled out of the way. All three intermediate pads touch the rod in the
# plane z = 0.0795: finger 2 alone on the +y side balances fingers 1 and 3 on the -y side
# (targets 10 N vs 5 N + 5 N). Friction mu = 0.4: capacity 0.4 * 20 N = 8 N < 10 N, so
# the load slips under tau_base alone.
# Geometry for analytical reproduction (straight fingers, q = 0 except the rotations):
#   rod centre (0, 0.02, 0.0795), radius 0.0095; pad crests at y = 0.010 (fingers 1, 3)
#   and y = 0.030 (finger 2); contacts near (+-0.04, 0.0105, 0.0795) with normal +y and
#   (0, 0.0295, 0.0795) with normal -y (small flexions close the 0.5 mm gaps).
name: tri_asym_10N
description: Asymmetric 3-finger planar grasp of a cylinder (2 fingers vs 1), traction 10 N.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
random:
  t_step: [0.9, 1.1]
  rise: [0.03, 0.08]
object:
  shape: cylinder
  radius: 0.0095
  length: 0.2
  mass: 0.08
  friction: 0.4
  position: [0.0, 0.02, 0.0795]
  axis: x
hand:
  q0: {f1_rot: -1.5707963, f3_rot: 1.5707963, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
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
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 3.0], ["=t_step", 3.0], ["=t_step + rise", 10.0], [10.0, 10.0]]
