"""The live rclpy message classes, looked up by ROS type name as the message conversions
(coopdiff_core.io.messages) and the markers ask for them."""

from __future__ import annotations

import importlib
from functools import lru_cache

from rclpy.type_support import check_is_valid_msg_type


@lru_cache(maxsize=None)
def live_types(name: str) -> type:
    """rclpy message classes by ROS type name ('pkg/msg/Type'): the class the package's generated Python
    module holds (the lookup rosidl_runtime_py makes, which the ROS wheels from PyPI do not ship).

    Raises:
        ValueError: a name not of the form 'pkg/msg/Type'.
        ModuleNotFoundError, AttributeError: no such package or message.
    """
    parts = name.split("/")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ValueError(f"'{name}' is not a message type name of the form pkg/msg/Type")
    message = getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    check_is_valid_msg_type(message)  # a generated message class with its C type support
    return message
