# The set of contacts seen by the PzR pads at one instant, in the palm frame.
#
# header.stamp: stamp of the PzR frame the contacts were estimated from.
# header.frame_id: the frame of every position and normal ("palm").
#
# joint_names / joint_positions: the joint state of joint_state_stamp, the positions the
# contact positions were computed with by forward kinematics. The grasp model builds its
# hand Jacobian from these, so G and J describe the same configuration (and it needs no
# 1 kHz joint-state stream of its own). Empty when no joint state was usable (then every
# pad is dropped, with the reason). Invariant: len(joint_names) == len(joint_positions).
#
# dropped_pads and dropped_reasons list pads excluded from this set because their data
# could not be used (missing, wrong size, non-finite taxels, stale joint states).
# Invariant: len(dropped_pads) == len(dropped_reasons).

std_msgs/Header header
rsc_msgs/Contact[] contacts
builtin_interfaces/Time joint_state_stamp   # stamp of the joint state used for kinematics
string[] joint_names
float64[] joint_positions                   # [rad] that joint state's positions, one per name
string[] dropped_pads
string[] dropped_reasons
