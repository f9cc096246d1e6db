<?xml version="1.0"?>
<!-- Generated from rsc_bringup/graphs/closed_loop.yaml by rsc_bringup.launch_description (python -m rsc_bringup.launch_description); do not edit. -->
<launch>
  <arg name="scenario" default="tri_asym_10N" description="Scenario of the simulator (name or YAML path); empty: the graph's."/>
  <arg name="seed" default="0" description="Seed of the scenario's random draws; empty: the graph's."/>
  <arg name="mode" default="internal_force" description="Controller mode: internal_force, uniform or off; empty: the graph's."/>
  <arg name="namespace" default="" description="Namespace of every node (two hands side by side)."/>
  <node pkg="rsc_sim_bridge" exec="sim_bridge" name="sim_bridge" namespace="$(var namespace)" output="screen" on_exit="shutdown">
    <param name="use_sim_time" value="false"/>
    <param name="scenario" value="$(var scenario)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="time_mode" value="lockstep"/>
    <param name="sync_period" value="0.002"/>
    <param name="sync_slack" value="0.0016"/>
    <param name="sync_start" value="0.008"/>
    <param name="start_timeout" value="60.0"/>
    <param name="sync_timeout" value="2.0"/>
    <param name="lost_real_time_factor" value="0.25"/>
    <param name="start_when_live" value="true"/>
    <param name="wait_for_subscribers" value="['tactile/pze/features', 'slip/state', 'contacts', 'grasp/model']"/>
    <param name="exit_on_end" value="true"/>
    <param name="qos_overrides./tactile/pze/raw.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pze/raw.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pze/raw.publisher.depth" value="1000"/>
    <param name="qos_overrides./joint_states.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./joint_states.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./joint_states.publisher.depth" value="1000"/>
    <param name="qos_overrides./tactile/pzr/frames.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pzr/frames.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pzr/frames.publisher.depth" value="1000"/>
    <param name="qos_overrides./hand/torque_base.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./hand/torque_base.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./hand/torque_base.publisher.depth" value="1000"/>
    <param name="qos_overrides./bench/state.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./bench/state.publisher.depth" value="5000"/>
    <param name="qos_overrides./hand/torque_command.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./hand/torque_command.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./hand/torque_command.subscription.depth" value="1000"/>
  </node>
  <node pkg="rsc_sensing" exec="pze_stream" name="pze_stream" namespace="$(var namespace)" output="screen" respawn="true" respawn_delay="0.0" respawn_max_retries="3">
    <param name="qos_overrides./tactile/pze/raw.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pze/raw.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pze/raw.subscription.depth" value="1000"/>
    <param name="qos_overrides./tactile/pze/features.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pze/features.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pze/features.publisher.depth" value="1000"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="rsc_slip_detector" exec="slip_detector" name="slip_detector" namespace="$(var namespace)" output="screen" respawn="true" respawn_delay="0.0" respawn_max_retries="3">
    <param name="effort_wait" value="30.0"/>
    <param name="qos_overrides./tactile/pze/features.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pze/features.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pze/features.subscription.depth" value="1000"/>
    <param name="qos_overrides./joint_states.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./joint_states.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./joint_states.subscription.depth" value="1000"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.depth" value="1000"/>
    <param name="qos_overrides./slip/state.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./slip/state.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./slip/state.publisher.depth" value="1000"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="rsc_sensing" exec="contact_estimator" name="contact_estimator" namespace="$(var namespace)" output="screen" respawn="true" respawn_delay="0.0" respawn_max_retries="3">
    <param name="joint_wait" value="30.0"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./tactile/pzr/frames.subscription.depth" value="1000"/>
    <param name="qos_overrides./joint_states.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./joint_states.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./joint_states.subscription.depth" value="1000"/>
    <param name="qos_overrides./contacts.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./contacts.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./contacts.publisher.depth" value="1000"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="rsc_grasp_model" exec="grasp_model" name="grasp_model" namespace="$(var namespace)" output="screen" respawn="true" respawn_delay="0.0" respawn_max_retries="3">
    <param name="qos_overrides./contacts.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./contacts.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./contacts.subscription.depth" value="1000"/>
    <param name="qos_overrides./grasp/model.publisher.depth" value="1000"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="rsc_controller" exec="internal_force_controller" name="internal_force_controller" namespace="$(var namespace)" output="screen" respawn="true" respawn_delay="0.0" respawn_max_retries="3">
    <param name="mode" value="$(var mode)"/>
    <param name="model_wait" value="30.0"/>
    <param name="qos_overrides./grasp/model.subscription.depth" value="1000"/>
    <param name="qos_overrides./slip/state.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./slip/state.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./slip/state.subscription.depth" value="1000"/>
    <param name="qos_overrides./hand/torque_base.subscription.reliability" value="reliable"/>
    <param name="qos_overrides./hand/torque_base.subscription.durability" value="transient_local"/>
    <param name="qos_overrides./hand/torque_base.subscription.depth" value="1000"/>
    <param name="qos_overrides./hand/torque_command.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./hand/torque_command.publisher.durability" value="transient_local"/>
    <param name="qos_overrides./hand/torque_command.publisher.depth" value="1000"/>
    <param name="qos_overrides./controller/status.publisher.reliability" value="reliable"/>
    <param name="qos_overrides./controller/status.publisher.depth" value="1000"/>
    <param name="use_sim_time" value="true"/>
  </node>
</launch>
