# Two-finger grasp of a THICK rod (radius 38 mm) on the intermediate pads.
# Fingers 1 and 3 (facing each other along x) lean out at the knuckle (j1 = -0.1708 rad)
# and back in at the middle joint (j2 = +0.1708 rad): their intermediate and distal
# phalanges are vertical again, with the pad crests at x = +-(0.030 + 0.050 sin 0.1708)
# = +-0.0385. The rod (axis = traction axis = world y) is centred at the height of the
# intermediate pad centres, z = 0.012 + 0.050 cos 0.1708 + 0.0175 = 0.0788: 0.5 mm gaps
# that the j1 flexions close. Vertical pads keep the two contact normals antiparallel
# (horizontal), which the hard-finger grasp (tau = J^T n F) needs: with inward-leaning
# pads a two-finger pinch of a thinner rod is a wedge that squeezes the rod out at the
# fixture release. Fingers 2 and 4 are curled under the rod (bottom z = 0.041).
# 9 N per pad, mu = 0.8: holds up to 2 * 0.8 * 9 = 14.4 N.
name: sym2_wide_intermediate
description: Two-finger intermediate-pad grasp of a 38 mm rod (fingers leaning out), traction along its axis.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
object:
  shape: cylinder
  radius: 0.038
  length: 0.12
  mass: 0.2
  friction: 0.8
  position: [0.0, 0.0, 0.0788]
  axis: y
hand:
  q0: {f1_j1: -0.1708, f1_j2: 0.1708, f3_j1: -0.1708, f3_j2: 0.1708,
       f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: 9.0, approach: {f1_j1: 0.08}}
    - {finger: 3, pad: f3_intermediate, target_force: 9.0, approach: {f3_j1: 0.08}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [0.0, 1.0, 0.0]
  damping: 150.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 5.0], [1.0, 5.0], [1.05, 20.0], [10.0, 20.0]]
