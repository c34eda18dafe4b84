"""The anticipator's parameters: the live pipeline's settings table (coopdiff_core.live.settings) with
the ROS descriptor of each entry."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from coopdiff_core.live.settings import BY_NAME, PARAMETERS, RUNTIME_PARAMETERS, Parameter

__all__ = ["BY_NAME", "PARAMETERS", "RUNTIME_PARAMETERS", "Parameter", "descriptor"]


def descriptor(p: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of a table entry: its description, range and whether it is read-only."""
    d = ParameterDescriptor(description=p.description, read_only=not p.runtime)
    if p.low is not None and isinstance(p.default, int) and not isinstance(p.default, bool):
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    elif p.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low), to_value=float(p.high), step=0.0)]
    if p.choices:
        d.additional_constraints = "one of " + ", ".join(p.choices)
    # YAML reads a bare `off` as false (`-p fallback:=off`): the parameter takes either
    d.dynamic_typing = p.name == "fallback"
    return d
