# The set of contacts seen by the PzR pads at one instant, in the palm frame.
#
# header.stamp: stamp of the PzR frame the contacts were estimated from.
# header.frame_id: the frame of every position and normal ("palm").
#
# dropped_pads and dropped_reasons list pads excluded from this set because their data
# could not be used (missing, wrong size, non-finite taxels, stale joint states).
# Invariant: len(dropped_pads) == len(dropped_reasons).

std_msgs/Header header
rsc_msgs/Contact[] contacts
builtin_interfaces/Time joint_state_stamp   # stamp of the joint state used for kinematics
string[] dropped_pads
string[] dropped_reasons
