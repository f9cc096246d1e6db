# Ground truth of the traction bench and the grasped object (simulation or a real bench).
# Published for evaluation and recording only: no node of the control path reads it.
#
# header.stamp: simulation time of the physics step. header.frame_id: "world".

std_msgs/Header header

geometry_msgs/Pose object_pose      # [m], quaternion; world frame
geometry_msgs/Twist object_twist    # [m/s], [rad/s]; world frame
geometry_msgs/Vector3 traction_axis # unit pulling direction, world frame
float64 traction_command            # [N] force the bench profile asks for
float64 traction_force              # [N] force applied to the object along the axis
float64 displacement                # [m] object travel along the axis since the trial start
bool slipping                       # any contact slipping (> 1 mm/s)
rsc_msgs/ContactTruth[] contacts
string scenario                     # scenario name
uint32 seed
# Stamp of the newest torque command the hand had applied when this step ran (zero: none
# yet; a recording without a graph never sets it). A command "reaches the hand" at the
# first step whose stamp here is at or after its own: deterministic in lockstep, the true
# application time on the wall clock.
builtin_interfaces/Time applied_command_stamp
