"""PyBullet simulation of the RSC gripper and traction bench with hybrid PzE/PzR tactile synthesis, ground truth and MCAP recording."""
