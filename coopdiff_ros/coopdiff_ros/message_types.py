"""The live rclpy message classes, looked up by ROS type name as the message conversions
(coopdiff_core.io.messages) and the markers ask for them."""

from __future__ import annotations

from functools import lru_cache

from rosidl_runtime_py.utilities import get_message


@lru_cache(maxsize=None)
def live_types(name: str) -> type:
    """rclpy message classes by ROS type name ('pkg/msg/Type')."""
    return get_message(name)
