# Simulator ground truth for one pad touching the object. Never used by the control path.

string pad_name
string link
geometry_msgs/Point position        # [m] contact point, world frame
geometry_msgs/Vector3 normal        # unit normal into the object, world frame
float64 normal_force                # [N] total normal force on this pad
geometry_msgs/Vector3 tangential_force  # [N] friction force on the object, world frame
geometry_msgs/Vector3 slip_velocity # [m/s] object velocity relative to the pad at the contact
float64 slip_speed                  # [m/s] norm of slip_velocity
bool slipping                       # slip_speed > 1 mm/s (the DESIGN.md slip definition)
