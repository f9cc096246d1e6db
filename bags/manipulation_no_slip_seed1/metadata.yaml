rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2999000000
  starting_time:
    nanoseconds_since_epoch: 1000000
  message_count: 15300
  topics_with_message_count:
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 3000
  - topic_metadata:
      name: /joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 3000
  - topic_metadata:
      name: /tactile/pze/raw
      type: rsc_msgs/msg/PzeChunk
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_928c91b7e083ebf44ff1878b44d475053ea0ddea738e176d02a47c981ea71744
    message_count: 3000
  - topic_metadata:
      name: /tactile/pzr/frames
      type: rsc_msgs/msg/PzrFrame
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_81c7526c97523031408b632d703a04eb93476776e643f3d75a5f3f14a2378cc5
    message_count: 300
  - topic_metadata:
      name: /bench/state
      type: rsc_msgs/msg/BenchState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_4c06eecfe8a8b058d9f1651bc8e88d9c10e641822996564ed95e33f4da07eea0
    message_count: 3000
  - topic_metadata:
      name: /hand/torque_base
      type: rsc_msgs/msg/TorqueCommand
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d16ac69f841e17550e79c4f6fdafbf98b9394730a839500b8cd90017dfcc71bf
    message_count: 3000
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - manipulation_no_slip_seed1_0.mcap
  files:
  - path: manipulation_no_slip_seed1_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1000000
    duration:
      nanoseconds: 2999000000
    message_count: 15300
  custom_data:
    writer: rsc_sim_bridge
  ros_distro: jazzy
