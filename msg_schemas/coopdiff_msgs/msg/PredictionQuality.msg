# How good the anticipator's own predictions have been: running means over the
# last `window` of stream time. A prediction is scored once all its future
# frames have been observed (horizon frames after its stamp), against the
# constant-velocity prediction of the same history, with coopdiff-evaluate's
# metrics in the history's canonical frame. NaN where there is nothing to score.

std_msgs/Header header                 # stamp: the newest scored prediction's
builtin_interfaces/Duration window
string method                          # what hoi/prediction's body comes from now: the model or constant_velocity
string object_method                   # what hoi/prediction's object comes from now
string model                           # the model's name (e.g. coopdiff)
string fallback                        # off | auto | always
bool fallback_active                   # by the running scores, constant velocity gives the body, the object
                                       # or both (the contact check aside: see method and object_method)
uint32 fallback_switches               # since the node started
uint32 scored                          # predictions scored in the window
uint32 unscored                        # since start: predictions whose future was not seen whole
uint32 num_samples                     # K of the model's predictions

# Errors (lower is better): model sample 0, model best of K, constant velocity.
float32 model_mpjpe_h_mm               # body joints, mm
float32 model_best_mpjpe_h_mm
float32 cv_mpjpe_h_mm
float32 model_trans_mm                 # object centroid, mm
float32 model_best_trans_mm
float32 cv_trans_mm
float32 model_rot_q1e3                 # object rotation, quaternion L1 x 1000
float32 model_best_rot_q1e3
float32 cv_rot_q1e3
float32 model_contact_dist_mm          # object-body gap on frames with true contact, mm
float32 model_best_contact_dist_mm
float32 cv_contact_dist_mm

# Calibration of the K samples (NaN for K = 1). Per future frame and joint, the
# spread radius is the spread_quantile quantile of the samples' distances from
# their mean; coverage is the share of true joints (object centroids) within it (plus 1 mm).
float32 spread_quantile
float32 joint_coverage
float32 object_coverage
float32 spread_mm                      # mean spread radius over joints and frames
float32 spread_error_correlation       # over scored predictions: spread_mm against sample 0's mpjpe_h_mm

# The published regions (HOIPrediction joint_radius, object_radius) against what followed, over the
# window: the share of true joints (pooled over joints and future frames) and object centres inside
# them (NaN before any region is scored), and the coverage levels the node now draws them at, adapted
# online toward `coverage` (adaptive conformal inference: a stream unlike the calibration's is brought back).
float32 coverage                       # the target: the node's `coverage` parameter
float32 region_coverage_body
float32 region_coverage_object
uint32 regions_scored                  # regions in the window
float32 region_level_body              # the level the next body regions are drawn at
float32 region_level_object
