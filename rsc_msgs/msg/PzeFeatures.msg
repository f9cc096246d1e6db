# Short-window spectral features of the PzE stream, one frame per hop.
#
# header.stamp: sensor time of the NEWEST sample inside the analysis window. This is
#   the stamp every downstream message (slip state, torque command) carries forward, so
#   latency can be traced to the sensor.
#
# log_energy[c * num_bands + b] is the log10 band energy of channel c in band b
# (band-passed, windowed FFT). Invariants: len(channel_names) == num_channels,
# len(band_low_hz) == len(band_high_hz) == num_bands,
# len(log_energy) == num_channels * num_bands, len(channel_valid) == num_channels.

std_msgs/Header header

uint64 last_sample_index     # acquisition index of the newest sample in the window
uint32 window_samples        # analysis window length [samples]
uint32 hop_samples           # hop between consecutive frames [samples]
float64 sample_rate          # [Hz]
uint32 num_channels
uint32 num_bands
string[] channel_names
float32[] band_low_hz        # [Hz] lower edge of each band
float32[] band_high_hz       # [Hz] upper edge of each band
float32[] log_energy         # [log10(V^2)] row-major num_channels x num_bands
bool[] channel_valid         # false where the channel held NaN/inf in this window

# Continuity of the input since the previous frame.
uint8 CONTINUITY_OK = 0
uint8 CONTINUITY_GAP = 1         # a gap too long to bridge; the window was restarted
uint8 CONTINUITY_REORDERED = 2   # a duplicated or out-of-order chunk was dropped
uint8 CONTINUITY_INVALID = 3     # non-finite samples were replaced by zeros
uint8 CONTINUITY_RESET = 4       # first frame after a (re)start or layout change
uint8 CONTINUITY_BRIDGED = 5     # window contains missing samples of a bridged gap; model state kept
uint8 continuity
string status_message            # human-readable detail of the continuity flag
