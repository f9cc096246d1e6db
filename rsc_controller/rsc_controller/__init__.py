"""Internal-force controller: profile QP (proxsuite) in the grasp null space, slip-regulated intensity, torque command within actuator limits; uniform and off baselines."""
