# A block of raw piezoelectric (PzE) samples from every pad of the hand, as acquired.
#
# header.stamp: sensor time of the FIRST sample of the block (sample 0). Sample s was
#   taken at header.stamp + s / sample_rate.
# header.frame_id: the hand (e.g. "palm"); the channels say which pad each column is.
#
# Samples are interleaved (sample-major): data[s * num_channels + c] is sample s of
# channel c. Invariants: len(channel_names) == num_channels and
# len(data) == num_samples * num_channels.
#
# first_sample_index counts samples since the acquisition started (never resets while
# the driver runs). A consumer detects gaps (first_sample_index > expected), duplicates
# and reordering (first_sample_index < expected) by comparing it with the index it
# expects next: previous first_sample_index + previous num_samples.

std_msgs/Header header

float64 sample_rate          # [Hz] nominal sampling rate (10 kHz on the RSC pads)
uint64 first_sample_index    # index of sample 0 of this block in the acquisition
uint32 num_channels          # number of channels (one per phalanx pad)
uint32 num_samples           # samples per channel in this block
string[] channel_names       # pad name of each channel, e.g. "f1_distal"
float32[] data               # [V] charge-amplifier output, interleaved as above
