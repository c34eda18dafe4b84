# Ground-truth human-object contact at one instant.
# A contact point is an object surface point (a vertex of the object template
# published on /hoi/object/mesh) within `threshold` metres of the body surface,
# assigned to the region of its nearest body joint.

std_msgs/Header header
string object_id

# Distance below which a surface point counts as touching, metres.
float32 threshold

# Body regions, one per joint (same names and order as HumanPose.joint_names).
string[] region_names

# Contact label M per region: true when at least one point touches it.
bool[] region_in_contact

# One entry per contact point, all three arrays of equal length.
uint32[] template_indices              # vertex index into the object template
uint8[] point_regions                  # index into region_names
geometry_msgs/Point[] points           # world position, metres, header frame
