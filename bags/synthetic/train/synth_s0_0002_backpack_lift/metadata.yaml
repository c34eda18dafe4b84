rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 8966666667
  files:
  - duration:
      nanoseconds: 8966666667
    message_count: 812
    path: synth_s0_0002_backpack_lift.mcap
    starting_time:
      nanoseconds_since_epoch: 281457859
  message_count: 812
  relative_file_paths:
  - synth_s0_0002_backpack_lift.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 281457859
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 270
    topic_metadata:
      name: /hoi/human/pose
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: coopdiff_msgs/msg/HumanPose
      type_description_hash: 
        RIHS01_c1150e8c458490b2f737f09a7734d5c2b5ada7f0b0ad742fb3ef711e97499962
  - message_count: 270
    topic_metadata:
      name: /hoi/object/pose
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 270
    topic_metadata:
      name: /hoi/contacts
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: coopdiff_msgs/msg/ContactSet
      type_description_hash: 
        RIHS01_808e9545d6c7d580afe5380cc2b064fc62a2d04abe17ab7ffe88c16e7c42ad23
  - message_count: 1
    topic_metadata:
      name: /hoi/object/mesh
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: shape_msgs/msg/Mesh
      type_description_hash: 
        RIHS01_f2150b82d8ee7e8bc3f396a2b158aefb4b9a5510a474be271ba1268aebb55289
  - message_count: 1
    topic_metadata:
      name: /hoi/object/id
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  version: 9
