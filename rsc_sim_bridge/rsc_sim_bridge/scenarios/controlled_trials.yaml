# (a) The paper's controlled slip-correction trials (predefined trajectories).
# Symmetric two-finger intermediate grasp (fingers 1 and 3) of a rod pulled along its
# axis (world y). Per seed: initial traction F_init in 1-5 N, perturbation step to F_step
# in 10-12 N, grasp reaction after delay = 273 +/- 83 ms, normal force from Fn0 in 8-10 N
# to Fn1 in 14-16 N over ramp in 50-250 ms. With mu = 0.45 the grasp holds F_init
# (2 * 0.45 * Fn0 >= 7.2 N), slips at the step (F_step > 2 * 0.45 * Fn0 = 7.2-9 N) and
# stops slipping once the normal force has risen (2 * 0.45 * Fn1 >= 12.6 N > F_step).
# Seeds 0-19 are the 20 randomized trials.
name: controlled_trials
description: Paper's controlled trials, traction step then predefined grasp-force increase.
duration: 2.0
time_step: 0.001
gravity: [0.0, 0.0, 0.0]
random:
  F_init: [1.0, 5.0]          # [N]
  F_step: [10.0, 12.0]        # [N]
  t_step: [0.9, 1.1]          # [s]
  delay: {normal: [0.273, 0.083], clip: [0.1, 0.5]}  # [s] grasp reaction delay
  Fn0: [8.0, 10.0]            # [N]
  Fn1: [14.0, 16.0]           # [N]
  ramp: [0.05, 0.25]          # [s]
object:
  shape: cylinder
  radius: 0.029
  length: 0.12
  mass: 0.15
  friction: 0.45
  position: [0.0, 0.0, 0.0795]
  axis: y
hand:
  q0: {f2_j1: 1.5, f2_j2: 0.4, f2_j3: 0.3, f4_j1: 1.5, f4_j2: 0.4, f4_j3: 0.3}
grasp:
  ramp_time: 0.12
  fingers:
    - {finger: 1, pad: f1_intermediate, target_force: "=Fn0", approach: {f1_j1: 0.08}}
    - {finger: 3, pad: f3_intermediate, target_force: "=Fn0", approach: {f3_j1: 0.08}}
  force_schedule: [[0.0, 1.0], ["=t_step + delay", 1.0], ["=t_step + delay + ramp", "=Fn1 / Fn0"], [10.0, "=Fn1 / Fn0"]]
fixture: {hold_force: 300.0, release_start: 0.3, release_end: 0.4}
bench:
  axis: [0.0, 1.0, 0.0]
  damping: 150.0
  stroke: 0.05
  profile: [[0.0, 0.0], [0.5, 0.0], [0.6, "=F_init"], ["=t_step", "=F_init"], ["=t_step + 0.005", "=F_step"], [10.0, "=F_step"]]
