# One human body at one instant.
# Frame: header.frame_id, ROS REP-103 (x forward, y left, z up), metres.
# Joints follow the SMPL-H body tree (22 joints, pelvis first); see joint_names.
# A body tracker's own skeleton is taken too (the node's parameter `skeleton`:
# COCO-17, BlazePose 33, Azure Kinect 32, ZED 34/38, OpenPose 25; joint maps in
# docs/reference.md): joint_names then carries the tracker's names, in its order.

std_msgs/Header header

# Which body model produced joint_positions from the rotations:
# "coopdiff-free-v1" (the built-in skeleton) or "smplh"; or "measured": the
# joint positions were measured (a capture system) and the rotations fitted
# to them on the built-in skeleton (coopdiff_core/skeleton_fit.py).
string body_model

# Names of the joints, in the order of every per-joint array below.
string[] joint_names

# World position of the pelvis (joint 0), metres.
geometry_msgs/Point root_translation

# Per-joint rotation relative to the parent joint (SMPL-H pose parameters as
# unit quaternions); entry 0 is the global orientation of the pelvis in the
# header frame. Empty: positions only (a tracker); the node fits rotations to
# the positions.
geometry_msgs/Quaternion[] local_rotations

# Per-joint world positions, metres. NaN: the joint was not seen (the node
# fills it from the skeleton and the history).
geometry_msgs/Point[] joint_positions

# Body shape parameters (SMPL-H betas); empty when unknown.
float32[] betas

# Per-joint confidence of joint_positions, in the tracker's own scale; empty:
# all 1. A joint below the node's min_joint_confidence counts as not seen.
float32[] joint_confidence
