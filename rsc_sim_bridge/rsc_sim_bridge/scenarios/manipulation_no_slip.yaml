# (e) Manipulation without slip, for false-alarm rates.
# The rod of sym2_intermediate_20N is held by fingers 1 and 3 (intermediate pads, 9 N,
# mu = 0.8, capacity 14.4 N). Meanwhile: fingers 2 and 4 move in free air; the palm
# rotations of fingers 1 and 3 turn in opposite senses so both pads carry the rod along
# its axis and back (in-hand translation, the slide follows); the grip force is modulated
# (x0.85 to x1.3) and the traction varies between -8 N and +8 N. Every load stays inside
# the friction cone: no pad slips (> 1 mm/s) after the grasp is established. Contacts
# break and make again in a regrasp on the bench (2.0-2.6 s: the fixture holds the rod,
# fingers 1 and 3 open and close along their contact normals). A distal tap on the rod
# was tried and left out: with this finger geometry the distal pad cannot approach the
# rod along its normal, so every tap slides (a true slip > 1 mm/s).
name: manipulation_no_slip
description: Finger motion, contact make/break, grip and load changes inside the friction cone.
duration: 3.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
random:
  f_push: [5.0, 8.0]          # [N] peak positive traction
  f_pull: [3.0, 5.0]          # [N] peak negative traction
  a_rot: [0.15, 0.25]         # [rad] palm-rotation amplitude of the in-hand translation
object:
  shape: cylinder
  radius: 0.029
  length: 0.12
  mass: 0.15
  friction: 0.8
  position: [0.0, 0.0, 0.0795]
  axis: y
hand:
  q0: {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  approach_speed: 0.1           # [rad/s] gentle closing: the pads make contact at < 1 mm/s tangential
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: 9.0, approach: {f1_j1: 0.08}}
    - {finger: 3, pad: f3_intermediate, target_force: 9.0, approach: {f3_j1: 0.08}}
  force_schedule: [[0.0, 1.0], [0.9, 1.0], [1.1, 1.3], [1.6, 1.3], [1.8, 0.85], [2.3, 0.85], [2.5, 1.0]]
  # Posture keyframes [t, {joint: angle}] of the PD-held joints (unlisted joints: q0).
  posture:
    - [0.6, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}]
    - [0.9, {f2_j1: 1.15, f2_j2: 0.9, f2_j3: 0.9, f4_j1: 1.2, f4_j2: 0.2, f4_j3: 0.6}]
    - [1.3, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}]
    - [1.55, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3, f1_rot: "=a_rot", f3_rot: "=-a_rot"}]
    - [1.8, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3, f1_rot: "=-a_rot", f3_rot: "=a_rot"}]
    - [1.95, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}]
    - [2.05, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3, f1_j1: -0.03, f3_j1: -0.03}]
    - [2.15, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3, f1_j1: -0.03, f3_j1: -0.03}]
    - [2.3, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}]
    - [2.6, {f2_j1: 1.1, f2_j2: 1.0, f2_j3: 1.0, f4_j1: 1.1, f4_j2: 1.0, f4_j3: 1.0}]
    - [2.9, {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}]
  # Regrasp on the bench: the fixture takes the rod again (2.0 s), fingers 1 and 3 let go
  # (contacts break), close again (contacts make) and squeeze; the fixture lets go.
  open: [[2.0, 2.15]]
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4, rehold: [[1.95, 2.65, 2.75]]}
bench:
  axis: [0.0, 1.0, 0.0]
  damping: 150.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.8, "=f_push"], [1.2, "=f_push"], [1.5, "=-f_pull"], [1.8, "=-f_pull"], [1.95, 0.0], [2.8, 0.0], [2.95, "=0.5 * f_push"], [10.0, "=0.5 * f_push"]]
