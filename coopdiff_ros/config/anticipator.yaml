# Parameters of the anticipator node (ros2 run coopdiff_ros anticipator --ros-args --params-file <this>).
# "/**" applies them to an anticipator in any namespace. Run-time parameters (ros2 param set) are marked;
# the others are read at start-up only. docs/reference.md describes each; coopdiff_ros/parameters.py is the
# table that declares them (tests/test_parameters.py checks this file against it).
/**:
  ros__parameters:
    checkpoint: ""            # empty: the embedded default; or a .safetensors file, constant_velocity, zero_velocity
    device: cpu
    runtime: auto             # onnxruntime (fast, CPU) or torch; auto: onnxruntime on the CPU
    threads: 1                # torch CPU threads; 0: torch's default
    anchor: true
    template_file: ""         # object mesh used until hoi/object/mesh arrives
    skeleton: smplh           # HumanPose layout: smplh, coco17, blazepose33, azure_kinect32, zed34, zed38, openpose25, hoi21
    min_joint_confidence: 0.0 # run-time: a joint less confident (tracker's scale) counts as not seen
    min_usable_joints: 8      # run-time: a pose with fewer body joints seen is rejected
    stamp_tolerance: 0.010    # s, to pair a human and an object pose
    max_gap: 0.2              # s, a longer input gap restarts the history
    max_future: 1.0           # run-time: s; with the wall clock, a pose stamped further ahead of the node's clock is dropped
    max_human_speed: 10.0     # run-time: m/s of the pelvis; faster restarts the history
    max_object_speed: 20.0    # run-time: m/s of the object; faster restarts the history
    max_mesh_vertices: 200000 # run-time: a larger object mesh is refused
    num_samples: 1            # run-time: K futures per prediction
    sampling_steps: 0         # run-time: DDIM steps; 0: the checkpoint's own
    correction: false         # run-time: interaction correction during sampling
    horizon: 0                # run-time: future frames; 0: the model's own (25)
    seed: 0                   # run-time
    rate: 0.0                 # run-time: predictions per second; 0: one per new frame
    frame_id: ""              # run-time: frame of the outputs; empty: the input's
    fallback: auto            # run-time: constant velocity instead of the model: off, auto (the object until the model
                              #   is scored better on it, then body and object each while worse), always
    fallback_margin: 0.1      # run-time: auto falls back when the model is worse than constant velocity by this
    fallback_hold: 1.0        # run-time: s a condition must hold before a switch
    fallback_min_scored: 30   # run-time: scored predictions since a part's last switch before it may switch (1 s at 30 Hz)
    fallback_min_support: 0.01  # run-time: auto uses constant velocity's object for a history touching a contact region
                                #   that fewer than this share of the training histories touched (0: never)
    coverage: 0.9             # run-time: probability that each published region holds the true position
    region_frame: 0           # run-time: the future frame whose regions the markers draw; 0: the last
    quality_window: 10.0      # run-time: s of scored predictions in hoi/prediction/quality's running means
