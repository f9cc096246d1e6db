# Joint torque command for the hand (also used for the upstream base torque).
#
# header.stamp: sensor stamp of the data this command was computed from (for RSC
#   commands, the PzE stamp of the slip state; for tau_base, the upstream cycle time).
#
# Invariant: len(joint_names) == len(effort).

std_msgs/Header header
string[] joint_names
float64[] effort              # [N m] commanded joint torque
string source                 # who produced it: "upstream", "rsc:internal_force", ...
