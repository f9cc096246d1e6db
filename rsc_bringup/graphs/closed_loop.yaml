# The whole RSC graph against the simulator (DESIGN.md "Node graph").
# Override any parameter with:  ./rsc graph run closed_loop --set sim_bridge.scenario=distal2_2to6N
name: closed_loop
use_sim_time: true
nodes:
  - package: rsc_sim_bridge
    executable: sim_bridge
    name: sim_bridge
    required: true
    parameters:
      use_sim_time: false   # the bridge IS the clock: its own timers run on wall time
      scenario: tri_asym_10N
      seed: 0
      time_mode: lockstep
      # Deterministic closed loop: every 2 ms of sim time, wait for the command that
      # answers the newest slip decision (features every 1.6 ms: slack one hop).
      sync_period: 0.002
      sync_slack: 0.0016
      # Long enough for every node to start on a loaded machine (the bridge also waits
      # this long for the controller before its first step): after a timeout the bridge
      # runs open loop, which a slower-than-simulation pipeline never catches up with.
      sync_timeout: 30.0
      # time_mode realtime: wait for the graph's subscribers before the first step, and
      # keep the object in the fixture until the graph is live (controller out of watchdog).
      start_when_live: true
      exit_on_end: true
      # Lockstep loses nothing the loop depends on: sensor streams reliable and deep
      # (realtime experiments set them back to best effort, as a hand's driver would).
      qos_overrides./tactile/pze/raw.publisher.reliability: reliable
      qos_overrides./tactile/pze/raw.publisher.depth: 1000
      qos_overrides./joint_states.publisher.reliability: reliable
      qos_overrides./joint_states.publisher.depth: 1000
      qos_overrides./tactile/pzr/frames.publisher.reliability: reliable
      qos_overrides./tactile/pzr/frames.publisher.depth: 1000

  - package: rsc_sensing
    executable: pze_stream
    name: pze_stream
    parameters:
      qos_overrides./tactile/pze/raw.subscription.reliability: reliable
      qos_overrides./tactile/pze/raw.subscription.depth: 1000
      qos_overrides./tactile/pze/features.publisher.reliability: reliable
      qos_overrides./tactile/pze/features.publisher.depth: 1000
  - package: rsc_slip_detector
    executable: slip_detector
    name: slip_detector
    parameters:
      qos_overrides./tactile/pze/features.subscription.reliability: reliable
      qos_overrides./tactile/pze/features.subscription.depth: 1000
      qos_overrides./joint_states.subscription.reliability: reliable
      qos_overrides./joint_states.subscription.depth: 1000
  - package: rsc_sensing
    executable: contact_estimator
    name: contact_estimator
    parameters:
      qos_overrides./tactile/pzr/frames.subscription.reliability: reliable
      qos_overrides./tactile/pzr/frames.subscription.depth: 1000
      qos_overrides./joint_states.subscription.reliability: reliable
      qos_overrides./joint_states.subscription.depth: 1000
  - package: rsc_grasp_model
    executable: grasp_model
    name: grasp_model
    parameters:
      qos_overrides./joint_states.subscription.reliability: reliable
      qos_overrides./joint_states.subscription.depth: 1000
  - package: rsc_controller
    executable: internal_force_controller
    name: internal_force_controller
    parameters:
      mode: internal_force
connections:
  - /tactile/pze/raw
  - /tactile/pze/features
  - /slip/state
  - /tactile/pzr/frames
  - /contacts
  - /grasp/model
  - /hand/torque_base
  - /hand/torque_command
