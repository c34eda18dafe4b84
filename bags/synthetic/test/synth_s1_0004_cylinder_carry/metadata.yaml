rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 10666666667
  starting_time:
    nanoseconds_since_epoch: 251656954
  message_count: 965
  topics_with_message_count:
  - topic_metadata:
      name: /hoi/human/pose
      type: coopdiff_msgs/msg/HumanPose
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: &id001
          sec: 0
          nsec: 0
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_20a30345ab0a121c7da76228a382c8ba30212569d34123692112b15ce89b94b5
    message_count: 321
  - topic_metadata:
      name: /hoi/object/pose
      type: geometry_msgs/msg/PoseStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: &id002
          sec: 0
          nsec: 0
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id002
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
    message_count: 321
  - topic_metadata:
      name: /hoi/contacts
      type: coopdiff_msgs/msg/ContactSet
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: &id003
          sec: 0
          nsec: 0
        lifespan: *id003
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_808e9545d6c7d580afe5380cc2b064fc62a2d04abe17ab7ffe88c16e7c42ad23
    message_count: 321
  - topic_metadata:
      name: /hoi/object/mesh
      type: shape_msgs/msg/Mesh
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline: &id004
          sec: 0
          nsec: 0
        lifespan: *id004
        liveliness: automatic
        liveliness_lease_duration: *id004
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_f2150b82d8ee7e8bc3f396a2b158aefb4b9a5510a474be271ba1268aebb55289
    message_count: 1
  - topic_metadata:
      name: /hoi/object/id
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline: &id005
          sec: 0
          nsec: 0
        lifespan: *id005
        liveliness: automatic
        liveliness_lease_duration: *id005
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    message_count: 1
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - synth_s1_0004_cylinder_carry_0.mcap
  files:
  - path: synth_s1_0004_cylinder_carry_0.mcap
    starting_time:
      nanoseconds_since_epoch: 251656954
    duration:
      nanoseconds: 10666666667
    message_count: 965
  custom_data: {}
  ros_distro: jazzy
