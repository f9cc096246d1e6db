# A synchronous read-out of every PzR pad of the hand.
#
# header.stamp: sensor time at which the arrays were sampled.
# header.frame_id: the hand (e.g. "palm").

std_msgs/Header header
rsc_msgs/TaxelPad[] pads
