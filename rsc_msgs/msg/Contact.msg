# One estimated contact between a phalanx pad and the object. No header: it lives inside
# ContactSet, whose header gives the frame (palm) and the time.

string pad_name                    # pad that senses the contact, e.g. "f1_distal"
string link                        # URDF link carrying the pad
geometry_msgs/Point position       # [m] contact point on the pad surface, palm frame
geometry_msgs/Vector3 normal       # unit contact normal pointing INTO the object, palm frame
geometry_msgs/Point pad_position   # [m] the same point in the pad link's frame
float64 area                       # [m^2] area of the active taxels
float64 pressure_sum               # [kPa] sum of active taxel pressures
float64 force_estimate             # [N] pressure integrated over the active area
float64 confidence                 # [0..1] 0 = barely above threshold, 1 = well-formed blob
