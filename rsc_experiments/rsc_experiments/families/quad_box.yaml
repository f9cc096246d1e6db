# Four-finger grasp of a box on the intermediate pads, pulled out of the hand (+z).
# All four fingers are straight: their pad crests lie on a circle of radius
# base_radius - (depth / 2 + pad_raise) = 0.040 - 0.010 = 0.030 around the palm axis.
# The box (58 x 58 x 30 mm, faces at x, y = +-0.029) is centred at the height of the
# intermediate pads (z = 0.012 + 0.050 + 0.0175 = 0.0795): 1 mm gaps that each finger's
# j1 flexion closes; it spans z 0.0645-0.0945, clear of the proximal (top z = 0.062) and
# distal (bottom z = 0.097) phalanges. The traction runs along the phalanges (world z),
# tangential to all four pads: mu = 0.6 and 5 N per pad hold up to 4 * 0.6 * 5 = 12 N.
name: quad_box
description: Four-finger intermediate-pad grasp of a 58 mm box, traction along the fingers.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
object:
  shape: box
  size: [0.058, 0.058, 0.03]
  mass: 0.12
  friction: 0.6
  position: [0.0, 0.0, 0.0795]
  axis: z
hand:
  q0: {}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: 5.0, approach: {f1_j1: 0.08}}
    - {finger: 2, pad: f2_intermediate, target_force: 5.0, approach: {f2_j1: 0.08}}
    - {finger: 3, pad: f3_intermediate, target_force: 5.0, approach: {f3_j1: 0.08}}
    - {finger: 4, pad: f4_intermediate, target_force: 5.0, approach: {f4_j1: 0.08}}
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [0.0, 0.0, 1.0]
  damping: 100.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, 4.0], [1.0, 4.0], [1.05, 16.0], [10.0, 16.0]]
