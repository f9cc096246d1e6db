"""Shared ROS 2 helpers of the RSC node graph: parameters, QoS, message conversions.

Only the node modules of the other packages import this; their cores stay ROS-free.
"""
