"""QoS profiles of the coopdiff topics (see the README's topic table)."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

# mesh and object id: published once, delivered to late subscribers
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# publishers of per-frame streams; reliable publishers also serve best-effort subscribers
STREAM = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
# the node's subscriptions to per-frame input: newest data matters, never block the sender
SENSOR = qos_profile_sensor_data
