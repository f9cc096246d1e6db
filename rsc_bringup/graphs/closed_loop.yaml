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
      # The first decision needs one feature window (64 samples, 6.4 ms) streamed.
      sync_start: 0.008
      # Before the first step the bridge waits (at most start_timeout) until every stage
      # listens; after that an answer takes milliseconds, so a period that waits
      # sync_timeout means a broken loop (a dead node): the bridge then runs open loop.
      start_timeout: 60.0
      sync_timeout: 2.0
      # After a sync timeout (a dead node) time flows as on a hand, at the real-time
      # factor this graph holds on a 2-core machine (x0.25; x1 on this machine measures
      # its lack of capacity, not the fault handling), until commands answer again.
      lost_real_time_factor: 0.25
      # time_mode realtime: wait for the graph's subscribers before the first step, and
      # keep the object in the fixture until the graph is live (controller out of watchdog).
      start_when_live: true
      # Before the first step: every stage of the graph is listening.
      wait_for_subscribers: [tactile/pze/features, slip/state, contacts, grasp/model]
      exit_on_end: true
      qos_overrides./tactile/pze/raw.publisher.reliability: reliable
      qos_overrides./tactile/pze/raw.publisher.durability: transient_local
      qos_overrides./tactile/pze/raw.publisher.depth: 1000
      qos_overrides./joint_states.publisher.reliability: reliable
      qos_overrides./joint_states.publisher.durability: transient_local
      qos_overrides./joint_states.publisher.depth: 1000
      qos_overrides./tactile/pzr/frames.publisher.reliability: reliable
      qos_overrides./tactile/pzr/frames.publisher.durability: transient_local
      qos_overrides./tactile/pzr/frames.publisher.depth: 1000
      qos_overrides./hand/torque_base.publisher.reliability: reliable
      qos_overrides./hand/torque_base.publisher.durability: transient_local
      qos_overrides./hand/torque_base.publisher.depth: 1000
      qos_overrides./bench/state.publisher.reliability: reliable
      qos_overrides./bench/state.publisher.depth: 5000
      qos_overrides./hand/torque_command.subscription.reliability: reliable
      qos_overrides./hand/torque_command.subscription.durability: transient_local
      qos_overrides./hand/torque_command.subscription.depth: 1000
  - package: rsc_sensing
    executable: pze_stream
    name: pze_stream
    respawn: 3   # a dead node is restarted (at most 3 times) and rejoins
    parameters:
      qos_overrides./tactile/pze/raw.subscription.reliability: reliable
      qos_overrides./tactile/pze/raw.subscription.durability: transient_local
      qos_overrides./tactile/pze/raw.subscription.depth: 1000
      qos_overrides./tactile/pze/features.publisher.reliability: reliable
      qos_overrides./tactile/pze/features.publisher.durability: transient_local
      qos_overrides./tactile/pze/features.publisher.depth: 1000
  - package: rsc_slip_detector
    executable: slip_detector
    name: slip_detector
    respawn: 3   # a dead node is restarted (at most 3 times) and rejoins
    parameters:
      # Lockstep: waiting costs wall time only (stripped in realtime). Long enough for a
      # reader that matches its writer late on a loaded start (the history then arrives).
      effort_wait: 30.0
      qos_overrides./tactile/pze/features.subscription.reliability: reliable
      qos_overrides./tactile/pze/features.subscription.durability: transient_local
      qos_overrides./tactile/pze/features.subscription.depth: 1000
      qos_overrides./joint_states.subscription.reliability: reliable
      qos_overrides./joint_states.subscription.durability: transient_local
      qos_overrides./joint_states.subscription.depth: 1000
      qos_overrides./tactile/pzr/frames.subscription.reliability: reliable
      qos_overrides./tactile/pzr/frames.subscription.durability: transient_local
      qos_overrides./tactile/pzr/frames.subscription.depth: 1000
      qos_overrides./slip/state.publisher.reliability: reliable
      qos_overrides./slip/state.publisher.durability: transient_local
      qos_overrides./slip/state.publisher.depth: 1000
  - package: rsc_sensing
    executable: contact_estimator
    name: contact_estimator
    respawn: 3   # a dead node is restarted (at most 3 times) and rejoins
    parameters:
      joint_wait: 30.0   # as effort_wait (stripped in realtime)
      qos_overrides./tactile/pzr/frames.subscription.reliability: reliable
      qos_overrides./tactile/pzr/frames.subscription.durability: transient_local
      qos_overrides./tactile/pzr/frames.subscription.depth: 1000
      qos_overrides./joint_states.subscription.reliability: reliable
      qos_overrides./joint_states.subscription.durability: transient_local
      qos_overrides./joint_states.subscription.depth: 1000
      qos_overrides./contacts.publisher.reliability: reliable
      qos_overrides./contacts.publisher.durability: transient_local
      qos_overrides./contacts.publisher.depth: 1000
  - package: rsc_grasp_model
    executable: grasp_model
    name: grasp_model
    respawn: 3   # a dead node is restarted (at most 3 times) and rejoins
    parameters:
      qos_overrides./contacts.subscription.reliability: reliable
      qos_overrides./contacts.subscription.durability: transient_local
      qos_overrides./contacts.subscription.depth: 1000
      qos_overrides./grasp/model.publisher.depth: 1000
  - package: rsc_controller
    executable: internal_force_controller
    name: internal_force_controller
    respawn: 3   # a dead node is restarted (at most 3 times) and rejoins
    parameters:
      mode: internal_force
      model_wait: 30.0   # as effort_wait (stripped in realtime)
      qos_overrides./grasp/model.subscription.depth: 1000
      qos_overrides./slip/state.subscription.reliability: reliable
      qos_overrides./slip/state.subscription.durability: transient_local
      qos_overrides./slip/state.subscription.depth: 1000
      qos_overrides./hand/torque_base.subscription.reliability: reliable
      qos_overrides./hand/torque_base.subscription.durability: transient_local
      qos_overrides./hand/torque_base.subscription.depth: 1000
      qos_overrides./hand/torque_command.publisher.reliability: reliable
      qos_overrides./hand/torque_command.publisher.durability: transient_local
      qos_overrides./hand/torque_command.publisher.depth: 1000
      qos_overrides./controller/status.publisher.reliability: reliable
      qos_overrides./controller/status.publisher.depth: 1000
# Lockstep (the default time mode) loses nothing the loop depends on, also on a loaded
# machine: every link between nodes is reliable, deep and transient local (a reader that
# matches its writer late, as discovery does under load, still gets the first samples).
# `rsc experiment --time realtime` drops these overrides: the nodes' own QoS (sensor
# streams best effort), as a hand's driver would stream.
connections:
  - /tactile/pze/raw
  - /tactile/pze/features
  - /slip/state
  - /tactile/pzr/frames
  - /contacts
  - /grasp/model
  - /hand/torque_base
  - /hand/torque_command
