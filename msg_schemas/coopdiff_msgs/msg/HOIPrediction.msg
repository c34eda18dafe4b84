# K predicted futures of one human and one object, from one history window.
#
# header.stamp is the stamp of the last history frame; future frame f
# (f = 0 .. horizon-1) lies at header.stamp + (f + 1) * frame_period.
# All positions are in header.frame_id (REP-103: x forward, y left, z up),
# metres. Flat arrays are row-major in the order given in their comment.

std_msgs/Header header
builtin_interfaces/Duration frame_period
uint32 horizon                         # T_f, future frames per sample
uint32 num_samples                     # K; sample 0 is the central estimate (from zero noise), 1..K-1 random draws
string object_id
string method                          # what predicted the human's futures: the model (e.g. coopdiff), or
                                       # constant_velocity while the node's fallback gives the body
string object_method                   # what predicted the object's futures (the same names); contacts are
                                       # those of this body with this object

# Positions in the float32 arrays are offsets from `origin` (float64), so they
# keep millimetres at any world coordinates: position = origin + offset.
geometry_msgs/Point origin

# Human: J joints named in joint_names (SMPL-H body tree, pelvis first).
string[] joint_names
float32[] joint_positions              # [K][horizon][J][xyz], metres from origin
float32[] joint_rotations              # [K][horizon][J][xyzw], global rotation of each joint, unit quaternion

# Object: pose of the object template (as published on /hoi/object/mesh,
# centred at its vertex mean) for every sample and future frame.
geometry_msgs/Pose[] object_poses      # [K][horizon]

# Contact: one region per joint (same order as joint_names).
float32[] contact_probability          # [K][horizon][J], 0..1
float32[] contact_points               # [K][horizon][J][xyz], predicted contact point of each region, metres from origin

# Regions around sample 0 (coopdiff_core/regions.py): the true position lies within the radius with
# probability at least `coverage`, calibrated on people and objects not in training (split conformal).
# They follow what was published: the model's calibration, or constant velocity's for a part the
# fallback gives. Empty arrays (and coverage 0) without a calibration or beyond its horizon (a rollout).
float32 coverage                       # the probability asked for (the node's `coverage` parameter)
float32[] joint_radius                 # [horizon][J], metres around sample 0's joint position
float32[] object_radius                # [horizon], metres around sample 0's object centre
