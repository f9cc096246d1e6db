<?xml version="1.0"?>
<!-- Generated from rsc_bringup/graphs/detection.yaml by rsc_bringup.launch_description (python -m rsc_bringup.launch_description); do not edit. -->
<launch>
  <arg name="namespace" default="" description="Namespace of every node (two hands side by side)."/>
  <node pkg="rsc_sensing" exec="pze_stream" name="pze_stream" namespace="$(var namespace)" output="screen">
  </node>
  <node pkg="rsc_slip_detector" exec="slip_detector" name="slip_detector" namespace="$(var namespace)" output="screen">
  </node>
</launch>
