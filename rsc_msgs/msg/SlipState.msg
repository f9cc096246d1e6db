# Output of the slip detector, one message per PzE feature frame.
#
# header.stamp: sensor time of the newest PzE sample the decision was computed from
#   (copied from PzeFeatures.header.stamp), NOT the time of computation. Latency from a
#   true slip onset to this decision is therefore measured in sensor time.
#
# Invariant: len(channel_names) == len(probability).

std_msgs/Header header

string detector               # "gru" or "baseline"
string[] channel_names        # pad of each channel
float32[] probability         # [0..1] per-channel slip probability
bool slip                     # grasp-level slip flag, after hysteresis
float32 confidence            # [0..1] confidence in the current flag value
float64 slip_duration         # [s] time since the flag last became true, 0 when false
builtin_interfaces/Time onset_stamp   # sensor time the current slip flag rose (zero if none)
float32 compute_time_ms       # [ms] wall time spent on this frame (features excluded)

uint8 STATUS_OK = 0
uint8 STATUS_WARMING_UP = 1   # hidden state not yet settled after a (re)start
uint8 STATUS_INPUT_RESET = 2  # input discontinuity: state was reset
uint8 STATUS_DEGRADED = 3     # some channels invalid; decision made on the others
uint8 status
string status_message
