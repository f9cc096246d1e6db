"""rosbag2/MCAP bags of the RSC graph without rosbag2_py: a crash-safe writer, readers and
the ``recorder`` node.

- :mod:`rsc_bag.writer`: :class:`~rsc_bag.writer.BagWriter`, MCAP through the ``mcap``
  library's writer, plus the part neither ``mcap`` nor ``rosbags`` has: every commit
  leaves a complete, readable file and an up-to-date ``metadata.yaml``.
- :mod:`rsc_bag.types`: the rosbags typestore of ROS 2 Jazzy plus every rsc_msgs message.
- :mod:`rsc_bag.reader`: whole bags decoded with rosbags or with mcap-ros2-support.
- :mod:`rsc_bag.recorder_node`: node ``recorder`` (the stand-in for ``ros2 bag record``).
"""
