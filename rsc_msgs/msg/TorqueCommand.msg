# Joint torque command for the hand (also used for the upstream base torque).
#
# header.stamp: sensor stamp of the data this command was computed from (for RSC
#   commands, the PzE stamp of the slip state; for tau_base, the upstream cycle time).
#
# delta_effort: the part of effort its publisher added on top of the upstream torque
#   it was given (RSC: delta_tau = tau_cmd - tau_base, after clamping). A hand driver
#   that runs the upstream controller itself (its own position hold at the joint-loop
#   rate) may apply its fresh tau_base + delta_effort instead of effort, so that the
#   upstream loop is not delayed by the round trip through RSC (rsc_sim_bridge:
#   parameter command_mode = "add"). The upstream torque itself (rsc_sim_bridge's
#   hand/torque_base) carries zeros: it adds nothing on top of itself. A publisher whose
#   command is not built on an upstream torque leaves it empty (then only effort is
#   meaningful, and an "add" driver applies effort as it is).
#
# Invariants: len(joint_names) == len(effort); len(delta_effort) is 0 or len(effort).

# stamp_source: what header.stamp is the stamp of. A lockstep simulator waits for, and
#   applies, only the commands that answer a slip decision (STAMP_SLIP_STATE; 0 = not
#   stated, counted as such for publishers that predate the field).
uint8 STAMP_UNSPECIFIED = 0
uint8 STAMP_SLIP_STATE = 1    # the PzE stamp of the slip state that drove the cycle
uint8 STAMP_TORQUE_BASE = 2   # the slip state is stale: the stamp of the tau_base it follows
uint8 STAMP_UPSTREAM = 3      # the upstream's own cycle (hand/torque_base)

std_msgs/Header header
uint8 stamp_source
string[] joint_names
float64[] effort              # [N m] commanded joint torque
float64[] delta_effort        # [N m] increment over the upstream torque (see above)
string source                 # who produced it: "upstream", "rsc:internal_force", ...
