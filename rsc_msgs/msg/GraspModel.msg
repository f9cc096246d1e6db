# Contact-centric grasp model: grasp matrix, hand Jacobian, internal-force basis.
#
# header.stamp: stamp of the ContactSet it was computed from.
# header.frame_id: frame of positions and contact frames ("palm").
#
# n = num_contacts, m = num_joints, k = controllable_dim. All matrices are row-major:
#   contact_positions  3n      (x, y, z of contact i at [3i : 3i+3]) [m]
#   contact_frames     9n      R_i = [n_i t1_i t2_i] (columns), row-major 3x3 at [9i : 9i+9]
#   grasp_matrix       6 x 3n  w_obj = G f_c, f_c stacked (f_n, f_t1, f_t2) per contact,
#                              reference point = mean of contact positions
#   hand_jacobian      3n x m  tau = J^T f_c
#   controllable_basis 3n x k  orthonormal basis of the controllable part of N(G)
#   tau_min, tau_max   m       [N m] actuator limits of each joint
# uncontrollable_dim counts directions of N(G) that lie in N(J^T) and were removed.

std_msgs/Header header

uint32 num_contacts
uint32 num_joints
uint32 controllable_dim
uint32 uncontrollable_dim
string[] joint_names
string[] contact_pads
string[] contact_links
float64[] contact_positions
float64[] contact_frames
float64[] grasp_matrix
float64[] hand_jacobian
float64[] controllable_basis
float64[] tau_min
float64[] tau_max

bool graspable                # N(G) is non-trivial
bool controllable             # some internal direction can be produced by joint torques
string reason                 # why not graspable / controllable ("" when both hold)
uint64 contact_set_version    # increments whenever the set of contacting pads changes
float32 compute_time_ms       # [ms] wall time of the model update
