# What the internal-force controller did in one control cycle.
#
# header.stamp: sensor stamp of the slip state that drove this cycle (so it traces back
#   to the PzE samples); the torque command of the same cycle carries the same stamp.
#
# n = num_contacts, m = len(joint_names). Invariants: len(f0_star) == 3n,
# len(delta_tau) == len(joint_names).

std_msgs/Header header

string mode                   # "internal_force", "uniform" or "off"
string[] joint_names
uint32 num_contacts
float64[] f0_star             # normalized internal-force profile, contact frames (3n)
float64 alpha                 # [N] force intensity applied this cycle
float64 alpha_max             # [N] largest alpha the torque margin admits
float64[] delta_tau           # [N m] torque increment added to tau_base
bool slip                     # slip flag seen this cycle

uint8 QP_NOT_RUN = 0
uint8 QP_SOLVED = 1
uint8 QP_INFEASIBLE = 2
uint8 QP_DEGENERATE = 3       # no controllable internal direction, or zero profile
uint8 QP_MAX_ITER = 4
uint8 qp_status
float32 qp_solve_time_ms      # [ms]
uint32 qp_iterations

bool watchdog_active          # an input is stale: the reinforcement is held (stale_hold), then decays (stale_decay_rate)
string watchdog_reason
builtin_interfaces/Time grasp_model_stamp
builtin_interfaces/Time torque_base_stamp
